"""bayesgrasp_ros.tf_buffer against hand-made transforms: composition through the tree, interpolation (linear
translation, slerp), exact stamps, latest common time, bounded history, and the three errors."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from bayesgrasp_core.frames import make_transform, rot_z
from bayesgrasp_ros.tf_buffer import (
    BufferConfig,
    ConnectivityError,
    ExtrapolationError,
    LookupError,
    TransformBuffer,
    TransformError,
    interpolate_transform,
)


def _T(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    return make_transform(rot_z(yaw), np.array([x, y, z]))


@pytest.fixture
def buf() -> TransformBuffer:
    b = TransformBuffer()
    b.set_transform("world", "base", _T(1.0, 0.0, 0.0), 0.0, static=True)
    b.set_transform("base", "hand", _T(0.0, 0.0, 0.5), 10.0)
    b.set_transform("base", "hand", _T(0.0, 1.0, 0.5, math.pi / 2), 12.0)
    b.set_transform("hand", "camera", _T(0.1, 0.0, 0.0), 0.0, static=True)
    return b


def test_exact_stamps_compose_through_the_tree(buf: TransformBuffer) -> None:
    T = buf.lookup("world", "camera", 10.0)
    np.testing.assert_allclose(T, _T(1.0, 0.0, 0.5) @ _T(0.1, 0.0, 0.0), atol=1e-12)
    T = buf.lookup("world", "camera", 12.0)  # the camera 10 cm along the hand's x, which is world y at 12 s
    np.testing.assert_allclose(T[:3, 3], [1.0, 1.1, 0.5], atol=1e-12)


def test_interpolation_is_linear_in_translation_and_slerp_in_rotation(buf: TransformBuffer) -> None:
    T = buf.lookup("base", "hand", 11.5)  # 3/4 of the way
    np.testing.assert_allclose(T[:3, 3], [0.0, 0.75, 0.5], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], rot_z(0.75 * math.pi / 2), atol=1e-12)
    # the inverse lookup is the inverse transform
    np.testing.assert_allclose(buf.lookup("hand", "world", 11.5) @ buf.lookup("world", "hand", 11.5), np.eye(4),
                               atol=1e-12)


def test_slerp_takes_the_short_way_round() -> None:
    T = interpolate_transform(_T(0, 0, 0, math.radians(170)), _T(0, 0, 0, math.radians(-170)), 0.5)
    np.testing.assert_allclose(T[:3, :3], rot_z(math.pi), atol=1e-9)


def test_latest_common_time_for_time_zero(buf: TransformBuffer) -> None:
    buf.set_transform("world", "table", _T(0.0, 0.0, -1.0), 11.0)
    buf.set_transform("world", "table", _T(0.0, 0.0, -1.0), 11.2)
    # table's newest is 11.2, hand's 12: the common latest time is 11.2
    T = buf.lookup("table", "hand", 0.0)
    np.testing.assert_allclose(T[:3, 3], [1.0, 0.6, 1.5], atol=1e-12)
    np.testing.assert_allclose(buf.lookup("world", "camera", None), buf.lookup("world", "camera", 12.0))


def test_extrapolation_errors_name_the_edge_and_the_times(buf: TransformBuffer) -> None:
    with pytest.raises(ExtrapolationError, match=r"into the future.*12\.5.*\[10\.0+, 12\.0+\]"):
        buf.lookup("world", "camera", 12.5)
    with pytest.raises(ExtrapolationError, match="into the past"):
        buf.lookup("world", "camera", 9.0)
    np.testing.assert_allclose(buf.lookup("world", "base", 1e6), _T(1.0, 0.0, 0.0))  # static: any time


def test_unknown_frames_and_disconnected_trees(buf: TransformBuffer) -> None:
    with pytest.raises(LookupError, match="'nowhere' does not exist"):
        buf.lookup("world", "nowhere", 10.0)
    buf.set_transform("map", "robot", _T(0, 0, 0), 0.0, static=True)
    with pytest.raises(ConnectivityError, match="not in one tree"):
        buf.lookup("world", "robot", 10.0)


def test_history_is_bounded_by_cache_time_and_entries() -> None:
    b = TransformBuffer(BufferConfig(cache_time_s=1.0, max_entries=5))
    for k in range(40):
        b.set_transform("world", "hand", _T(0.1 * k, 0, 0), 0.1 * k)
    with pytest.raises(ExtrapolationError, match="into the past"):
        b.lookup("world", "hand", 3.0)  # older than 5 entries back
    np.testing.assert_allclose(b.lookup("world", "hand", 3.55)[:3, 3], [3.55, 0, 0], atol=1e-9)
    b2 = TransformBuffer(BufferConfig(cache_time_s=1.0))
    for k in range(40):
        b2.set_transform("world", "hand", _T(0.1 * k, 0, 0), 0.1 * k)
    with pytest.raises(ExtrapolationError):
        b2.lookup("world", "hand", 2.8)  # more than 1 s behind the newest (3.9 s)
    b2.lookup("world", "hand", 2.95)


def test_out_of_order_arrivals_are_sorted_and_bad_input_refused() -> None:
    b = TransformBuffer()
    for t in (3.0, 1.0, 2.0):
        b.set_transform("world", "hand", _T(t, 0, 0), t)
    np.testing.assert_allclose(b.lookup("world", "hand", 1.5)[:3, 3], [1.5, 0, 0])
    with pytest.raises(ValueError, match="non-finite"):
        b.set_transform("world", "hand", np.full((4, 4), np.nan), 4.0)
    with pytest.raises(ValueError, match="bad frames"):
        b.set_transform("hand", "hand", np.eye(4), 4.0)
    with pytest.raises(ValueError, match="dynamic"):
        b.set_transform("world", "hand", np.eye(4), 4.0, static=True)


def test_wait_lookup_waits_for_a_transform_in_flight() -> None:
    b = TransformBuffer()
    b.set_transform("world", "hand", _T(0, 0, 0), 1.0)
    timer = threading.Timer(0.2, lambda: b.set_transform("world", "hand", _T(2, 0, 0), 3.0))
    timer.start()
    try:
        T = b.wait_lookup("world", "hand", 2.0, timeout_s=10.0)
    finally:
        timer.join()
    np.testing.assert_allclose(T[:3, 3], [1.0, 0, 0])
    with pytest.raises(ExtrapolationError):  # older than the history: no wait helps, fails at once
        b.wait_lookup("world", "hand", 0.5, timeout_s=10.0)


def test_loops_deep_chains_and_too_many_frames_are_refused_and_the_tree_stays_usable() -> None:
    """Regressions from fuzzing /tf (tests/test_fuzz_nodes.py): before, a loop (camera -> world while world ->
    camera was static) made the world -> camera lookup return the identity, and huge translations a NaN pose."""
    b = TransformBuffer(BufferConfig(max_frames=7))
    b.set_transform("world", "camera", _T(0.5, 0, 0), 0.0, static=True)
    with pytest.raises(ValueError, match="loop"):
        b.set_transform("camera", "world", np.eye(4), 1.0)
    b.set_transform("a", "b", np.eye(4), 1.0)
    with pytest.raises(ValueError, match="loop"):
        b.set_transform("b", "a", np.eye(4), 1.0)
    np.testing.assert_allclose(b.lookup("world", "camera")[:3, 3], [0.5, 0, 0])
    for parent, child in (("c0", "c1"), ("c1", "c2")):  # the 7th frame
        b.set_transform(parent, child, np.eye(4), 1.0)
    with pytest.raises(ValueError, match="max_frames"):
        b.set_transform("world", "one_too_many", np.eye(4), 1.0)
    deep = TransformBuffer(BufferConfig(max_depth=3))
    for parent, child in (("f0", "f1"), ("f1", "f2"), ("f2", "f3")):
        deep.set_transform(parent, child, np.eye(4), 1.0)
    with pytest.raises(ValueError, match="exceed"):
        deep.set_transform("f3", "f4", np.eye(4), 1.0)
    huge = np.eye(4)
    huge[:3, 3] = 1e308
    b2 = TransformBuffer()
    b2.set_transform("world", "hand", huge, 1.0)
    b2.set_transform("hand", "camera", huge, 0.0, static=True)
    with pytest.raises(TransformError, match="not finite"):
        b2.lookup("world", "camera", 1.0)
