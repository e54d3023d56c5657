r"""A depth frame's scale error, estimated from the table plane (beyond the paper: what a cell with several cameras
needs before it pools their clouds, and what moves one camera's cloud off its objects; ``CloudConfig.table_scale``
applies it in :func:`bayesgrasp_core.perception.object_points_S`).

A depth camera may scale a whole frame: the measured depth is :math:`d' = g\,d`. The simulator's "dex" noise draws
:math:`g \sim \Gamma(1000, 0.001)` per frame (standard deviation 3.2 %, about 2 cm at the protocol's 0.6 m), and real
cameras drift likewise with temperature and calibration. Every point then moves along its ray from the camera centre
:math:`c`: :math:`p' = c + g\,(p - c)`. One camera's cloud moves as a whole; two cameras' clouds of the same object
no longer meet (their scales differ by 4.5 % on average). The pixels that see the table, whose height
:math:`z_T` in S is known, give :math:`g = (z'_S - c_z) / (z_T - c_z)`; the median over the non-object pixels whose
back-projected height lies within ``band_m`` of the plane is the frame's estimate, and :math:`p = c + (p' - c) / g`
undoes it (:func:`rescale_points_S`). :func:`undo_table_scale` does both and keeps the raw points when the frame
sees too little table or the estimate is off by more than ``max_scale_error`` (a table not where the configuration
says it is, rather than a scale error).

Shapes: depth (H, W) metres (0 / NaN = no reading), mask (H, W) bool (True on objects), K (3, 3), T_WC and T_WS
(4, 4) in W; points (N, 3) in S, metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bayesgrasp_core.frame_errors import InsufficientPointsError, InvalidFrameError
from bayesgrasp_core.frames import camera_centre_S, invert_transform

__all__ = ["TableScaleConfig", "table_depth_scale", "rescale_points_S", "undo_table_scale", "served_table_scale"]


@dataclass(frozen=True)
class TableScaleConfig:
    """Where the table is and which pixels count as seeing it."""

    table_height_S_m: float = 0.05
    """The table top's height in S (the protocol's workspace: 5 cm above S's origin)."""
    band_m: float = 0.03
    """Non-object pixels whose back-projected height lies within this of the table count as table pixels (the
    scale error moves a pixel by at most a few cm at the protocol's range)."""
    min_table_pixels: int = 500
    """Fewer table pixels than this (among those looked at): no estimate (InsufficientPointsError)."""
    pixel_stride: int = 2
    """Every this-th row and column is looked at: 4x fewer pixels than all, about 9x faster, and on the test split's
    100 frames the estimate moves by at most 1e-4 against every pixel's (docs/benchmarks/table_scale_cost.json)."""
    max_scale_error: float = 0.15
    """:func:`undo_table_scale` trusts an estimate g with |g - 1| at most this (the simulator's noise: 3.2 % standard
    deviation, so 4.7 of them)."""

    def __post_init__(self) -> None:
        if not math.isfinite(self.table_height_S_m):
            raise ValueError(f"table_height_S_m must be finite, got {self.table_height_S_m}")
        if not (self.band_m > 0 and self.max_scale_error > 0 and self.min_table_pixels >= 1 and self.pixel_stride >= 1):
            raise ValueError(f"band_m and max_scale_error must be > 0, min_table_pixels and pixel_stride >= 1: {self}")


def table_depth_scale(depth_m: np.ndarray, object_mask: np.ndarray, K: np.ndarray, T_WC: np.ndarray,
                      T_WS: np.ndarray, config: TableScaleConfig | None = None) -> float:
    """The frame's depth scale g (measured depth / true depth) from its table pixels (the module docstring).

    Raises InvalidFrameError for mismatched shapes, InsufficientPointsError when fewer than ``min_table_pixels``
    pixels see the table (none do from a camera level with it)."""
    cfg = config if config is not None else TableScaleConfig()
    if depth_m.ndim != 2 or object_mask.shape != depth_m.shape:
        raise InvalidFrameError(f"depth {depth_m.shape} and mask {object_mask.shape} must be the same (H, W)")
    T_SC = invert_transform(T_WS) @ T_WC
    height_m = cfg.table_height_S_m - T_SC[2, 3]  # the table below the camera centre c
    if abs(height_m) < 1e-6:
        raise InsufficientPointsError("the camera is level with the table: no pixel can measure the depth scale")
    # a pixel's back-projected height is z_S = c_z + d * rise(u, v): rise is the third row of R_SC times its ray
    r = T_SC[2, :3]
    step = cfg.pixel_stride
    h, w = depth_m.shape
    u, v = np.arange(0, w, step), np.arange(0, h, step)
    rise = (r[0] * (u - K[0, 2]) / K[0, 0])[None, :] + (r[1] * (v - K[1, 2]) / K[1, 1])[:, None] + r[2]
    depth = depth_m[::step, ::step]
    with np.errstate(invalid="ignore"):  # NaN depth: no reading, never within the band
        drop_m = depth * rise  # z_S - c_z of every pixel looked at
        near = (np.abs(drop_m - height_m) < cfg.band_m) & (depth > 0) & ~object_mask[::step, ::step].astype(bool)
    table = drop_m[near].astype(np.float64)
    if len(table) < cfg.min_table_pixels:
        raise InsufficientPointsError(f"{len(table)} table pixels, fewer than {cfg.min_table_pixels}: no depth scale")
    return float(np.median(table) / height_m)


def rescale_points_S(points_S: np.ndarray, centre_S: np.ndarray, scale: float) -> np.ndarray:
    """Points (N, 3) in S seen by a camera at centre_S (3,) whose depth was scaled by ``scale``, moved back along
    their rays: c + (p - c) / scale. Raises ValueError for a scale that is not finite and positive."""
    if not np.isfinite(scale) or scale <= 0.0:
        raise ValueError(f"a depth scale must be finite and positive, got {scale}")
    centre = np.asarray(centre_S, dtype=np.float64)
    return centre + (np.asarray(points_S, dtype=np.float64) - centre) / scale


def undo_table_scale(points_S: np.ndarray, depth_m: np.ndarray, object_mask: np.ndarray, K: np.ndarray,
                     T_WC: np.ndarray, T_WS: np.ndarray, config: TableScaleConfig | None = None,
                     ) -> tuple[np.ndarray, float | None]:
    """The frame's points (N, 3) in S moved back along their rays by the frame's depth scale, and that scale; the
    points unchanged and None when the frame gives no trusted estimate (too few table pixels, or |g - 1| beyond
    ``max_scale_error``). Raises InvalidFrameError as :func:`table_depth_scale`."""
    cfg = config if config is not None else TableScaleConfig()
    try:
        scale = table_depth_scale(depth_m, object_mask, K, T_WC, T_WS, cfg)
    except InsufficientPointsError:
        return points_S, None
    if abs(scale - 1.0) > cfg.max_scale_error:
        return points_S, None
    return rescale_points_S(points_S, camera_centre_S(T_WC, T_WS), scale), scale


def served_table_scale(enabled: bool, table_height_S_m: float) -> TableScaleConfig | None:
    """The nodes' ``table_depth_scale`` / ``table_height_S_m`` parameters as ``CloudConfig.table_scale``: None when
    off. Raises ValueError (with the reason) for a table height that is not finite."""
    config = TableScaleConfig(table_height_S_m=float(table_height_S_m))  # checked even when off
    return config if enabled else None
