"""Rigid transforms and the pinhole camera in numpy: the frame conventions every package shares.

Poses are 4x4 homogeneous matrices ``T_AB`` mapping coordinates in frame B to frame A (``p_A = T_AB @ p_B``), in
metres; quaternions are (x, y, z, w) as ROS writes them. The camera frame is the REP 103 optical frame (z forward,
x right, y down), with the pinhole model ``u = fx x / z + cx``, ``v = fy y / z + cy``. :class:`FrameTree` composes
static transforms as tf2 does: ``T_target_source = (T_root_target)^-1 T_root_source`` through the common ancestor.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["make_transform", "invert_transform", "camera_centre_S", "rot_x", "rot_z", "quat_xyzw_to_matrix", "matrix_to_quat_xyzw",
           "transform_points", "back_project", "pose7_to_matrix", "FrameTree"]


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


def camera_centre_S(T_WC: np.ndarray, T_WS: np.ndarray) -> np.ndarray:
    """The camera's optical centre in S, metres: the translation of T_SC = T_WS^-1 T_WC, i.e. R_WS^T (t_WC - t_WS).

    T_WC, T_WS: poses (..., 4, 4) in W (one pose each, or a batch of scenes: they broadcast); returns (..., 3) float64.
    """
    T_WC, T_WS = np.asarray(T_WC, dtype=np.float64), np.asarray(T_WS, dtype=np.float64)
    R_WS = T_WS[..., :3, :3]
    return np.einsum("...ji,...j->...i", R_WS, T_WC[..., :3, 3]) - np.einsum("...ji,...j->...i", R_WS, T_WS[..., :3, 3])


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply T (4, 4) to points (N, 3)."""
    return points @ T[:3, :3].T + T[:3, 3]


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


def pose7_to_matrix(pose: list[float] | np.ndarray) -> np.ndarray:
    """[x, y, z, qx, qy, qz, qw] (a pose as a YAML parameter, metres) -> 4x4. Raises ValueError when malformed."""
    values = np.asarray(pose, dtype=float).ravel()
    if values.shape != (7,) or not np.isfinite(values).all() or np.linalg.norm(values[3:]) < 1e-9:
        raise ValueError(f"a pose needs 7 finite numbers [x, y, z, qx, qy, qz, qw], got {list(values)}")
    return make_transform(quat_xyzw_to_matrix(values[3:]), values[:3])


class FrameTree:
    """A tree of named frames joined by static transforms (what /tf_static describes), with lookups between any two.

    ``set(parent, child, T_parent_child)`` adds or replaces an edge (a frame has one parent, as in tf2);
    ``lookup(target, source)`` gives ``T_target_source`` through their common ancestor, or None when they are not
    connected (yet).
    """

    MAX_DEPTH = 100
    """A longer chain means a cycle (tf2 refuses those too)."""

    def __init__(self) -> None:
        self._parent: dict[str, tuple[str, np.ndarray]] = {}

    def set(self, parent: str, child: str, T_parent_child: np.ndarray) -> None:
        if parent == child:
            raise ValueError(f"a frame cannot be its own parent ({child!r})")
        self._parent[child] = (parent, np.asarray(T_parent_child, dtype=np.float64))

    def _to_root(self, frame: str) -> dict[str, np.ndarray]:
        """Every ancestor a of frame (frame included) with T_a_frame."""
        chain, T, current = {frame: np.eye(4)}, np.eye(4), frame
        for _ in range(self.MAX_DEPTH):
            if current not in self._parent:
                return chain
            parent, T_pc = self._parent[current]
            T = T_pc @ T
            current = parent
            chain[current] = T
        raise ValueError(f"the frames above {frame!r} form a cycle")

    def lookup(self, target: str, source: str) -> np.ndarray | None:
        """T_target_source (4, 4), or None when target and source share no ancestor."""
        up_source, up_target = self._to_root(source), self._to_root(target)
        common = next((f for f in up_source if f in up_target), None)
        if common is None:
            return None
        return invert_transform(up_target[common]) @ up_source[common]

    def frames(self) -> list[str]:
        """Every frame named so far."""
        return sorted(set(self._parent) | {p for p, _ in self._parent.values()})
