r"""One object cloud from several depth cameras, and the posterior on it (beyond the paper: a cell with more than one
camera; the benchmark's protocol keeps one view, so this is a setting of its own).

Each frame :math:`k` is segmented by the U-Net and back-projected as in :mod:`bayesgrasp_core.perception` (the paper's
Sec. II-A), :math:`p_S = T_{SW} T_{WC_k} p_{C_k}`; the valid object points of all frames are pooled and P is drawn
from the pool by the same seeded rule as one frame's (``num_points``, without replacement when there are enough),
so each view contributes in proportion to the object pixels it saw. Each point keeps its own camera centre
:math:`c_k` (``ray_origins_S``): an occupancy network that reads the view (``view_inputs``) gets every point's true
viewing ray :math:`(p - c_k) / \lVert p - c_k \rVert`, and the points of the second view tell it the far side the
first one could not see. The rest of the inference (prior HMC, ratio ensemble, gHMC, the MAP; Eqs. 3-4, Sec. III)
runs on P unchanged, with the first frame as "the view" for whatever reads one camera (``viewpoint_S``: the
unseen-side check, a ratio with view inputs; the depth view of weights that read the frame).

Shapes: a frame's depth (H, W) metres, K (3, 3), T_WC (4, 4); P (num_points, 3) and its ray origins (num_points, 3)
in S, metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bayesgrasp_core.frames import camera_centre_S
from bayesgrasp_core.grasp_models import GraspModels
from bayesgrasp_core.perception import CloudConfig, EmptyMaskError, object_points_S, subsample_indices
from bayesgrasp_core.plan_types import PlanConfig, PlanResult
from bayesgrasp_core.posterior import plan_points, stopwatch

__all__ = ["CameraFrame", "FusedCloud", "fuse_frames", "plan_frames"]


@dataclass(frozen=True)
class CameraFrame:
    """One depth frame: depth (H, W) metres (0 / NaN = no reading), K (3, 3), T_WC (4, 4) the optical frame in W."""

    depth_m: np.ndarray
    K: np.ndarray
    T_WC: np.ndarray


@dataclass(frozen=True)
class FusedCloud:
    """P (num_points, 3) float32 in S, each point's camera centre (num_points, 3) float32 in S, the valid object points
    pooled (the sum over frames), and each frame's share of them."""

    points_S: np.ndarray
    ray_origins_S: np.ndarray
    num_object_points: int
    points_per_frame: tuple[int, ...]


def fuse_frames(frames: Sequence[CameraFrame], masks: Sequence[np.ndarray], T_WS: np.ndarray,
                config: CloudConfig | None = None) -> FusedCloud:
    """The pooled object cloud of frames (see the module docstring); masks (H, W) bool, one per frame.

    A frame whose mask is empty adds nothing (the other cameras may still see objects). Raises EmptyMaskError when
    every mask is empty, InsufficientPointsError when the pool is below ``min_points``, InvalidFrameError on a bad
    frame, ValueError when there are no frames or the masks do not pair with them."""
    if not frames:
        raise ValueError("fuse_frames needs at least one frame")
    if len(masks) != len(frames):
        raise ValueError(f"{len(frames)} frames but {len(masks)} masks")
    cfg = config if config is not None else CloudConfig()
    seen = [bool(np.asarray(mask).any()) for mask in masks]
    if not any(seen):
        raise EmptyMaskError(f"no object pixel in any of the {len(frames)} frames' masks (empty workspace?)")
    parts = [object_points_S(frame.depth_m, mask, frame.K, frame.T_WC, T_WS, cfg) if any_pixel else np.zeros((0, 3))
             for frame, mask, any_pixel in zip(frames, masks, seen)]
    origins = [np.broadcast_to(camera_centre_S(frame.T_WC, T_WS), part.shape) for frame, part in zip(frames, parts)]
    pool, pool_origins = np.concatenate(parts), np.concatenate(origins)
    idx = subsample_indices(len(pool), cfg)
    return FusedCloud(pool[idx].astype(np.float32), pool_origins[idx].astype(np.float32), len(pool),
                      tuple(len(p) for p in parts))


def plan_frames(frames: Sequence[CameraFrame], T_WS: np.ndarray, models: GraspModels,
                config: PlanConfig | None = None) -> PlanResult:
    """Frames of several cameras -> MAP grasp and posterior samples on their pooled cloud (the module docstring);
    one frame gives what :func:`bayesgrasp_core.posterior.plan` gives on it. Raises as :func:`fuse_frames`."""
    cfg = config if config is not None else PlanConfig()
    timings: dict[str, float] = {}
    lap = stopwatch(timings)
    masks = [models.segmenter.mask(frame.depth_m) for frame in frames]
    lap("segmentation")
    fused = fuse_frames(frames, masks, T_WS, cfg.cloud)
    lap("cloud")
    first = frames[0]
    return plan_points(fused.points_S, models, cfg, fused.num_object_points, timings,
                       camera_centre_S(first.T_WC, T_WS), models.depth_view(first.depth_m, first.K, first.T_WC, T_WS),
                       ray_origins_S=fused.ray_origins_S)
