"""The one ``main()`` body of the suite's nodes: init, build, spin, shut down cleanly (ros2/examples' pattern), and
torch's thread count per node."""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node

__all__ = ["run_node", "limit_torch_threads", "signal_stops", "stopped_by_signal", "SHUTDOWN_GRACE_S"]

SHUTDOWN_GRACE_S = 1.0
"""Seconds the clean-up after a signal may take (executor, node, context) before the process exits anyway: every
executable stops on the first SIGINT or SIGTERM (docs/reliability.md, "Shutdown")."""


def run_node(make_node: Callable[[], Node], name: str, *, threads: int = 1,
             config_errors: tuple[type[BaseException], ...] = (ValueError,),
             on_start: Callable[[Node], int] | None = None, args: list[str] | None = None,
             exit_process: bool = True) -> int:
    """Run a node until shutdown; returns the process exit code.

    Args:
        make_node: builds the node (after rclpy.init).
        name: prefix of the message printed when building fails with one of config_errors (exit code 2).
        threads: executor threads (1: a single-threaded executor).
        on_start: called once before spinning; its return value becomes the exit code (e.g. 1 when autostart fails).
        args: ROS arguments (default: sys.argv).
        exit_process: end the process right after the clean-up (an executable's main); False returns the code.
    """
    rclpy.init(args=args)
    node: Node | None = None
    executor = None
    code = 0
    try:
        node = make_node()
        executor = MultiThreadedExecutor(num_threads=threads) if threads > 1 else SingleThreadedExecutor()
        executor.add_node(node)
        if on_start is not None:
            code = on_start(node)
        executor.spin()
    except config_errors as err:
        if not rclpy.ok():
            pass  # a signal during construction: a clean stop
        else:
            print(f"{name}: {err}", file=sys.stderr)
            code = 2
    except BaseException as err:  # noqa: BLE001 - sorted by stopped_by_signal, re-raised otherwise
        if not stopped_by_signal(err):
            raise
    finally:
        # callbacks still in flight (a request waiting for a frame, a plan, a trajectory slice) must not hold the
        # process past a signal: the clean-up gets SHUTDOWN_GRACE_S, then the process exits with the code it has
        watchdog = threading.Timer(SHUTDOWN_GRACE_S, _exit_now, args=(code,))
        watchdog.daemon = True
        watchdog.start()
        if executor is not None:
            executor.shutdown(timeout_sec=SHUTDOWN_GRACE_S)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        watchdog.cancel()
    if exit_process:
        _exit_now(code)  # skip the interpreter's teardown of torch & co. (~1 s): the node has cleaned up above
    return code


def stopped_by_signal(err: BaseException) -> bool:
    """True for the ways a signal ends a spin: KeyboardInterrupt, ExternalShutdownException, or any error raised while
    the context is already shut down (rclpy then raises RCLError from its wait set or from creating the spin's
    timeout timer, a race between the signal handler and ``spin_once``)."""
    if isinstance(err, (KeyboardInterrupt, ExternalShutdownException)):
        return True
    return isinstance(err, Exception) and not rclpy.ok()


@contextmanager
def signal_stops() -> Iterator[None]:
    """Treat a signal that ends the enclosed spinning as a clean stop (see stopped_by_signal); other errors pass."""
    try:
        yield
    except BaseException as err:  # noqa: BLE001 - re-raised unless a signal caused it
        if not stopped_by_signal(err):
            raise


def _exit_now(code: int) -> None:
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def limit_torch_threads(threads: int) -> None:
    """Set torch's intra-op threads of this node (``torch_threads`` parameter, default 1).

    Measured here (2 cores): segmentation_node and infer_node with torch's default 2 threads each, at a 15 Hz camera,
    made the segmentation node spend ~50 ms of CPU per frame (threads of two processes spinning on two cores) and the
    map_only service ~0.8 s per request; alone, one thread costs little: the segmenter 10.0 vs 6.3 ms, plan() to the
    MAP 134 vs 127 ms.
    """
    import torch

    if threads < 1:
        raise ValueError(f"torch_threads must be >= 1, got {threads}")
    torch.set_num_threads(threads)
