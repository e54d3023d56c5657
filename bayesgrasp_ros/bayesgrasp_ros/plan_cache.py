"""One plan per frame and settings: requests that can be answered from the same frame share it.

infer_node keys each plan by the frame (its header stamp and the monotonic time it was received) and the settings
that change the result (the posterior samples asked; the seed is the node's). The first request for a key computes
the plan; every other request for the same key, concurrent or later, waits for that computation and answers from
it (``shared_plan = true`` in its response). The outcome is kept for the ``capacity`` most recent keys, failures
(a reason string) included: the same frame gives the same reason.

Thread-safe: requests run on different executor threads. A computation that raises leaves no entry (the next
request computes again) and the waiting requests get the exception's text as the reason.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

__all__ = ["PlanCache"]

T = TypeVar("T")

DEFAULT_CAPACITY = 8
"""Keys kept: a few camera periods of frames x the request settings in use."""


class _Entry(Generic[T]):
    def __init__(self) -> None:
        self.done = threading.Event()
        self.value: T | str | None = None


class PlanCache(Generic[T]):
    """A bounded map key -> outcome whose values are computed once (module docstring)."""

    def __init__(self, capacity: int = DEFAULT_CAPACITY) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self._entries: OrderedDict[Hashable, _Entry[T]] = OrderedDict()
        self._lock = threading.Lock()
        self.computed = 0
        """Outcomes computed (the others were shared)."""

    def get(self, key: Hashable, compute: Callable[[], T | str]) -> tuple[T | str, bool]:
        """(the outcome for key, True when it was computed for an earlier request); computes it when new."""
        with self._lock:
            entry = self._entries.get(key)
            owner = entry is None
            if owner:
                entry = self._entries[key] = _Entry()
                while len(self._entries) > self.capacity:
                    self._entries.popitem(last=False)
            else:
                self._entries.move_to_end(key)
        if not owner:
            entry.done.wait()
            return entry.value, True
        try:
            entry.value = compute()
            self.computed += 1
        except Exception as err:
            entry.value = f"inference failed: {type(err).__name__}: {err}"
            with self._lock:
                if self._entries.get(key) is entry:
                    del self._entries[key]
            raise
        finally:
            entry.done.set()
        return entry.value, False

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()
