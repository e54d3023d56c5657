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


def make_transform(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """4x4 transform from a rotation (3, 3) and a translation (3,) in metres."""
    T = np.eye(4)
    T[:3, :3] = rotation
    T[:3, 3] = translation
    return T


def invert_transform(T: np.ndarray) -> np.ndarray:
    """The inverse of a rigid transform (4, 4)."""
    R, t = T[:3, :3], T[:3, 3]
    return make_transform(R.T, -R.T @ t)


def rot_x(angle_rad: float) -> np.ndarray:
    """Rotation about x, (3, 3)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(angle_rad: float) -> np.ndarray:
    """Rotation about z, (3, 3)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def quat_xyzw_to_matrix(q: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) -> rotation matrix (3, 3)."""
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) -> unit quaternion (x, y, z, w) with w >= 0 (Shepperd's method)."""
    m = np.asarray(R, dtype=float)
    trace = np.trace(m)
    if trace > 0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    quat = np.array(q)
    quat /= np.linalg.norm(quat)
    return quat if quat[3] >= 0 else -quat


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply T (4, 4) to points (N, 3)."""
    return points @ T[:3, :3].T + T[:3, 3]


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
    """A pinhole depth camera (defaults: the VGN/GIGA simulated camera)."""

    width: int = 640
    height: int = 480
    fx: float = 540.0
    fy: float = 540.0
    cx: float = 320.0
    cy: float = 240.0
    near_m: float = 0.1
    """Near clipping distance of the renderer."""
    far_m: float = 2.0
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


def back_project(depth_m: np.ndarray, K: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Pixels with depth > 0 (and mask, if given) -> points in the camera frame, (N, 3) metres.

    depth_m: (H, W) metric depth along the optical axis; 0 or non-finite = no reading.
    """
    h, w = depth_m.shape
    v, u = np.mgrid[0:h, 0:w]
    valid = np.isfinite(depth_m) & (depth_m > 0)
    if mask is not None:
        valid &= mask.astype(bool)
    z = depth_m[valid]
    x = (u[valid] - K[0, 2]) * z / K[0, 0]
    y = (v[valid] - K[1, 2]) * z / K[1, 1]
    return np.stack([x, y, z], axis=-1)


def project(points_C: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Points in the camera frame (N, 3) -> pixel coordinates (N, 2) as (u, v)."""
    uvw = points_C @ K.T
    return uvw[:, :2] / uvw[:, 2:3]
