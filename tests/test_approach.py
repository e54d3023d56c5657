"""bayesgrasp_core.approach: the hand's swept volume against points (synthetic scenes, exact expectations)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bayesgrasp_core.approach import HandGeometry, HiddenSide, approach_blocked, continue_behind

TABLE_Z = 0.05


def _box(centre: tuple[float, float, float], half: float = 0.004, n: int = 6) -> np.ndarray:
    g = np.linspace(-half, half, n)
    return np.array(np.meshgrid(g, g, g)).reshape(3, -1).T + np.asarray(centre)


def test_an_object_between_the_fingers_is_free_one_under_a_finger_is_not() -> None:
    x = np.array([[0.15, 0.15, 0.08]])
    between = _box((0.15, 0.15, 0.08))  # where the grasped object sits
    # yaw 0: the fingers close along TCP y = (sin 0, -cos 0, 0) = -y_S, at +-4 cm from the TCP
    under_finger = _box((0.15, 0.15 + 0.046, 0.08))
    assert not approach_blocked(between, x, [0.0], TABLE_Z)[0]
    assert approach_blocked(under_finger, x, [0.0], TABLE_Z)[0]
    # rotated by 90 degrees the same obstacle sits beside the fingers, not under them
    assert not approach_blocked(under_finger, x, [math.pi / 2], TABLE_Z)[0]


def test_the_table_and_far_points_do_not_block_and_the_palm_does() -> None:
    x = np.array([[0.15, 0.15, TABLE_Z + 0.01]])
    table = np.column_stack([np.random.default_rng(0).uniform(0.0, 0.3, (500, 2)), np.full(500, TABLE_Z + 0.001)])
    far = _box((0.15, 0.30, 0.09))
    assert not approach_blocked(np.vstack([table, far]), x, [0.0], TABLE_Z)[0]
    tall_neighbour = _box((0.15 + 0.02, 0.15 + 0.08, TABLE_Z + 0.08))  # under the palm, beyond the finger
    assert approach_blocked(tall_neighbour, x, [0.0], TABLE_Z)[0]


def test_min_points_tolerates_noise() -> None:
    x = np.array([[0.15, 0.15, 0.08]])
    two_points = np.array([[0.15, 0.15 + 0.046, 0.08], [0.15, 0.15 + 0.047, 0.07]])
    assert not approach_blocked(two_points, x, [0.0], TABLE_Z, HandGeometry(min_points=3))[0]
    assert approach_blocked(two_points, x, [0.0], TABLE_Z, HandGeometry(min_points=1))[0]


def _wall_facing() -> np.ndarray:
    """The seen face of an object: a small vertical patch at x = 0.15 facing a camera far along -x."""
    y, z = np.meshgrid(np.linspace(0.145, 0.155, 6), np.linspace(0.06, 0.09, 6))
    return np.column_stack([np.full(y.size, 0.15), y.ravel(), z.ravel()])


def test_the_far_finger_meets_the_continued_side_only_when_closing_along_the_view() -> None:
    camera_S = np.array([-1.0, 0.15, 0.6])
    wall = _wall_facing()
    behind = continue_behind(wall, camera_S, TABLE_Z, HiddenSide(depth_m=0.03, step_m=0.01))
    assert behind.shape == (4 * len(wall), 3)
    np.testing.assert_allclose(np.unique(np.round(behind[:, 0], 4)), [0.15, 0.16, 0.17, 0.18])
    np.testing.assert_allclose(behind[:, 1:], np.tile(wall[:, 1:], (4, 1)), atol=5e-4)  # away from the camera: +x
    x = np.array([[0.13, 0.15, 0.08]])
    along, across = math.pi / 2, 0.0  # the jaw closes along TCP y = (sin t, -cos t): +-x at pi/2, +-y at 0
    assert not approach_blocked(wall, x, [along], TABLE_Z)[0]  # the seen face sits between the fingers
    assert approach_blocked(behind, x, [along], TABLE_Z)[0]  # the far finger lands where the object goes on
    assert not approach_blocked(behind, x, [across], TABLE_Z)[0]


def test_continue_behind_leaves_the_table_out_and_depth_zero_is_the_cloud() -> None:
    camera_S = np.array([-1.0, 0.15, 0.6])
    table = np.array([[0.1, 0.1, TABLE_Z + 0.001], [0.2, 0.2, TABLE_Z]])
    wall = _wall_facing()
    np.testing.assert_allclose(continue_behind(np.vstack([table, wall]), camera_S, TABLE_Z, HiddenSide(depth_m=0.0)),
                               wall)
    with pytest.raises(ValueError, match="step_m > 0"):
        HiddenSide(step_m=0.0)


def test_full_hidden_margin_moves_only_the_fingers_inner_faces_in() -> None:
    """The margin method's hand: its fingers' inner faces FINGER_MARGIN_M further in, the outer faces where they
    were; a point just inside a default finger's inner face blocks it only with the margin."""
    from bayesgrasp_core.posterior import GraspModels
    from sim_bridge.sim.methods import FINGER_MARGIN_M, make_policy

    hand, default = make_policy("full_hidden_margin", GraspModels.load()).config.hand, HandGeometry()
    assert hand.opening_m / 2 == pytest.approx(default.opening_m / 2 - FINGER_MARGIN_M)
    assert hand.opening_m / 2 + hand.finger_thickness_m == pytest.approx(default.opening_m / 2
                                                                         + default.finger_thickness_m)
    x_S = np.array([[0.15, 0.15, 0.05]])  # yaw 0: the fingers close along -y_S (TCP y = -y_S)
    inside = np.array([[0.15, 0.15 + default.opening_m / 2 - 0.6 * FINGER_MARGIN_M, 0.06 + 0.001 * k]
                       for k in range(5)])  # between the default fingers, within the margin of one of them
    assert not approach_blocked(inside, x_S, np.zeros(1), 0.0, default)[0]
    assert approach_blocked(inside, x_S, np.zeros(1), 0.0, hand)[0]
