"""Conversions between ROS 2 messages and the simulator's arrays: the only module of sim_bridge that knows both.

Depth images follow REP 118: ``32FC1`` is metres, ``16UC1`` millimetres, 0 (or NaN) means no reading. CameraInfo
uses the plumb-bob model with zero distortion (the simulated camera has none). Transforms are 4x4 matrices
``T_parent_child`` in metres. Each function has its inverse and a round-trip test.
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, Quaternion, Transform, TransformStamped, Vector3
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory

from sim_bridge.sim.geometry import make_transform, matrix_to_quat_xyzw, quat_xyzw_to_matrix

__all__ = [
    "DEPTH_ENCODINGS",
    "depth_to_image",
    "image_to_depth",
    "intrinsics_to_camera_info",
    "camera_info_to_intrinsics",
    "joint_state_msg",
    "trajectory_to_arrays",
    "transform_to_msg",
    "msg_to_transform",
    "pose_to_matrix",
    "matrix_to_pose",
]

DEPTH_ENCODINGS = ("32FC1", "16UC1")
_MM_PER_M = 1000.0
_NS_PER_S = 1_000_000_000


def depth_to_image(depth_m: np.ndarray, header: Header, encoding: str = "32FC1") -> Image:
    """Metric depth (H, W) (0 = no reading) -> sensor_msgs/Image in 32FC1 metres or 16UC1 millimetres."""
    if encoding == "32FC1":
        data = np.ascontiguousarray(depth_m, dtype="<f4")
        step = 4 * depth_m.shape[1]
    elif encoding == "16UC1":
        mm = np.where(np.isfinite(depth_m), np.round(depth_m * _MM_PER_M), 0.0)
        data = np.ascontiguousarray(np.clip(mm, 0, np.iinfo(np.uint16).max), dtype="<u2")
        step = 2 * depth_m.shape[1]
    else:
        raise ValueError(f"unsupported depth encoding {encoding!r}; use one of {DEPTH_ENCODINGS}")
    return Image(header=header, height=depth_m.shape[0], width=depth_m.shape[1], encoding=encoding,
                 is_bigendian=0, step=step, data=data.tobytes())


def image_to_depth(msg: Image) -> np.ndarray:
    """sensor_msgs/Image (32FC1 metres or 16UC1 millimetres) -> float32 metres (H, W); NaN/inf/negative -> 0.

    Raises:
        ValueError: unsupported encoding, big-endian data, or a step / data size that does not match the size.
    """
    if msg.encoding not in DEPTH_ENCODINGS:
        raise ValueError(f"unsupported depth encoding {msg.encoding!r} (expected one of {DEPTH_ENCODINGS})")
    if msg.is_bigendian:
        raise ValueError("big-endian depth images are not supported")
    itemsize = 4 if msg.encoding == "32FC1" else 2
    if msg.step != itemsize * msg.width:
        raise ValueError(f"image step {msg.step} != {itemsize} bytes x width {msg.width} for {msg.encoding}")
    if len(msg.data) != msg.step * msg.height:
        raise ValueError(f"image data has {len(msg.data)} bytes, expected step {msg.step} x height {msg.height}")
    dtype = "<f4" if msg.encoding == "32FC1" else "<u2"
    raw = np.frombuffer(bytes(msg.data), dtype=dtype).reshape(msg.height, msg.width)
    depth = raw.astype(np.float32) / (1.0 if msg.encoding == "32FC1" else np.float32(_MM_PER_M))
    depth[~np.isfinite(depth) | (depth < 0)] = 0.0
    return depth


def intrinsics_to_camera_info(K: np.ndarray, width: int, height: int, header: Header) -> CameraInfo:
    """K (3, 3) and the image size -> sensor_msgs/CameraInfo (plumb bob, no distortion, P = [K | 0])."""
    P = np.zeros((3, 4))
    P[:, :3] = K
    return CameraInfo(header=header, height=height, width=width, distortion_model="plumb_bob", d=[0.0] * 5,
                      k=K.astype(float).ravel().tolist(), r=np.eye(3).ravel().tolist(), p=P.ravel().tolist())


def camera_info_to_intrinsics(msg: CameraInfo) -> tuple[np.ndarray, int, int]:
    """sensor_msgs/CameraInfo -> (K (3, 3), width, height). Raises ValueError for an empty or invalid K."""
    K = np.asarray(msg.k, dtype=float).reshape(3, 3)
    if not (np.isfinite(K).all() and K[0, 0] > 0 and K[1, 1] > 0 and K[2, 2] == 1.0):
        raise ValueError(f"CameraInfo K is not a valid pinhole matrix: {K.ravel().tolist()}")
    if msg.width == 0 or msg.height == 0:
        raise ValueError("CameraInfo has a zero image size")
    return K, int(msg.width), int(msg.height)


def joint_state_msg(names: list[str], positions: np.ndarray, velocities: np.ndarray, stamp: Time) -> JointState:
    """Joint names and (N,) positions (rad or m) and velocities -> sensor_msgs/JointState."""
    return JointState(header=Header(stamp=stamp), name=list(names), position=[float(v) for v in positions],
                      velocity=[float(v) for v in velocities])


def trajectory_to_arrays(msg: JointTrajectory, joint_names: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """JointTrajectory -> (times (T,) s, positions (T, J), velocities (T, J) or None) in joint_names' order.

    Raises:
        ValueError: missing or unknown joints, empty trajectory, points without positions, ragged points.
    """
    if not msg.points:
        raise ValueError("the trajectory has no points")
    missing = [j for j in joint_names if j not in msg.joint_names]
    if missing:
        raise ValueError(f"the trajectory lacks joints {missing} (has {list(msg.joint_names)})")
    order = [list(msg.joint_names).index(j) for j in joint_names]
    n = len(msg.joint_names)
    times = np.array([p.time_from_start.sec + p.time_from_start.nanosec / _NS_PER_S for p in msg.points])
    if any(len(p.positions) != n for p in msg.points):
        raise ValueError(f"every point needs {n} positions")
    positions = np.array([[p.positions[i] for i in order] for p in msg.points], dtype=float)
    velocities = None
    if all(len(p.velocities) == n for p in msg.points):
        velocities = np.array([[p.velocities[i] for i in order] for p in msg.points], dtype=float)
    return times, positions, velocities


def transform_to_msg(T: np.ndarray, parent: str, child: str, stamp: Time) -> TransformStamped:
    """T_parent_child (4, 4) -> geometry_msgs/TransformStamped."""
    q = matrix_to_quat_xyzw(T[:3, :3])
    return TransformStamped(
        header=Header(stamp=stamp, frame_id=parent), child_frame_id=child,
        transform=Transform(translation=Vector3(x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3])),
                            rotation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))))


def msg_to_transform(msg: TransformStamped) -> np.ndarray:
    """geometry_msgs/TransformStamped -> T_parent_child (4, 4)."""
    t, r = msg.transform.translation, msg.transform.rotation
    return make_transform(quat_xyzw_to_matrix(np.array([r.x, r.y, r.z, r.w])), np.array([t.x, t.y, t.z]))


def pose_to_matrix(position_xyz: list[float], quaternion_xyzw: list[float]) -> np.ndarray:
    """A pose given as 3 + 4 numbers (a YAML parameter) -> 4x4."""
    if len(position_xyz) != 3 or len(quaternion_xyzw) != 4:
        raise ValueError("a pose needs 3 position and 4 quaternion (x, y, z, w) values")
    q = np.asarray(quaternion_xyzw, dtype=float)
    if not np.isfinite(q).all() or np.linalg.norm(q) < 1e-9:
        raise ValueError(f"invalid quaternion {quaternion_xyzw}")
    return make_transform(quat_xyzw_to_matrix(q), np.asarray(position_xyz, dtype=float))


def matrix_to_pose(T: np.ndarray) -> Pose:
    """4x4 -> geometry_msgs/Pose."""
    q = matrix_to_quat_xyzw(T[:3, :3])
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in T[:3, 3])
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = (float(v) for v in q)
    return pose
