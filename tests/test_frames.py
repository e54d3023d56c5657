"""bayesgrasp_core.frames.FrameTree: lookups through the tree match the composed transforms."""

from __future__ import annotations

import numpy as np
import pytest

from bayesgrasp_core.frames import FrameTree, invert_transform, make_transform, rot_x, rot_z


def _T(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return make_transform(rot_z(rng.uniform(-3, 3)) @ rot_x(rng.uniform(-3, 3)), rng.uniform(-1, 1, 3))


def test_lookup_composes_through_the_common_ancestor() -> None:
    T_WB, T_BC, T_WS = _T(1), _T(2), _T(3)
    tree = FrameTree()
    tree.set("world", "base", T_WB)
    tree.set("base", "camera_optical", T_BC)
    tree.set("world", "workspace", T_WS)
    np.testing.assert_allclose(tree.lookup("world", "camera_optical"), T_WB @ T_BC, atol=1e-12)
    np.testing.assert_allclose(tree.lookup("workspace", "camera_optical"), invert_transform(T_WS) @ T_WB @ T_BC,
                               atol=1e-12)
    np.testing.assert_allclose(tree.lookup("camera_optical", "world"), invert_transform(T_WB @ T_BC), atol=1e-12)
    np.testing.assert_allclose(tree.lookup("base", "base"), np.eye(4))
    assert tree.frames() == ["base", "camera_optical", "workspace", "world"]


def test_unconnected_frames_give_none_and_an_edge_can_be_replaced() -> None:
    tree = FrameTree()
    tree.set("world", "a", _T(4))
    tree.set("other_root", "b", _T(5))
    assert tree.lookup("world", "b") is None
    tree.set("world", "a", _T(6))
    np.testing.assert_allclose(tree.lookup("world", "a"), _T(6))
    with pytest.raises(ValueError):
        tree.set("a", "a", np.eye(4))
