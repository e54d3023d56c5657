"""Rigid transforms, the workspace frame, the camera model and the grasp convention, in numpy (no ROS, no pybullet).

Conventions (README, "Conventions"): poses are 4x4 homogeneous matrices ``T_AB`` mapping coordinates in frame B to
frame A (``p_A = T_AB @ p_B``); metres and radians. The camera frame C is the REP 103 optical frame (z forward,
x right, y down) and the pinhole model is ``u = fx x / z + cx``, ``v = fy y / z + cy``. A grasp h = (x_S, theta) puts
the TCP at x_S with R_SE = Rz(theta) Rx(pi) (approach along -z of S), as ``bayesgrasp_core.grasp``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bayesgrasp_core.camera_config import CameraConfig
from bayesgrasp_core.frames import (  # noqa: F401  (re-exported: the shared frame conventions)
    back_project,
    invert_transform,
    make_transform,
    matrix_to_quat_xyzw,
    quat_xyzw_to_matrix,
    rot_x,
    rot_z,
    transform_points,
)

__all__ = [
    "WorkspaceConfig",
    "CameraIntrinsics",
    "make_transform",
    "invert_transform",
    "quat_xyzw_to_matrix",
    "matrix_to_quat_xyzw",
    "rot_x",
    "rot_z",
    "look_at_optical",
    "camera_pose_on_sphere",
    "grasp_pose_S",
    "transform_points",
    "back_project",
    "project",
]


@dataclass
class WorkspaceConfig:
    """The workspace frame S: a cube on the table (the VGN protocol: 6 x finger depth 0.05 m)."""

    size_m: float = 0.30
    """Edge of the workspace cube; its origin is a bottom corner, z up."""
    table_height_S_m: float = 0.05
    """Height of the table top in S."""
    T_WS: np.ndarray = field(default_factory=lambda: make_transform(np.eye(3), np.array([0.35, -0.15, -0.05])))
    """Pose of S in the world frame W (robot base at the W origin; the table top is then at z_W = 0)."""

    @property
    def lower_S(self) -> np.ndarray:
        """Lower corner of the cube in S, (3,)."""
        return np.zeros(3)

    @property
    def upper_S(self) -> np.ndarray:
        """Upper corner of the cube in S, (3,)."""
        return np.full(3, self.size_m)

    @property
    def centre_S(self) -> np.ndarray:
        """Centre of the cube's bottom face in S (the camera's look-at point), (3,)."""
        return np.array([0.5 * self.size_m, 0.5 * self.size_m, 0.0])


@dataclass
class CameraIntrinsics:
    """A pinhole depth camera (defaults: the VGN/GIGA simulated camera, those of the camera file,
    :class:`bayesgrasp_core.camera_config.CameraConfig`)."""

    width: int = CameraConfig.width
    height: int = CameraConfig.height
    fx: float = CameraConfig.fx
    fy: float = CameraConfig.fy
    cx: float = CameraConfig.cx
    cy: float = CameraConfig.cy
    near_m: float = CameraConfig.near_m
    """Near clipping distance of the renderer."""
    far_m: float = CameraConfig.far_m
    """Far clipping distance; farther (and background) pixels read 0 (no return)."""

    @property
    def K(self) -> np.ndarray:
        """The 3x3 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_K(cls, K: np.ndarray, width: int, height: int, near_m: float = 0.1, far_m: float = 2.0) -> "CameraIntrinsics":
        """Intrinsics from a 3x3 K and the image size."""
        return cls(width, height, float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), near_m, far_m)


def look_at_optical(eye_W: np.ndarray, target_W: np.ndarray, up_W: np.ndarray = np.array([0.0, 0.0, 1.0])) -> np.ndarray:
    """T_WC of an optical camera at eye looking at target (z forward, x right, y down in the image)."""
    z = target_W - eye_W
    z = z / np.linalg.norm(z)
    x = np.cross(z, up_W)
    if np.linalg.norm(x) < 1e-9:  # looking straight down: any right vector will do
        x = np.cross(z, np.array([0.0, 1.0, 0.0]))
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    return make_transform(np.stack([x, y, z], axis=1), eye_W)


def camera_pose_on_sphere(
    workspace: WorkspaceConfig, radius_m: float, polar_rad: float, azimuth_rad: float
) -> np.ndarray:
    """T_WC of a camera on a sphere around the workspace's bottom centre, looking at it (VGN's camera_on_sphere).

    polar_rad is measured from the vertical (0 = straight down; the protocol's "elevation" pi/3 is this angle);
    azimuth_rad about z of S from its x axis.
    """
    centre_S = workspace.centre_S
    eye_S = centre_S + radius_m * np.array([
        math.sin(polar_rad) * math.cos(azimuth_rad), math.sin(polar_rad) * math.sin(azimuth_rad), math.cos(polar_rad)
    ])
    T_WS = workspace.T_WS
    return look_at_optical(transform_points(T_WS, eye_S[None])[0], transform_points(T_WS, centre_S[None])[0])


def grasp_pose_S(x_S: np.ndarray, yaw_rad: float) -> np.ndarray:
    """T_SE of the TCP for a top-down grasp: R = Rz(yaw) Rx(pi), position x_S (metres)."""
    return make_transform(rot_z(yaw_rad) @ rot_x(math.pi), np.asarray(x_S, dtype=float))


def project(points_C: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Points in the camera frame (N, 3) -> pixel coordinates (N, 2) as (u, v)."""
    uvw = points_C @ K.T
    return uvw[:, :2] / uvw[:, 2:3]
