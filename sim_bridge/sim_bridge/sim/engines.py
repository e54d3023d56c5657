"""Fan-out of independent simulation tasks (data shards, benchmark rounds): in this process, a local process pool,
or Ray tasks on this machine or a cluster.

``fan_out(fn, tasks, engine, workers, ray_address)`` calls ``fn(*task)`` for every task and yields the results as
they finish (any order). Tasks are seeded by what they hold (a shard's scene seeds), never by the worker that runs
them, so every engine and worker count writes the same data; tests check Ray against in-process.

* ``inline``: one after the other in this process (debugging, tiny runs);
* ``process``: a ``spawn`` process pool of ``workers`` processes (pybullet clients are per process);
* ``ray``: one Ray task per item (``num_cpus=1`` each). Without ``ray_address``, ``ray.init`` starts a local
  instance with ``workers`` CPUs (no dashboard) and shuts it down afterwards; with an address ("auto",
  "ray://head:10001") the tasks go to that cluster, whose nodes must have this repository set up
  (``scripts/setup.sh``) and the same environment (``source ros2_ws/setup_env.bash`` before ``ray start``).
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterator, Sequence
from typing import Any

__all__ = ["ENGINES", "fan_out"]

ENGINES = ("process", "ray", "inline")
RAY_OBJECT_STORE_BYTES = 256 * 1024 * 1024
"""Local Ray object store: results are small dicts, shards go to disk."""


def _call(item: tuple[Callable[..., Any], tuple]) -> Any:
    fn, args = item
    return fn(*args)


def _ray(fn: Callable[..., Any], tasks: Sequence[tuple], workers: int, address: str | None) -> Iterator[Any]:
    try:
        import ray
    except ImportError as exc:  # pragma: no cover - ray is pinned in requirements/python.txt
        raise RuntimeError("engine 'ray' needs the ray package (pip install ray; pinned in requirements/python.txt)") from exc
    started_here = not ray.is_initialized()
    if started_here:
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
        if address is None:
            kwargs.update(num_cpus=workers, object_store_memory=RAY_OBJECT_STORE_BYTES)
        ray.init(address=address, **kwargs)
    try:
        remote = ray.remote(num_cpus=1, max_retries=2)(fn)
        pending = [remote.remote(*args) for args in tasks]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        if started_here:
            ray.shutdown()


def fan_out(fn: Callable[..., Any], tasks: Sequence[tuple], engine: str = "process", workers: int = 1,
            ray_address: str | None = None) -> Iterator[Any]:
    """Yield fn(*task) for every task, as they finish, on the given engine (see the module docstring).

    fn must be a module-level function (it is pickled for the process pool and Ray)."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if not tasks:
        return
    if engine == "inline":
        for args in tasks:
            yield fn(*args)
    elif engine == "process":
        with mp.get_context("spawn").Pool(processes=min(workers, len(tasks))) as pool:
            yield from pool.imap_unordered(_call, [(fn, tuple(args)) for args in tasks])
    else:
        yield from _ray(fn, tasks, workers, ray_address)
