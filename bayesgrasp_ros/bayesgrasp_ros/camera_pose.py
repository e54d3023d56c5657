"""Where a node's camera pose T_WC comes from: the calibration parameter, /tf_static, or a latched PoseStamped.

In order of precedence:

1. ``camera_pose_W`` (7 numbers: the optical frame in ``world``): fixed, nothing is subscribed.
2. ``/tf_static`` (tf2_msgs/TFMessage, what a calibration's static_transform_publisher or robot_state_publisher
   give on a real cell): ``world_frame`` -> the depth image's ``header.frame_id``, composed through the tree
   (:class:`bayesgrasp_core.frames.FrameTree`). On PyPI ROS the project builds tf2_msgs' TFMessage itself
   (``ros2_ws/pypi_only``), so this works everywhere.
3. The latched PoseStamped on ``camera_pose_topic`` (``sim_node`` publishes it; empty name: not subscribed), used
   when /tf_static does not connect the two frames.
"""

from __future__ import annotations

import threading

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from bayesgrasp_core.frames import FrameTree, pose7_to_matrix
from bayesgrasp_ros.conversions import pose_msg_to_matrix, transform_msg_to_matrix
from bayesgrasp_ros.qos import LATCHED

__all__ = ["CameraPose", "TF_STATIC_QOS"]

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
        self._lock = threading.Lock()

    def subscribe(self, node: Node, callback_group: object = None) -> list:
        """Create the subscriptions this source needs on node; returns their handles (none with the parameter)."""
        if self.fixed is not None:
            return []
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

    def _on_tf(self, msg: object) -> None:
        with self._lock:
            for t in msg.transforms:
                self.tree.set(t.header.frame_id, t.child_frame_id, transform_msg_to_matrix(t.transform))

    def _on_pose(self, msg: PoseStamped) -> None:
        self.from_topic = pose_msg_to_matrix(msg.pose)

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

