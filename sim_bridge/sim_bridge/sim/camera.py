"""The simulated depth camera: pybullet's TinyRenderer (CPU) turned into metric depth, a ground-truth mask and noise.

Rendering: the projection matrix is built from K as VGN does, metric depth is ``z = f n / (f - (f - n) d)`` from the
depth buffer d, pixels beyond the far plane read 0. The ground-truth mask marks pixels whose first hit is an object.
The "dex" noise model (Mahler et al. 2017, as in VGN/GIGA): the whole frame multiplied by one draw of
Gamma(k = 1000, theta = 0.001), plus a zero-mean Gaussian field of sigma = 5 mm drawn on an (H/8, W/8) grid and
upsampled bicubically (spatially correlated), on valid pixels.

:meth:`sim_bridge.sim.world.SimWorld.render_depth` calls :func:`render_depth` with its client, objects and generator.
:func:`camera_fields` turns a camera description (:class:`bayesgrasp_core.camera_config.CameraConfig`, the camera
YAML every command reads) into the simulator's intrinsics, noise and pose settings.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from bayesgrasp_core.camera_config import CameraConfig, CameraNoise, CameraOnSphere, load_camera_file
from sim_bridge.sim.geometry import CameraIntrinsics, invert_transform

__all__ = ["NoiseConfig", "DepthFrame", "render_depth", "dex_noise", "gl_projection", "gl_view", "camera_fields",
           "camera_of_parameters"]

_TINY_RENDERER_ROW_OFFSET_PX = 1.0


@dataclass
class NoiseConfig:
    """The "dex" depth noise model (set enabled=False for noiseless depth)."""

    enabled: bool = True
    gamma_shape: float = 1000.0
    gamma_scale: float = 0.001
    gp_sigma_m: float = 0.005
    gp_downsample: int = 8


@dataclass
class DepthFrame:
    """One camera frame: metric depth (H, W) float32 (0 = no reading), ground-truth object mask (H, W) bool,
    intrinsics K (3, 3), camera pose T_WC (4, 4) and the pybullet body id per pixel (H, W) int32 (-1 = none)."""

    depth_m: np.ndarray
    mask: np.ndarray
    K: np.ndarray
    T_WC: np.ndarray
    body_ids: np.ndarray


def gl_projection(intr: CameraIntrinsics) -> list[float]:
    """OpenGL projection matrix (column-major list) that reproduces the pinhole K (VGN's construction).

    Measured here: with VGN's matrix TinyRenderer's image rows come out one pixel off (the rendered principal point
    is cy - 1; the table plane back-projects 1.1 mm off at 0.6 m); the row offset below makes the image exact
    (plane error 2e-7 m), which tests/test_sim.py checks.
    """
    n, f = intr.near_m, intr.far_m
    cy_render = intr.cy + _TINY_RENDERER_ROW_OFFSET_PX
    perspective = np.array([[intr.fx, 0.0, -intr.cx, 0.0], [0.0, intr.fy, -cy_render, 0.0],
                            [0.0, 0.0, n + f, n * f], [0.0, 0.0, -1.0, 0.0]])
    left, right, bottom, top = 0.0, float(intr.width), float(intr.height), 0.0
    ortho = np.diag([2.0 / (right - left), 2.0 / (top - bottom), -2.0 / (f - n), 1.0])
    ortho[0, 3] = -(right + left) / (right - left)
    ortho[1, 3] = -(top + bottom) / (top - bottom)
    ortho[2, 3] = -(f + n) / (f - n)
    return (ortho @ perspective).flatten(order="F").tolist()


def gl_view(T_WC: np.ndarray) -> list[float]:
    """OpenGL view matrix (column-major list) of an optical camera pose T_WC."""
    view = invert_transform(T_WC)
    view[2, :] *= -1.0
    return view.flatten(order="F").tolist()


def render_depth(client: int, intrinsics: CameraIntrinsics, T_WC: np.ndarray, object_ids: Iterable[int],
                 noise: NoiseConfig | None, rng: np.random.Generator) -> DepthFrame:
    """Render a metric depth frame (float32 metres, 0 = no reading) in pybullet client ``client``.

    The mask marks the pixels whose first hit is one of ``object_ids`` (and that have a reading); ``rng`` draws the
    noise when ``noise`` is enabled.
    """
    _, _, _, depth_buffer, seg = pb.getCameraImage(
        intrinsics.width, intrinsics.height, viewMatrix=gl_view(T_WC), projectionMatrix=gl_projection(intrinsics),
        renderer=pb.ER_TINY_RENDERER, flags=pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
        physicsClientId=client)
    d = np.asarray(depth_buffer, dtype=np.float64).reshape(intrinsics.height, intrinsics.width)
    n, f = intrinsics.near_m, intrinsics.far_m
    depth = f * n / (f - (f - n) * d)
    depth[d >= 1.0 - 1e-7] = 0.0
    seg = np.asarray(seg, dtype=np.int64).reshape(intrinsics.height, intrinsics.width)
    body_ids = np.where(seg >= 0, seg & ((1 << 24) - 1), -1).astype(np.int32)
    mask = np.isin(body_ids, list(object_ids)) & (depth > 0)
    if noise is not None and noise.enabled:
        depth = dex_noise(depth, noise, rng)
    return DepthFrame(depth.astype(np.float32), mask, intrinsics.K, T_WC.copy(), body_ids)


def dex_noise(depth: np.ndarray, noise: NoiseConfig, rng: np.random.Generator) -> np.ndarray:
    """The "dex" noise (module docstring) applied to a metric depth image (H, W); invalid (0) pixels stay 0."""
    import cv2

    h, w = depth.shape
    valid = depth > 0
    out = depth * rng.gamma(noise.gamma_shape, noise.gamma_scale)
    gh, gw = max(1, h // noise.gp_downsample), max(1, w // noise.gp_downsample)
    field_small = rng.normal(0.0, noise.gp_sigma_m, size=(gh, gw)).astype(np.float32)
    gp = cv2.resize(field_small, (w, h), interpolation=cv2.INTER_CUBIC)
    out[valid] += gp[valid]
    out[~valid] = 0.0
    return np.clip(out, 0.0, None)


def camera_fields(camera: CameraConfig) -> dict:
    """A camera description -> the simulator's settings of it, as keyword arguments of HarnessConfig and CellConfig:
    ``camera`` (CameraIntrinsics with near/far), ``noise`` (NoiseConfig; the Gamma scale is 1 / shape, mean 1),
    ``camera_radius_m``, ``camera_polar_rad``, ``camera_azimuth_rad`` (the pose on the sphere) and ``camera_pose_W``
    (the 7-number pose in world as a list, or None when the pose is on the sphere)."""
    s = camera.on_sphere
    return {"camera": CameraIntrinsics(camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy,
                                       camera.near_m, camera.far_m),
            "noise": NoiseConfig(enabled=camera.noise.enabled, gamma_shape=camera.noise.gamma_shape,
                                 gamma_scale=1.0 / camera.noise.gamma_shape, gp_sigma_m=camera.noise.sigma_m),
            "camera_radius_m": s.radius_m, "camera_polar_rad": s.polar_rad, "camera_azimuth_rad": s.azimuth_rad,
            "camera_pose_W": None if camera.pose_W is None else list(camera.pose_W)}


def camera_of_parameters(p: dict) -> CameraConfig:
    """sim_node's camera from its parameters: the ``camera_file`` when one is named (it then replaces every camera
    parameter: width, height, fx, fy, cx, cy, depth_encoding, noise, camera_radius_m, camera_polar_rad,
    camera_azimuth_rad, camera_pose_W), else those parameters (near/far and the noise level at the defaults).

    Raises:
        CameraConfigError (a ValueError): an unreadable or invalid file or parameter value, with the reason.
    """
    if p.get("camera_file"):
        return load_camera_file(p["camera_file"])
    pose = np.asarray(p["camera_pose_W"], dtype=float) if p.get("camera_pose_W") else None
    if pose is not None and pose.shape == (7,) and np.linalg.norm(pose[3:]) > 0:  # as before: any scale is accepted
        pose = np.r_[pose[:3], pose[3:] / np.linalg.norm(pose[3:])]
    return CameraConfig(width=p["width"], height=p["height"], fx=float(p["fx"]), fy=float(p["fy"]), cx=float(p["cx"]),
                        cy=float(p["cy"]), depth_encoding=p["depth_encoding"],
                        noise=CameraNoise(enabled=bool(p["noise"])),
                        on_sphere=CameraOnSphere(float(p["camera_radius_m"]), float(p["camera_polar_rad"]),
                                                 float(p["camera_azimuth_rad"])),
                        pose_W=None if pose is None else tuple(float(v) for v in pose))
