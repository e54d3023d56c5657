"""Conversions between ROS 2 messages and the simulator's arrays: the only module of sim_bridge that knows both.

The camera messages (depth images per REP 118, CameraInfo, poses) are the product's own conversions in
:mod:`bayesgrasp_ros.conversions`, re-exported here so a real camera driver and the simulator speak the same;
this module adds joint states, trajectories and transforms. Transforms are 4x4 matrices ``T_parent_child`` in
metres. Each function has its inverse and a round-trip test.
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Quaternion, Transform, TransformStamped, Vector3
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory

from bayesgrasp_core.frames import make_transform, matrix_to_quat_xyzw, quat_xyzw_to_matrix
from bayesgrasp_ros.conversions import (  # noqa: F401  (the camera conversions are the product's; re-exported)
    DEPTH_ENCODINGS,
    camera_info_to_intrinsics,
    depth_to_image,
    image_to_depth,
    intrinsics_to_camera_info,
    matrix_to_pose,
)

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
    "matrix_to_pose",
]

_NS_PER_S = 1_000_000_000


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


