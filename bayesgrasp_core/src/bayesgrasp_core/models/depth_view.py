r"""What the camera saw in front of and behind a point: the depth image as a projective (truncated) signed distance.

The object cloud P holds only the segmented objects, so the occupancy planes cannot tell space the camera *saw empty*
(it looked through it at the table) from space it *could not see* (behind an object): neither holds a point. That
is the commonest failure of the MAP: with a single side view, a grasp whose jaw closes along the viewing direction
puts the far finger down behind the object, and those grasps collide on the approach about three times as often as
grasps closing across the view (docs/training.md, "The depth image as an input"). The full depth frame, table
included, answers the question directly. For a point :math:`p` in S with camera coordinates
:math:`p_C = T_{CS}\, p = (x, y, z)` and pixel :math:`(u, v) = (f_x x / z + c_x, f_y y / z + c_y)`, the observed
depth :math:`d(u, v)` (bilinear, 0 where the sensor gave no reading or outside the image) gives

.. math::
   b(p) = \operatorname{clip}\!\Big(\frac{z - d(u, v)}{\tau}, -1, 1\Big),

-1: the camera saw through p to a surface at least :math:`\tau` behind it (free space); 0: p is on the observed
surface; +1: p lies at least :math:`\tau` behind what the camera saw (hidden: inside an object or in its shadow), or
the camera has no reading there. It is the projective TSDF of volumetric grasp planners (VGN, GIGA), evaluated only
where a ratio member asks (its gripper grid, :class:`bayesgrasp_core.models.ratio.RatioConfig.depth_inputs`), and it
is differentiable in p (through z and the bilinear depth) inside the truncation band.

The image is subsampled by ``stride`` (every stride-th pixel of every stride-th row, the intrinsics scaled to match)
to keep a training set's frames in memory; the same function builds the view at training and at planning time.
Coordinates follow :mod:`bayesgrasp_core.train.visibility`: pixel (i, j) spans [i, i + 1) x [j, j + 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor
from torch.nn import functional as F

__all__ = ["DEPTH_STRIDE", "DEPTH_TRUNCATION_M", "DepthView", "depth_view_of", "behind_surface"]

DEPTH_STRIDE = 4
"""Subsampling of the depth frame: 640 x 480 -> 160 x 120, one pixel ~7 mm at the benchmark camera's 0.6 m."""
DEPTH_TRUNCATION_M = 0.03
"""tau: the distance in front of / behind the observed surface at which b(p) saturates (a finger's width)."""


@dataclass
class DepthView:
    """Depth frames (B, 1, H, W) metres (0: no reading), their intrinsics K (B, 3, 3) in the frames' pixels, and the
    poses T_CS (B, 4, 4) that map S into each camera's optical frame (OpenCV axes)."""

    depth_m: Tensor
    K: Tensor
    T_CS: Tensor

    def select(self, index: Tensor) -> "DepthView":
        """The views at index (K,) -> batch K."""
        return DepthView(self.depth_m[index], self.K[index], self.T_CS[index])


def depth_view_of(depth_m: np.ndarray, K: np.ndarray, T_WC: np.ndarray, T_WS: np.ndarray,
                  stride: int = DEPTH_STRIDE, dtype: torch.dtype = torch.float32, unit_m: float = 1.0) -> DepthView:
    """The view of one frame depth_m (H, W) in units of unit_m metres (1: metres; 0.001: a dataset's depth_mm), K
    (3, 3), T_WC (4, 4), T_WS (4, 4), or of a batch of them with a leading axis B on every argument. Non-finite or
    negative depths count as no reading (0)."""
    depth = np.asarray(depth_m)
    if depth.ndim == 2:
        depth, K, T_WC, T_WS = depth[None], np.asarray(K)[None], np.asarray(T_WC)[None], np.asarray(T_WS)[None]
    if depth.ndim != 3 or stride < 1:
        raise ValueError(f"depth_m must be (H, W) or (B, H, W) and stride >= 1, got {depth.shape}, {stride}")
    sub = depth[:, ::stride, ::stride].astype(np.float64) * unit_m  # subsampled first: a data set's frames stay small
    sub = np.where(np.isfinite(sub) & (sub > 0.0), sub, 0.0)
    K_sub = np.array(K, dtype=np.float64)
    K_sub[:, :2, :] /= stride
    T_CS = np.linalg.inv(np.asarray(T_WC, dtype=np.float64)) @ np.asarray(T_WS, dtype=np.float64)
    return DepthView(torch.as_tensor(sub[:, None], dtype=dtype), torch.as_tensor(K_sub, dtype=dtype),
                     torch.as_tensor(T_CS, dtype=dtype))


def behind_surface(view: DepthView, points_S: Tensor, truncation_m: float = DEPTH_TRUNCATION_M) -> Tensor:
    """b(p) of the module docstring for points_S (B, N, 3) in S, metres, seen in view (batch B): shape (B, N)."""
    T = view.T_CS.to(points_S.dtype)
    p_C = points_S @ T[:, :3, :3].transpose(1, 2) + T[:, None, :3, 3]
    z = p_C[..., 2].clamp_min(1e-3)
    K = view.K.to(points_S.dtype)
    u = K[:, None, 0, 0] * p_C[..., 0] / z + K[:, None, 0, 2]
    v = K[:, None, 1, 1] * p_C[..., 1] / z + K[:, None, 1, 2]
    h, w = view.depth_m.shape[-2:]
    grid = torch.stack([2.0 * u / w - 1.0, 2.0 * v / h - 1.0], dim=-1)[:, :, None, :]  # (B, N, 1, 2)
    observed = F.grid_sample(view.depth_m.to(points_S.dtype), grid, mode="bilinear", padding_mode="zeros",
                             align_corners=False)[:, 0, :, 0]
    return ((z - observed) / truncation_m).clamp(-1.0, 1.0)
