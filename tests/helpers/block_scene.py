"""A scene small enough to check by hand: a 4 cm block on a table, seen straight down by a 160 x 120 camera 0.55 m
above the table (the two-view data's and the depth scale's tests)."""

from __future__ import annotations

import math

import numpy as np

from bayesgrasp_core.frames import make_transform, rot_x

__all__ = ["K", "BlockMask", "block_shard", "camera_down"]

K = np.array([[300.0, 0, 80], [0, 300.0, 60], [0, 0, 1]])


class BlockMask:
    """A stand-in U-Net: the block's pixels (rows 40-79, columns 60-99) as objects."""

    def mask(self, depth_m: np.ndarray) -> np.ndarray:
        out = np.zeros(depth_m.shape, dtype=bool)
        out[40:80, 60:100] = True
        return out


def camera_down(x_m: float) -> np.ndarray:
    """T_WC of a camera looking straight down from (x_m, 0.15, 0.6) in W (S = W in these scenes)."""
    return make_transform(rot_x(math.pi), np.array([x_m, 0.15, 0.6]))


def block_shard(views: bool) -> dict[str, np.ndarray]:
    """One scene: a 4 cm block seen from above by a camera at x = 0.15 m (and, with views, a second at x = 0.25 m)."""
    depth_mm = np.full((1, 120, 160), 550, dtype=np.uint16)
    depth_mm[0, 40:80, 60:100] = 510
    arrays = {"depth_mm": depth_mm, "K": K[None], "T_WC": camera_down(0.15)[None], "T_WS": np.eye(4)[None],
              "points_S": np.zeros((1, 64, 3), dtype=np.float32), "points_valid": np.array([7]),
              "grasp_success": np.array([[True, False]])}
    if views:
        arrays.update(view_depth_mm=depth_mm[:, None], view_mask=np.ones((1, 1, 120, 160), bool),
                      view_T_WC=camera_down(0.25)[None, None])
    return arrays
