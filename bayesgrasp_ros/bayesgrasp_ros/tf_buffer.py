"""A TF buffer over /tf and /tf_static with time lookup, the semantics of tf2's BufferCore (pure logic, no ROS).

Frames form a tree (each child has one parent, as in tf2). An edge is static (``/tf_static``: valid at every time)
or dynamic (``/tf``: a history of stamped transforms, sorted by stamp, bounded to ``cache_time_s`` behind the newest
and ``max_entries``). :meth:`TransformBuffer.lookup` gives T_target_source (a point in ``source`` coordinates, mapped
by it, is in ``target`` coordinates) at a time:

* ``time_s`` = None (or 0, tf2's ``Time()``): the latest time common to every dynamic edge of the chain;
* otherwise each dynamic edge is interpolated at ``time_s`` (linear in the translation, slerp in the rotation; an
  exact stamp is returned as it is). A time before an edge's oldest or after its newest transform raises
  :class:`ExtrapolationError` naming the edge and both times; an unknown frame :class:`LookupError`; two frames in
  different trees :class:`ConnectivityError` (tf2's LookupException, ExtrapolationException, ConnectivityException);
  a result that is not finite (huge translations on the chain) :class:`TransformError`.

Bad input is refused where it arrives (:meth:`TransformBuffer.set_transform` raises ValueError with the reason): a
non-finite transform, a transform that would close a loop in the tree (tf2 accepts it and fails every lookup through
it; here it never enters), chains deeper than ``max_depth`` and more than ``max_frames`` frames (memory stays bounded
under a stream of random frame names).

:class:`TransformBuffer` is thread-safe; :meth:`wait_lookup` waits (bounded) for data that has not arrived yet
(tf2_ros' ``lookup_transform(..., timeout)``). On a system ROS with tf2_ros, :mod:`bayesgrasp_ros.camera_pose` uses
``tf2_ros.Buffer`` instead, with the same semantics.
"""

from __future__ import annotations

import bisect
import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from bayesgrasp_core.frames import make_transform, matrix_to_quat_xyzw, quat_xyzw_to_matrix

__all__ = ["BufferConfig", "TransformBuffer", "TransformError", "LookupError", "ConnectivityError",
           "ExtrapolationError", "interpolate_transform"]


class TransformError(Exception):
    """Base of the lookup errors (tf2.TransformException)."""


class LookupError(TransformError):  # noqa: A001 - tf2's name
    """A frame the buffer has never heard of."""


class ConnectivityError(TransformError):
    """The two frames are not in one tree."""


class ExtrapolationError(TransformError):
    """The requested time is outside an edge's history."""


@dataclass(frozen=True)
class BufferConfig:
    cache_time_s: float = 10.0
    """History kept per dynamic edge behind its newest stamp (tf2's default cache time)."""
    max_entries: int = 10_000
    """Most transforms kept per dynamic edge."""
    max_depth: int = 64
    """Longest parent chain: a transform that would make a frame's chain longer is refused."""
    max_frames: int = 1000
    """Most frames the buffer holds: a transform for a new frame beyond this is refused (a stream of random frame
    names would otherwise grow the buffer without bound)."""


def interpolate_transform(T0: np.ndarray, T1: np.ndarray, s: float) -> np.ndarray:
    """(1 - s) T0 + s T1 on SE(3) as tf2 does: linear translation, slerp rotation; s in [0, 1]."""
    q0, q1 = matrix_to_quat_xyzw(T0[:3, :3]), matrix_to_quat_xyzw(T1[:3, :3])
    dot = float(np.dot(q0, q1))
    if dot < 0.0:  # the short way round
        q1, dot = -q1, -dot
    if dot > 1.0 - 1e-9:
        q = q0 + s * (q1 - q0)
    else:
        theta = math.acos(min(dot, 1.0))
        q = (math.sin((1 - s) * theta) * q0 + math.sin(s * theta) * q1) / math.sin(theta)
    q = q / np.linalg.norm(q)
    return make_transform(quat_xyzw_to_matrix(q), (1 - s) * T0[:3, 3] + s * T1[:3, 3])


class _Edge:
    def __init__(self, parent: str, static: bool) -> None:
        self.parent, self.static = parent, static
        self.stamps: list[float] = []
        self.transforms: list[np.ndarray] = []

    def add(self, stamp_s: float, T: np.ndarray, config: BufferConfig) -> None:
        if self.static:
            self.stamps, self.transforms = [stamp_s], [T]
            return
        i = bisect.bisect_left(self.stamps, stamp_s)
        if i < len(self.stamps) and self.stamps[i] == stamp_s:
            self.transforms[i] = T
        else:
            self.stamps.insert(i, stamp_s)
            self.transforms.insert(i, T)
        cut = bisect.bisect_left(self.stamps, self.stamps[-1] - config.cache_time_s)
        cut = max(cut, len(self.stamps) - config.max_entries)
        if cut > 0:
            del self.stamps[:cut], self.transforms[:cut]

    def at(self, time_s: float, child: str) -> np.ndarray:
        if self.static:
            return self.transforms[0]
        if time_s < self.stamps[0] or time_s > self.stamps[-1]:
            when = "into the past" if time_s < self.stamps[0] else "into the future"
            raise ExtrapolationError(
                f"lookup of {self.parent!r} -> {child!r} would require extrapolation {when}: requested time "
                f"{time_s:.6f} s but the data spans [{self.stamps[0]:.6f}, {self.stamps[-1]:.6f}] s")
        i = bisect.bisect_left(self.stamps, time_s)
        if self.stamps[i] == time_s:
            return self.transforms[i]
        t0, t1 = self.stamps[i - 1], self.stamps[i]
        return interpolate_transform(self.transforms[i - 1], self.transforms[i], (time_s - t0) / (t1 - t0))


class TransformBuffer:
    """See the module docstring."""

    def __init__(self, config: BufferConfig | None = None) -> None:
        self.config = config or BufferConfig()
        self._edges: dict[str, _Edge] = {}
        self._cv = threading.Condition()

    def set_transform(self, parent: str, child: str, T_parent_child: np.ndarray, stamp_s: float,
                      static: bool = False) -> None:
        """Add one transform. Raises ValueError for an empty or self-parented frame, a non-finite transform or
        stamp, a frame that changes between static and dynamic, a parent that would close a loop (child is among
        parent's ancestors: every lookup through it would be meaningless) or make a chain deeper than
        ``max_depth``, and a new frame beyond ``max_frames``. A second parent replaces the first (as in tf2)."""
        T = np.asarray(T_parent_child, dtype=float)
        if not parent or not child or parent == child:
            raise ValueError(f"bad frames {parent!r} -> {child!r}")
        if T.shape != (4, 4) or not np.isfinite(T).all() or not math.isfinite(stamp_s):
            raise ValueError(f"{parent!r} -> {child!r}: a non-finite transform or stamp")
        with self._cv:
            edge = self._edges.get(child)
            if edge is not None and (edge.parent != parent or edge.static != static):
                if edge.static != static:
                    raise ValueError(f"{child!r} is {'static' if edge.static else 'dynamic'}; a "
                                     f"{'static' if static else 'dynamic'} transform for it is ignored")
                edge = None  # a new parent replaces the old one (tf2 does so too), history restarts
            if edge is None:
                self._check_new_edge(parent, child)
                edge = self._edges[child] = _Edge(parent, static)
            edge.add(float(stamp_s), T, self.config)
            self._cv.notify_all()

    def _check_new_edge(self, parent: str, child: str) -> None:
        ancestors = self._chain(parent)
        if child in ancestors:
            raise ValueError(f"{parent!r} -> {child!r} would close a loop ({' -> '.join(reversed(ancestors))})")
        if len(ancestors) > self.config.max_depth:  # the child would be that many edges from the root
            raise ValueError(f"{parent!r} -> {child!r}: the chain to the root would exceed {self.config.max_depth}")
        known = set(self._edges) | {e.parent for e in self._edges.values()}
        if len(known | {parent, child}) > self.config.max_frames:
            raise ValueError(f"{parent!r} -> {child!r}: the buffer already holds {len(known)} frames "
                             f"(max_frames = {self.config.max_frames})")

    def frames(self) -> list[str]:
        with self._cv:
            return sorted(set(self._edges) | {e.parent for e in self._edges.values()})

    def _chain(self, frame: str) -> list[str]:
        """frame, its parent, ..., the root."""
        chain = [frame]
        while chain[-1] in self._edges and len(chain) <= self.config.max_depth:
            chain.append(self._edges[chain[-1]].parent)
        return chain

    def lookup(self, target: str, source: str, time_s: float | None = None) -> np.ndarray:
        """T_target_source (4, 4) at time_s (see the module docstring for None and the errors)."""
        with self._cv:
            return self._lookup(target, source, time_s)

    def _lookup(self, target: str, source: str, time_s: float | None) -> np.ndarray:
        known = set(self._edges) | {e.parent for e in self._edges.values()}
        for f in (target, source):
            if f not in known:
                raise LookupError(f"frame {f!r} does not exist (known: {', '.join(sorted(known)) or 'none'})")
        if target == source:
            return np.eye(4)
        up_s, up_t = self._chain(source), self._chain(target)
        common = next((f for f in up_s if f in up_t), None)
        if common is None:
            raise ConnectivityError(f"{target!r} and {source!r} are not in one tree (roots {up_t[-1]!r}, "
                                    f"{up_s[-1]!r})")
        path = up_s[:up_s.index(common)] + up_t[:up_t.index(common)]
        if time_s is None or time_s == 0.0:
            dynamic = [self._edges[f] for f in path if not self._edges[f].static]
            time_s = min((e.stamps[-1] for e in dynamic), default=0.0)
        with np.errstate(all="ignore"):  # huge (finite) translations overflow: reported below
            T_common_source = np.eye(4)
            for f in up_s[:up_s.index(common)]:
                T_common_source = self._edges[f].at(time_s, f) @ T_common_source
            T_common_target = np.eye(4)
            for f in up_t[:up_t.index(common)]:
                T_common_target = self._edges[f].at(time_s, f) @ T_common_target
            T = np.linalg.solve(T_common_target, T_common_source)
        if not np.isfinite(T).all():
            raise TransformError(f"{target!r} -> {source!r} at {time_s:.6f} s is not finite (a transform on the "
                                 f"chain {' -> '.join(reversed(up_s[:up_s.index(common) + 1]))} is too large)")
        return T

    def wait_lookup(self, target: str, source: str, time_s: float | None, timeout_s: float) -> np.ndarray:
        """lookup, waiting up to timeout_s for the data to arrive (a future stamp, a frame not yet seen)."""
        end = time.monotonic() + timeout_s
        with self._cv:
            while True:
                try:
                    return self._lookup(target, source, time_s)
                except (LookupError, ConnectivityError, ExtrapolationError):
                    left = end - time.monotonic()
                    if left <= 0 or not self._may_arrive(target, source, time_s):
                        raise
                    self._cv.wait(left)

    def _may_arrive(self, target: str, source: str, time_s: float | None) -> bool:
        """False when waiting cannot help (the time is older than the history kept)."""
        for f in self._chain(source)[:-1] + self._chain(target)[:-1]:
            e = self._edges[f]
            if not e.static and time_s is not None and time_s and time_s < e.stamps[0]:
                return False
        return True
