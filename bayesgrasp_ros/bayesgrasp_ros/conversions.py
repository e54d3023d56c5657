"""Conversions between ROS 2 messages and bayesgrasp arrays: the only module of this package that knows both.

Grasps follow :mod:`bayesgrasp_core.grasp`: h = (x_S, q) with x_S the TCP position in the workspace frame S
(metres) and q = (cos theta, sin theta) the yaw; the pose orientation is Rz(theta) Rx(pi) (approach along -z of S).
Every function is pure and has an inverse; each pair is round-trip tested.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion
from std_msgs.msg import Header

from bayesgrasp_core.grasp import tcp_quaternion_xyzw, yaw_from_tcp_quaternion_xyzw
from bayesgrasp_interfaces.msg import GraspCandidate

__all__ = [
    "ScoredGrasp",
    "grasp_to_pose",
    "pose_to_grasp",
    "scored_grasp_to_msg",
    "msg_to_scored_grasp",
    "seconds_to_duration",
    "duration_to_seconds",
    "time_to_seconds",
]

_NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class ScoredGrasp:
    """A grasp with its scores, in plain Python (the ROS-free side of GraspCandidate).

    Attributes:
        x_S: TCP position in the workspace frame, metres, (x, y, z).
        yaw_rad: yaw theta about the workspace z axis, radians.
        width_m: gripper opening before closing, metres.
        log_posterior: log p^(h | S=1, o=1, P) up to a constant.
        log_ratio: log r(S=1 | h, o, P).
        log_prior: log p(h | o, P) up to a constant.
    """

    x_S: tuple[float, float, float]
    yaw_rad: float
    width_m: float
    log_posterior: float
    log_ratio: float
    log_prior: float


def grasp_to_pose(x_S: tuple[float, float, float], yaw_rad: float) -> Pose:
    """A TCP position (metres, frame S) and yaw (radians) -> geometry_msgs/Pose with R = Rz(yaw) Rx(pi)."""
    qx, qy, qz, qw = (float(v) for v in tcp_quaternion_xyzw(torch.tensor(float(yaw_rad), dtype=torch.float64)))
    return Pose(
        position=Point(x=float(x_S[0]), y=float(x_S[1]), z=float(x_S[2])),
        orientation=Quaternion(x=qx, y=qy, z=qz, w=qw),
    )


def pose_to_grasp(pose: Pose) -> tuple[tuple[float, float, float], float]:
    """Inverse of :func:`grasp_to_pose`: (x_S metres, yaw radians). Raises ValueError for a non-top-down pose."""
    o = pose.orientation
    quat = torch.tensor([o.x, o.y, o.z, o.w], dtype=torch.float64)
    yaw = float(yaw_from_tcp_quaternion_xyzw(quat))
    return (pose.position.x, pose.position.y, pose.position.z), yaw


def scored_grasp_to_msg(grasp: ScoredGrasp, header: Header) -> GraspCandidate:
    """ScoredGrasp + header (frame_id = the workspace frame, stamp = the observation's) -> GraspCandidate."""
    return GraspCandidate(
        pose=PoseStamped(header=header, pose=grasp_to_pose(grasp.x_S, grasp.yaw_rad)),
        yaw=float(grasp.yaw_rad),
        width=float(grasp.width_m),
        log_posterior=float(grasp.log_posterior),
        log_ratio=float(grasp.log_ratio),
        log_prior=float(grasp.log_prior),
    )


def msg_to_scored_grasp(msg: GraspCandidate) -> ScoredGrasp:
    """Inverse of :func:`scored_grasp_to_msg` (the header is dropped; read it from msg.pose.header)."""
    x_S, yaw = pose_to_grasp(msg.pose.pose)
    return ScoredGrasp(
        x_S=x_S,
        yaw_rad=yaw,
        width_m=msg.width,
        log_posterior=msg.log_posterior,
        log_ratio=msg.log_ratio,
        log_prior=msg.log_prior,
    )


def seconds_to_duration(seconds: float) -> Duration:
    """Non-negative seconds -> builtin_interfaces/Duration."""
    if not seconds >= 0.0:
        raise ValueError(f"a duration must be >= 0 s, got {seconds}")
    total_ns = int(round(seconds * _NS_PER_S))
    return Duration(sec=total_ns // _NS_PER_S, nanosec=total_ns % _NS_PER_S)


def duration_to_seconds(duration: Duration) -> float:
    """builtin_interfaces/Duration -> seconds."""
    return duration.sec + duration.nanosec / _NS_PER_S


def time_to_seconds(stamp: Time) -> float:
    """builtin_interfaces/Time -> seconds since the epoch of its clock."""
    return stamp.sec + stamp.nanosec / _NS_PER_S
