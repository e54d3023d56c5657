"""Where a node's camera pose T_WC comes from: the calibration parameter, the TF tree, or a latched PoseStamped.

In order of precedence:

1. ``camera_pose_W`` (7 numbers: the optical frame in ``world``): fixed, nothing is subscribed.
2. The TF tree, ``/tf`` and ``/tf_static`` (tf2_msgs/TFMessage: robot_state_publisher, a calibration's
   static_transform_publisher, a hand-eye calibration on the arm's flange): ``world_frame`` -> the depth image's
   ``header.frame_id`` **at the image's stamp** (:meth:`CameraPose.T_WC` with the stamp), so a camera on the wrist
   (eye-in-hand) gets the pose it had when the frame was taken. Where tf2_ros is importable (a regular Jazzy
   install) its ``Buffer`` and ``TransformListener`` do the work; on PyPI ROS the project's
   :class:`bayesgrasp_ros.tf_buffer.TransformBuffer` (same lookup semantics: interpolation, bounded history,
   extrapolation errors) over the workspace's tf2_msgs (``ros2_ws/pypi_only``). A lookup waits up to ``tf_wait_s``
   for transforms not yet arrived (the /tf message of a frame's instant may come just after the image).
3. The latched PoseStamped on ``camera_pose_topic`` (``sim_node`` publishes it; empty name: not subscribed), used
   when the TF tree does not connect the two frames.

A pose that arrives invalid (a non-finite number, a zero or non-unit quaternion beyond ``QUATERNION_NORM_TOLERANCE``,
a frame that is its own parent) is rejected with the reason in the log ("camera pose rejected: ..."); the last valid
one stays in use, and the next valid one replaces it. A latched bad pose therefore never stops a node.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from bayesgrasp_core.frames import make_transform, pose7_to_matrix, quat_xyzw_to_matrix
from bayesgrasp_ros.conversions import pose_msg_to_matrix, transform_msg_to_matrix
from bayesgrasp_ros.qos import LATCHED
from bayesgrasp_ros.tf_buffer import TransformBuffer, TransformError

__all__ = ["CameraPose", "TF_STATIC_QOS"]

QUATERNION_NORM_TOLERANCE = 0.01
"""A pose's quaternion must have a norm within 1 +- this (a calibration's is unit to round-off)."""

TF_STATIC_QOS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""tf2_ros' static listener profile (every static broadcaster's latched message is kept)."""
TF_QOS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
"""tf2_ros' dynamic listener profile."""
TF_WAIT_S = 0.5
"""Default bound on a lookup's wait for transforms still in flight."""


class CameraPose:
    """T_WC of a camera frame by the rules of the module docstring."""

    def __init__(self, camera_pose_W: list[float] | None, world_frame: str, pose_topic: str,
                 tf_wait_s: float = TF_WAIT_S, tf_from: "CameraPose | None" = None) -> None:
        """tf_from: another camera's source whose TF listener this one shares (subscribed before this one; one that
        has a fixed pose listens to nothing, so then this one listens itself)."""
        self.fixed = pose7_to_matrix(camera_pose_W) if camera_pose_W else None
        self._tf_from = tf_from if tf_from is not None and tf_from.fixed is None else None
        self.world_frame = world_frame
        self.pose_topic = pose_topic
        self.tf_wait_s = tf_wait_s
        self.tree = TransformBuffer()
        self.tf2_buffer = None
        """tf2_ros.Buffer where tf2_ros is importable (then it, not self.tree, holds the transforms)."""
        self.last_error = ""
        self.from_topic: np.ndarray | None = None
        self.tf_available = True
        self.rejected = 0
        self._warn: Callable[[str], None] = lambda text: None
        self._lock = threading.Lock()

    def subscribe(self, node: Node, callback_group: object = None) -> list:
        """Create the subscriptions this source needs on node; returns their handles (none with the parameter)."""
        if self.fixed is not None:
            return []
        self._warn = lambda text: node.get_logger().warn(text, throttle_duration_sec=2.0)
        handles = []
        if self._tf_from is not None:  # the shared listener's transforms
            self.tree, self.tf2_buffer, self.tf_available = (self._tf_from.tree, self._tf_from.tf2_buffer,
                                                             self._tf_from.tf_available)
        else:
            handles += self._subscribe_tf(node, callback_group)
        if self.pose_topic:
            handles.append(node.create_subscription(PoseStamped, self.pose_topic, self._on_pose, LATCHED,
                                                    callback_group=callback_group))
        return handles

    def _subscribe_tf(self, node: Node, callback_group: object) -> list:
        """tf2_ros' listener where it is importable, else this module's /tf and /tf_static subscriptions."""
        handles = []
        try:
            import tf2_ros
        except ImportError:
            tf2_ros = None
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:  # a PyPI set-up without the workspace's tf2_msgs
            self.tf_available = False
        else:
            if tf2_ros is not None:  # a regular install: tf2's own buffer and listener
                self.tf2_buffer = tf2_ros.Buffer()
                self._tf2_listener = tf2_ros.TransformListener(self.tf2_buffer, node, spin_thread=False)
            else:
                handles.append(node.create_subscription(TFMessage, "/tf_static", lambda m: self._on_tf(m, True),
                                                        TF_STATIC_QOS, callback_group=callback_group))
                handles.append(node.create_subscription(TFMessage, "/tf", lambda m: self._on_tf(m, False), TF_QOS,
                                                        callback_group=callback_group))
        return handles

    def _reject(self, what: str, err: Exception) -> None:
        self.rejected += 1
        self._warn(f"camera pose rejected ({what}): {err}; keeping the last valid one")

    def _on_tf(self, msg: object, static: bool) -> None:
        for t in msg.transforms:
            try:
                r = t.transform.rotation
                _check_unit(r.x, r.y, r.z, r.w)
                T = transform_msg_to_matrix(t.transform)
                if not t.child_frame_id:
                    raise ValueError("empty child_frame_id")
                self.tree.set_transform(t.header.frame_id, t.child_frame_id, T, _seconds(t.header.stamp), static)
            except ValueError as err:
                self._reject(f"{'/tf_static' if static else '/tf'} {t.header.frame_id!r} -> {t.child_frame_id!r}",
                             err)

    def _on_pose(self, msg: PoseStamped) -> None:
        try:
            o = msg.pose.orientation
            _check_unit(o.x, o.y, o.z, o.w)
            self.from_topic = pose_msg_to_matrix(msg.pose)
        except ValueError as err:
            self._reject(self.pose_topic, err)

    def T_WC(self, camera_frame: str, stamp: object = None) -> np.ndarray | None:
        """The pose (4, 4) of camera_frame in world at stamp (a builtin_interfaces/Time or seconds; None or 0: the
        latest), or None when no source has it (the reason: :meth:`missing`)."""
        if self.fixed is not None:
            return self.fixed
        T = None
        if camera_frame and self.tf_available:
            try:
                T = self._lookup(camera_frame, 0.0 if stamp is None else _seconds(stamp))
                if not np.isfinite(T).all():  # huge translations on the chain (tf2_ros' buffer does not check)
                    raise ValueError(f"the pose of {camera_frame!r} in {self.world_frame!r} is not finite")
                self.last_error = ""
            except (TransformError, ValueError) as err:
                self.last_error = str(err)
            except Exception as err:  # noqa: BLE001 - tf2_ros' exceptions (LookupException, ...)
                self.last_error = f"{type(err).__name__}: {err}"
        return T if T is not None else self.from_topic

    def _lookup(self, camera_frame: str, time_s: float) -> np.ndarray:
        wait_s = self._wait_s(camera_frame)
        if self.tf2_buffer is None:
            return self.tree.wait_lookup(self.world_frame, camera_frame, time_s or None, wait_s)
        from rclpy.duration import Duration
        from rclpy.time import Time
        when = Time(nanoseconds=int(round(time_s * 1e9)))
        t = self.tf2_buffer.lookup_transform(self.world_frame, camera_frame, when,
                                             timeout=Duration(nanoseconds=int(wait_s * 1e9)))
        r, p = t.transform.rotation, t.transform.translation
        return make_transform(quat_xyzw_to_matrix(np.array([r.x, r.y, r.z, r.w])), np.array([p.x, p.y, p.z]))

    def _wait_s(self, camera_frame: str) -> float:
        """How long a lookup may wait for transforms in flight: tf_wait_s where TF connects the frames (the /tf
        message of the frame's instant may come just after the image) or where nothing else could answer (start-up);
        0 where TF does not connect them and the latched pose topic has a pose (waiting could not help: measured,
        every frame of a camera without TF waited the whole 0.5 s)."""
        if self.from_topic is None:
            return self.tf_wait_s
        if self.tf2_buffer is not None:
            from rclpy.time import Time
            connected = self.tf2_buffer.can_transform(self.world_frame, camera_frame, Time())
        else:
            try:
                self.tree.lookup(self.world_frame, camera_frame, None)
                connected = True
            except TransformError:
                connected = False
        return self.tf_wait_s if connected else 0.0

    def describe(self) -> str:
        if self.fixed is not None:
            return "parameter camera_pose_W"
        tf = "/tf and /tf_static (tf2_ros)" if self.tf2_buffer is not None else "/tf and /tf_static"
        sources = ([tf] if self.tf_available else []) + ([self.pose_topic] if self.pose_topic else [])
        return " or ".join(sources) or "nothing (set camera_pose_W)"

    def missing(self, camera_frame: str) -> str:
        """Why T_WC(camera_frame) is None, for a log line or a service answer."""
        known = ", ".join(self.tree.frames()) or "none"
        why = f"; {self.last_error}" if self.last_error else ""
        return (f"no camera pose for frame {camera_frame!r} in {self.world_frame!r} (from {self.describe()}; "
                f"frames on TF: {known}{why}); set camera_pose_W or publish the calibration")


def _seconds(stamp: object) -> float:
    """builtin_interfaces/Time (or seconds) -> seconds."""
    if isinstance(stamp, (int, float)):
        return float(stamp)
    return stamp.sec + stamp.nanosec * 1e-9



def _check_unit(x: float, y: float, z: float, w: float) -> None:
    norm = math.sqrt(x * x + y * y + z * z + w * w) if all(math.isfinite(v) for v in (x, y, z, w)) else math.nan
    if not abs(norm - 1.0) <= QUATERNION_NORM_TOLERANCE:
        raise ValueError(f"quaternion ({x}, {y}, {z}, {w}) is not unit (norm {norm})")
