"""Where a node's camera pose T_WC comes from: the calibration parameter, /tf_static, or a latched PoseStamped.

In order of precedence:

1. ``camera_pose_W`` (7 numbers: the optical frame in ``world``): fixed, nothing is subscribed.
2. ``/tf_static`` (tf2_msgs/TFMessage, what a calibration's static_transform_publisher or robot_state_publisher
   give on a real cell): ``world_frame`` -> the depth image's ``header.frame_id``, composed through the tree
   (:class:`bayesgrasp_core.frames.FrameTree`). On PyPI ROS the project builds tf2_msgs' TFMessage itself
   (``ros2_ws/pypi_only``), so this works everywhere.
3. The latched PoseStamped on ``camera_pose_topic`` (``sim_node`` publishes it; empty name: not subscribed), used
   when /tf_static does not connect the two frames.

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

from bayesgrasp_core.frames import FrameTree, pose7_to_matrix
from bayesgrasp_ros.conversions import pose_msg_to_matrix, transform_msg_to_matrix
from bayesgrasp_ros.qos import LATCHED

__all__ = ["CameraPose", "TF_STATIC_QOS"]

QUATERNION_NORM_TOLERANCE = 0.01
"""A pose's quaternion must have a norm within 1 +- this (a calibration's is unit to round-off)."""

TF_STATIC_QOS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""tf2_ros' static listener profile (every static broadcaster's latched message is kept)."""


class CameraPose:
    """T_WC of a camera frame by the rules of the module docstring."""

    def __init__(self, camera_pose_W: list[float] | None, world_frame: str, pose_topic: str) -> None:
        self.fixed = pose7_to_matrix(camera_pose_W) if camera_pose_W else None
        self.world_frame = world_frame
        self.pose_topic = pose_topic
        self.tree = FrameTree()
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
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:  # a PyPI set-up without the workspace's tf2_msgs
            self.tf_available = False
        else:
            handles.append(node.create_subscription(TFMessage, "/tf_static", self._on_tf, TF_STATIC_QOS,
                                                    callback_group=callback_group))
        if self.pose_topic:
            handles.append(node.create_subscription(PoseStamped, self.pose_topic, self._on_pose, LATCHED,
                                                    callback_group=callback_group))
        return handles

    def _reject(self, what: str, err: Exception) -> None:
        self.rejected += 1
        self._warn(f"camera pose rejected ({what}): {err}; keeping the last valid one")

    def _on_tf(self, msg: object) -> None:
        for t in msg.transforms:
            try:
                r = t.transform.rotation
                _check_unit(r.x, r.y, r.z, r.w)
                T = transform_msg_to_matrix(t.transform)
                if not t.child_frame_id:
                    raise ValueError("empty child_frame_id")
                with self._lock:
                    self.tree.set(t.header.frame_id, t.child_frame_id, T)
            except ValueError as err:
                self._reject(f"/tf_static {t.header.frame_id!r} -> {t.child_frame_id!r}", err)

    def _on_pose(self, msg: PoseStamped) -> None:
        try:
            o = msg.pose.orientation
            _check_unit(o.x, o.y, o.z, o.w)
            self.from_topic = pose_msg_to_matrix(msg.pose)
        except ValueError as err:
            self._reject(self.pose_topic, err)

    def T_WC(self, camera_frame: str) -> np.ndarray | None:
        """The pose (4, 4) of camera_frame in world, or None when no source has it yet."""
        if self.fixed is not None:
            return self.fixed
        with self._lock:
            T = self.tree.lookup(self.world_frame, camera_frame) if camera_frame else None
        return T if T is not None else self.from_topic

    def describe(self) -> str:
        if self.fixed is not None:
            return "parameter camera_pose_W"
        sources = (["/tf_static"] if self.tf_available else []) + ([self.pose_topic] if self.pose_topic else [])
        return " or ".join(sources) or "nothing (set camera_pose_W)"

    def missing(self, camera_frame: str) -> str:
        """Why T_WC(camera_frame) is None, for a log line or a service answer."""
        known = ", ".join(self.tree.frames()) or "none"
        return (f"no camera pose for frame {camera_frame!r} in {self.world_frame!r} (from {self.describe()}; "
                f"frames on /tf_static: {known}); set camera_pose_W or publish the calibration")



def _check_unit(x: float, y: float, z: float, w: float) -> None:
    norm = math.sqrt(x * x + y * y + z * z + w * w) if all(math.isfinite(v) for v in (x, y, z, w)) else math.nan
    if not abs(norm - 1.0) <= QUATERNION_NORM_TOLERANCE:
        raise ValueError(f"quaternion ({x}, {y}, {z}, {w}) is not unit (norm {norm})")
