"""bayesgrasp_core.train.visibility: which occupancy queries one depth frame did not see."""

from __future__ import annotations

import numpy as np

from bayesgrasp_core.train.visibility import occluded_queries

K = np.array([[100.0, 0.0, 32.0], [0.0, 100.0, 24.0], [0.0, 0.0, 1.0]])


def _looking_down(height_m: float) -> np.ndarray:
    """T_WC of a camera height_m above the origin, optical axis down (-z of W), image x along +x of W."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.0, 0.0, height_m]
    return T


def test_points_behind_the_surface_outside_the_image_or_without_reading_are_hidden() -> None:
    depth = np.full((48, 64), 0.5)  # a plane 0.5 m below the camera: z = 0 of W
    depth[:, :8] = 0.0  # no reading in the leftmost columns
    T_WC, T_WS = _looking_down(0.5), np.eye(4)
    queries = np.array([[0.0, 0.0, 0.1],      # in front of the plane: seen (free space)
                        [0.0, 0.0, 0.002],    # on the plane within the margin: seen
                        [0.0, 0.0, -0.02],    # under the plane: hidden
                        [1.0, 0.0, 0.0],      # outside the image: hidden
                        [-0.14, 0.0, 0.0],    # a pixel without reading (column 4): hidden
                        [0.0, 0.0, 0.7]])     # behind the camera: hidden
    assert occluded_queries(depth, K, T_WC, T_WS, queries).tolist() == [False, False, True, True, True, True]


def test_the_workspace_pose_moves_the_queries_into_the_world() -> None:
    depth = np.full((48, 64), 0.5)
    T_WS = np.eye(4)
    T_WS[:3, 3] = [0.0, 0.0, -0.05]  # S sits 5 cm below W: z = 0.04 of S is 1 cm under the plane
    hidden = occluded_queries(depth, K, _looking_down(0.5), T_WS, np.array([[0.0, 0.0, 0.04], [0.0, 0.0, 0.06]]))
    assert hidden.tolist() == [True, False]
