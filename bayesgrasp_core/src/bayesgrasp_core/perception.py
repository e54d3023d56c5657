r"""From a depth frame to the object cloud P in the workspace frame S (the paper's Sec. II-A "Observation").

Back-projection (pinhole, REP 103 optical frame): a pixel (u, v) with depth z gives
:math:`p_C = z\,((u - c_x)/f_x, (v - c_y)/f_y, 1)` and :math:`p_S = T_{SW} T_{WC}\, p_C`. Pixels with no reading
(0, NaN, inf) or outside the mask are dropped, and so are points outside the workspace box (and, with
``floor_z_S_m`` > 0, those at or below that height: the table top; with ``table_scale``, after the frame's depth
scale, read off the table, was undone: :mod:`bayesgrasp_core.depth_scale`). P has exactly
``num_points`` (2048) points: a uniform random subset without replacement when there are more valid points; when
there are fewer but at least ``min_points``, all of them plus uniform draws with replacement (duplicates are
harmless to the encoder's mean pooling); fewer than ``min_points`` raise :class:`InsufficientPointsError`, an empty
mask :class:`EmptyMaskError`. The subset is drawn from a seeded generator, so a frame always gives the same P.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bayesgrasp_core.depth_scale import TableScaleConfig, undo_table_scale
from bayesgrasp_core.frame_errors import EmptyMaskError, InsufficientPointsError, InvalidFrameError, PerceptionError
from bayesgrasp_core.frames import back_project, invert_transform, transform_points

__all__ = ["CloudConfig", "PerceptionError", "EmptyMaskError", "InsufficientPointsError", "InvalidFrameError",
           "depth_to_cloud_S", "object_points_S", "subsample_indices"]


@dataclass
class CloudConfig:
    """Settings of the cloud extraction."""

    num_points: int = 2048
    """|P| (the paper: 2048)."""
    min_points: int = 128
    """Fewer valid object points than this is an error."""
    workspace_size_m: float = 0.30
    """Points outside [0, size]^3 in S are dropped."""
    floor_z_S_m: float = 0.0
    """Points at or below this height in S are dropped too: the table top plus a margin drops the table pixels a mask
    lets through (0: the workspace box alone)."""
    seed: int = 0
    """Seed of the subsampling."""
    table_scale: TableScaleConfig | None = None
    """Undo each frame's depth scale, read off the table pixels (:mod:`bayesgrasp_core.depth_scale`), before the
    workspace box crops the points; None: the raw depth (the paper's pipeline)."""


def object_points_S(
    depth_m: np.ndarray, mask: np.ndarray, K: np.ndarray, T_WC: np.ndarray, T_WS: np.ndarray,
    config: CloudConfig | None = None,
) -> np.ndarray:
    """Every valid object point (M, 3) float64 in S, metres, of one frame: masked, with a reading, inside the workspace
    box (and above ``floor_z_S_m``); the arguments as :func:`depth_to_cloud_S`'s. Raises InvalidFrameError,
    EmptyMaskError."""
    cfg = config if config is not None else CloudConfig()
    if depth_m.ndim != 2 or mask.shape != depth_m.shape:
        raise InvalidFrameError(f"depth {depth_m.shape} and mask {mask.shape} must be the same (H, W)")
    for name, T in (("T_WC", T_WC), ("T_WS", T_WS)):
        if T.shape != (4, 4) or not np.isfinite(T).all():
            raise InvalidFrameError(f"{name} must be a finite 4x4 transform")
    if K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InvalidFrameError("K must be a finite 3x3 pinhole matrix with fx, fy > 0")
    valid = mask.astype(bool) & np.isfinite(depth_m) & (depth_m > 0)
    if not mask.any():
        raise EmptyMaskError("no object pixel in the mask (empty workspace?)")
    p_S = transform_points(invert_transform(T_WS) @ T_WC, back_project(depth_m.astype(np.float64), K, valid))
    if cfg.table_scale is not None:
        p_S, _ = undo_table_scale(p_S, depth_m, mask, K, T_WC, T_WS, cfg.table_scale)
    inside = np.all((p_S >= 0.0) & (p_S <= cfg.workspace_size_m), axis=1)
    if cfg.floor_z_S_m > 0.0:
        inside &= p_S[:, 2] > cfg.floor_z_S_m
    return p_S[inside]


def subsample_indices(n: int, config: CloudConfig | None = None) -> np.ndarray:
    """The (num_points,) indices into n valid points that make P (the module docstring's rule, seeded).
    Raises InsufficientPointsError when n < min_points."""
    cfg = config if config is not None else CloudConfig()
    if n < cfg.min_points:
        raise InsufficientPointsError(f"{n} valid object points in the workspace, at least {cfg.min_points} needed")
    rng = np.random.default_rng(cfg.seed)
    if n >= cfg.num_points:
        return rng.choice(n, cfg.num_points, replace=False)
    return np.concatenate([np.arange(n), rng.integers(0, n, cfg.num_points - n)])


def depth_to_cloud_S(
    depth_m: np.ndarray, mask: np.ndarray, K: np.ndarray, T_WC: np.ndarray, T_WS: np.ndarray,
    config: CloudConfig | None = None,
) -> tuple[np.ndarray, int]:
    """The object cloud P (num_points, 3) float32 in S, metres, and the number of valid object points it came from.

    Args:
        depth_m: (H, W) metric depth; 0 / NaN / inf = no reading.
        mask: (H, W) bool, True on objects.
        K: (3, 3) intrinsics.
        T_WC: (4, 4) camera (optical) pose in W.
        T_WS: (4, 4) workspace pose in W.
    """
    p_S = object_points_S(depth_m, mask, K, T_WC, T_WS, config)
    return p_S[subsample_indices(len(p_S), config)].astype(np.float32), len(p_S)
