r"""Further cameras of a data-engine scene (``datagen --extra-view-azimuths``; beyond the paper: the training data of a
cell with more than one camera, :mod:`bayesgrasp_core.multiview`).

A scene's first frame is drawn as always, from a viewpoint on the camera sphere at polar angle :math:`\theta` and
azimuth :math:`\phi`. Each further camera k sits on the same sphere at the same polar angle and azimuth
:math:`\phi + \delta_k` (``DataConfig.extra_view_azimuths_rad`` = :math:`(\delta_1, \dots)`), as the benchmark's
``--extra-view-azimuths`` places its cameras about the protocol's one: :math:`\delta = \pi` is the camera across the
workspace. The frames are rendered from the state the trials are labelled from, with the data engine's depth noise
drawn from a generator of the scene's own (seed ``[scene_seed, EXTRA_VIEW_STREAM]``), so every other array of the
scene is what the same data set without extra cameras holds.

Shard keys (V cameras besides the first; present only in data sets made with extra cameras):

================ ===================== ===============================================================
view_depth_mm    (S, V, H, W) uint16   noisy depth, millimetres, 0 = no reading
view_mask        (S, V, H, W) bool     ground-truth object mask
view_T_WC        (S, V, 4, 4) f64      each camera's optical frame in W (intrinsics: the shard's K)
================ ===================== ===============================================================
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sim_bridge.sim import camera
from bayesgrasp_core.frames import invert_transform, make_transform, rot_z
from sim_bridge.sim.geometry import CameraIntrinsics, WorkspaceConfig, camera_pose_on_sphere
from sim_bridge.sim.world import NoiseConfig, SimWorld

__all__ = ["EXTRA_VIEW_STREAM", "VIEW_KEYS", "depth_mm_of", "extra_view_poses_W", "render_extra_views",
           "turned_about_workspace"]

EXTRA_VIEW_STREAM = 2
"""Second word of the seed of the generator that draws the extra frames' noise (datagen.OBJECT_COUNT_STREAM is 1)."""
VIEW_KEYS = ("view_depth_mm", "view_mask", "view_T_WC")
MM_PER_M = 1000.0
UINT16_MAX = 65535


def depth_mm_of(depth_m: np.ndarray) -> np.ndarray:
    """A frame's depth (..., H, W) metres as the shards store it: uint16 millimetres, 0 = no reading."""
    return np.clip(np.round(depth_m * MM_PER_M), 0, UINT16_MAX).astype(np.uint16)


def extra_view_poses_W(world: SimWorld, radius_m: float, polar_rad: float, azimuth_rad: float,
                       offsets_rad: Sequence[float]) -> list[np.ndarray]:
    """T_WC (4, 4) of each further camera: on the first view's sphere and polar angle, its azimuth shifted by each
    offset (radians), in that order."""
    return [camera_pose_on_sphere(world.workspace, radius_m, polar_rad, azimuth_rad + offset)
            for offset in offsets_rad]


def turned_about_workspace(T_WC: np.ndarray, workspace: WorkspaceConfig, offset_rad: float) -> np.ndarray:
    """T_WC (4, 4) turned by offset_rad about the vertical line through the workspace's bottom centre (z of S): a
    camera on the sphere about that centre moves to its azimuth plus offset_rad, as :func:`extra_view_poses_W`
    places it (sim_node's ``extra_camera_azimuths_rad``)."""
    T_WS = workspace.T_WS
    about = make_transform(np.eye(3), workspace.centre_S)
    turn_S = about @ make_transform(rot_z(offset_rad), np.zeros(3)) @ invert_transform(about)
    return T_WS @ turn_S @ invert_transform(T_WS) @ np.asarray(T_WC, dtype=float)


def render_extra_views(world: SimWorld, intrinsics: CameraIntrinsics, noise: NoiseConfig, poses_W: Sequence[np.ndarray],
                       scene_seed: int) -> dict[str, np.ndarray]:
    """The frames of the cameras at poses_W (V of them, V >= 1) as one scene's :data:`VIEW_KEYS` arrays (without the
    scene axis): depth (V, H, W) uint16 millimetres, masks (V, H, W) bool, poses (V, 4, 4)."""
    if not poses_W:
        raise ValueError("render_extra_views needs at least one camera pose")
    rng = np.random.default_rng([scene_seed, EXTRA_VIEW_STREAM])
    frames = [camera.render_depth(world.client, intrinsics, T_WC, list(world.objects), noise, rng) for T_WC in poses_W]
    return {
        "view_depth_mm": np.stack([depth_mm_of(f.depth_m) for f in frames]),
        "view_mask": np.stack([f.mask for f in frames]),
        "view_T_WC": np.stack([np.asarray(f.T_WC, dtype=np.float64) for f in frames]),
    }
