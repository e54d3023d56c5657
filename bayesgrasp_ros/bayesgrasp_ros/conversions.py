"""Conversions between ROS 2 messages and bayesgrasp arrays: the only module of this package that knows both.

Grasps follow :mod:`bayesgrasp_core.grasp`: h = (x_S, q) with x_S the TCP position in the workspace frame S
(metres) and q = (cos theta, sin theta) the yaw; the pose orientation is Rz(theta) Rx(pi) (approach along -z of S).
Depth images follow REP 118: ``32FC1`` is metres, ``16UC1`` millimetres, 0 (or NaN) means no reading; CameraInfo is
plumb bob. Every function is pure and has an inverse; each pair is round-trip tested.
"""

from __future__ import annotations

import array
from dataclasses import dataclass

import numpy as np
import torch
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion, Transform
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField
from std_msgs.msg import Header

from bayesgrasp_core.frames import matrix_to_quat_xyzw, pose7_to_matrix
from bayesgrasp_core.grasp import tcp_quaternion_xyzw, yaw_from_tcp_quaternion_xyzw
from bayesgrasp_interfaces.msg import GraspCandidate

__all__ = [
    "UNKNOWN_PROBABILITY",
    "pose_msg_to_matrix",
    "transform_msg_to_matrix",
    "DEPTH_ENCODINGS",
    "depth_to_image",
    "image_to_depth",
    "intrinsics_to_camera_info",
    "camera_info_to_intrinsics",
    "matrix_to_pose",
    "points_to_cloud_msg",
    "cloud_msg_to_points",
    "mask_to_image",
    "image_to_mask",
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
_MM_PER_M = 1000.0
DEPTH_ENCODINGS = ("32FC1", "16UC1")


UNKNOWN_PROBABILITY = -1.0
"""GraspCandidate.success_probability where it was not computed (the ROS convention of -1 for unknown; a NaN would make
two equal messages compare unequal)."""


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
        approach_occupancy: the occupancy of the hand's swept volume, [0, 1] (0: not checked).
        score: the ranking score, log_posterior - approach_weight x approach_occupancy (and, with a miss_weight,
            - miss_weight x (1 - the occupancy between the fingers)).
        success_probability: the ratio's sigma(mean_k (f_1 - f_0)) where it was computed (the MAP ascent's end
            points), None elsewhere (``UNKNOWN_PROBABILITY`` in the message).
    """

    x_S: tuple[float, float, float]
    yaw_rad: float
    width_m: float
    log_posterior: float
    log_ratio: float
    log_prior: float
    approach_occupancy: float = 0.0
    score: float = 0.0
    success_probability: float | None = None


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
        approach_occupancy=float(grasp.approach_occupancy),
        score=float(grasp.score),
        success_probability=(UNKNOWN_PROBABILITY if grasp.success_probability is None else
                             float(grasp.success_probability)),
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
        approach_occupancy=msg.approach_occupancy,
        score=msg.score,
        success_probability=msg.success_probability if msg.success_probability >= 0.0 else None,
    )


def _buffer(data: object) -> object:
    """A message's uint8[] field as a buffer numpy can view without copying (rclpy gives array.array or bytes; a
    list, as tests build messages, is copied once)."""
    return data if isinstance(data, (bytes, bytearray, memoryview, array.array)) else bytes(data)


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
    raw = np.frombuffer(_buffer(msg.data), dtype=dtype).reshape(msg.height, msg.width)  # a view, no copy
    if msg.encoding == "32FC1":  # the one copy: the result is writable and owns its memory
        depth = raw.astype(np.float32, copy=True)
        depth[~(depth >= 0) | ~np.isfinite(depth)] = 0.0  # NaN fails >= 0
    else:
        depth = np.divide(raw, np.float32(_MM_PER_M), dtype=np.float32)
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


def matrix_to_pose(T: np.ndarray) -> Pose:
    """4x4 -> geometry_msgs/Pose."""
    q = matrix_to_quat_xyzw(T[:3, :3])
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in T[:3, 3])
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = (float(v) for v in q)
    return pose


def pose_msg_to_matrix(pose: Pose) -> np.ndarray:
    """geometry_msgs/Pose -> 4x4."""
    t, o = pose.position, pose.orientation
    return pose7_to_matrix([t.x, t.y, t.z, o.x, o.y, o.z, o.w])


def transform_msg_to_matrix(transform: Transform) -> np.ndarray:
    """geometry_msgs/Transform (of a TransformStamped: child frame in its parent) -> 4x4 T_parent_child."""
    t, o = transform.translation, transform.rotation
    return pose7_to_matrix([t.x, t.y, t.z, o.x, o.y, o.z, o.w])


def points_to_cloud_msg(points: np.ndarray, header: Header) -> PointCloud2:
    """Points (N, 3) in metres -> an unorganised sensor_msgs/PointCloud2 with float32 fields x, y, z."""
    pts = np.ascontiguousarray(points, dtype="<f4").reshape(-1, 3)
    fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, n in enumerate("xyz")]
    return PointCloud2(header=header, height=1, width=len(pts), fields=fields, is_bigendian=False, point_step=12,
                       row_step=12 * len(pts), data=pts.tobytes(), is_dense=True)


def cloud_msg_to_points(msg: PointCloud2) -> np.ndarray:
    """sensor_msgs/PointCloud2 with float32 x, y, z fields (any offsets) -> points (N, 3) float32."""
    offsets = {f.name: f.offset for f in msg.fields if f.datatype == PointField.FLOAT32}
    if not {"x", "y", "z"} <= set(offsets) or msg.is_bigendian:
        raise ValueError("the cloud needs little-endian float32 fields x, y, z")
    if msg.point_step < 4 or any(offsets[n] + 4 > msg.point_step for n in "xyz"):
        raise ValueError(f"point_step {msg.point_step} does not hold the x, y, z fields at {offsets}")
    n_points = msg.width * msg.height
    if len(msg.data) != n_points * msg.point_step:
        raise ValueError(f"cloud data has {len(msg.data)} bytes, expected {n_points} points x {msg.point_step}")
    raw = np.frombuffer(_buffer(msg.data), dtype=np.uint8).reshape(-1, msg.point_step)
    cols = [raw[:, offsets[n]:offsets[n] + 4].copy().view("<f4").ravel() for n in "xyz"]
    return np.stack(cols, axis=1)


def mask_to_image(mask: np.ndarray, header: Header) -> Image:
    """Boolean mask (H, W) -> mono8 Image, 255 on objects."""
    data = np.ascontiguousarray(mask.astype(np.uint8) * 255)
    return Image(header=header, height=mask.shape[0], width=mask.shape[1], encoding="mono8", is_bigendian=0,
                 step=mask.shape[1], data=data.tobytes())


def image_to_mask(msg: Image) -> np.ndarray:
    """mono8 Image -> boolean mask (H, W) (non-zero = object)."""
    if msg.encoding != "mono8" or msg.step != msg.width:
        raise ValueError(f"a mask must be mono8 with step = width, got {msg.encoding} step {msg.step}")
    if len(msg.data) != msg.step * msg.height:
        raise ValueError(f"mask data has {len(msg.data)} bytes, expected step {msg.step} x height {msg.height}")
    return np.frombuffer(_buffer(msg.data), dtype=np.uint8).reshape(msg.height, msg.width) > 0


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
