"""bayesgrasp_core.approach: the hand's swept volume against points (synthetic scenes, exact expectations)."""

from __future__ import annotations

import math

import numpy as np

from bayesgrasp_core.approach import HandGeometry, approach_blocked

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
