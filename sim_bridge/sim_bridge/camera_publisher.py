"""sim_node's camera on ROS: depth frames, CameraInfo, the camera pose (latched and on /tf_static), eye-in-hand /tf.

:class:`CameraPublisher` owns the camera's publishers of :class:`sim_bridge.sim_node.SimNode` (topic and frame names
are sim_node's parameters, :mod:`sim_bridge.sim_node_params`):

* ``image_topic`` (sensor_msgs/Image, ``depth_encoding``) and ``camera_info_topic`` (CameraInfo), frame
  ``camera_frame``, sensor-data QoS, one of each per :meth:`CameraPublisher.publish_frame`;
* ``camera_pose_topic`` (PoseStamped in ``world_frame``, latched), for a fixed camera only (a moving camera's pose
  is on /tf only: a latched one would be stale);
* ``/tf_static`` where tf2_msgs is importable (a regular Jazzy install): ``world`` -> camera frame (fixed mount) or
  ``camera_hand_link`` -> camera frame (``camera_mount: hand``), and ``world`` -> ``workspace``;
* ``/tf`` (eye-in-hand, where tf2_msgs is importable): ``world`` -> ``camera_hand_link`` from the arm's forward
  kinematics, by :meth:`CameraPublisher.publish_hand_tf`, which also moves the renderer's camera to that pose;
* further fixed cameras (``extra_camera_azimuths_rad``, each the camera turned by its angle about the workspace's
  vertical axis, :func:`sim_bridge.sim.extra_views.turned_about_workspace`): camera k's image, CameraInfo and latched
  pose under ``/camera<k>/depth`` (k = 2, 3, ...; frame ``camera<k>_depth_optical_frame``, on /tf_static too), a
  frame of each beside every frame of the first camera, with the same stamp.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header

from bayesgrasp_core.frames import pose7_to_matrix
from bayesgrasp_ros.extra_cameras import numbered_camera
from sim_bridge.conversions import depth_to_image, intrinsics_to_camera_info, matrix_to_pose, transform_to_msg
from sim_bridge.sim.cell import SimCell
from sim_bridge.sim.extra_views import turned_about_workspace

__all__ = ["LATCHED", "CameraPublisher"]

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""QoS of the camera pose and /tf_static: the last message reaches late subscribers."""
_TF_DEPTH = 100
"""History depth of the eye-in-hand /tf publisher."""


class _ExtraCamera(NamedTuple):
    """A further fixed camera: its optical frame, pose (4, 4) in world and publishers."""

    frame_id: str
    T_WC: np.ndarray
    image_pub: object
    info_pub: object
    pose_pub: object


class CameraPublisher:
    """The simulated camera's publishers on ``node``; publishes the camera pose once at construction.

    ``params`` is sim_node's parameter dict (:func:`sim_bridge.sim_node_params.declare_sim_parameters`).
    """

    def __init__(self, node: Node, cell: SimCell, params: dict) -> None:
        self.node = node
        self.cell = cell
        self.params = params
        self.eye_in_hand = params["camera_mount"] == "hand"
        """Whether the camera rides on ``camera_hand_link`` (its pose follows the arm)."""
        self.image_pub = node.create_publisher(Image, params["image_topic"], qos_profile_sensor_data)
        self.info_pub = node.create_publisher(CameraInfo, params["camera_info_topic"], qos_profile_sensor_data)
        self.pose_pub = node.create_publisher(PoseStamped, params["camera_pose_topic"], LATCHED)
        self.extra: list[_ExtraCamera] = []
        """The further cameras (``extra_camera_azimuths_rad``), in order."""
        for k, offset in enumerate(params["extra_camera_azimuths_rad"]):
            ns, frame = numbered_camera(k)
            self.extra.append(_ExtraCamera(
                frame, turned_about_workspace(cell.T_WC, cell.world.workspace, offset),
                node.create_publisher(Image, f"{ns}/image_raw", qos_profile_sensor_data),
                node.create_publisher(CameraInfo, f"{ns}/camera_info", qos_profile_sensor_data),
                node.create_publisher(PoseStamped, f"{ns}/pose", LATCHED)))
        self.tf_pub = None
        self.hand_tf_pub = None
        self._tf_message: type | None = None
        self._publish_camera_pose()

    def _publish_camera_pose(self) -> None:
        """The fixed camera's pose on camera_pose_topic, and the static transforms on /tf_static (if tf2_msgs)."""
        p = self.params
        stamp = self.node.get_clock().now().to_msg()
        if not self.eye_in_hand:  # a moving camera's pose is on /tf only (a latched one would be stale)
            self.pose_pub.publish(PoseStamped(header=Header(stamp=stamp, frame_id=p["world_frame"]),
                                              pose=matrix_to_pose(self.cell.T_WC)))
        for extra in self.extra:
            extra.pose_pub.publish(PoseStamped(header=Header(stamp=stamp, frame_id=p["world_frame"]),
                                               pose=matrix_to_pose(extra.T_WC)))
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:
            self.node.get_logger().info("tf2_msgs not available (ROS 2 from PyPI): the camera pose is the "
                                        f"camera_pose_W parameter and is latched on {p['camera_pose_topic']}")
            return
        self._tf_message = TFMessage
        self.tf_pub = self.node.create_publisher(TFMessage, "/tf_static", LATCHED)
        camera = (transform_to_msg(pose7_to_matrix(p["camera_pose_hand"]), p["camera_hand_link"], p["camera_frame"],
                                   stamp) if self.eye_in_hand else
                  transform_to_msg(self.cell.T_WC, p["world_frame"], p["camera_frame"], stamp))
        if self.eye_in_hand:
            self.hand_tf_pub = self.node.create_publisher(TFMessage, "/tf", _TF_DEPTH)
        self.tf_pub.publish(TFMessage(transforms=[
            camera,
            transform_to_msg(self.cell.world.workspace.T_WS, p["world_frame"], p["workspace_frame"], stamp),
            *(transform_to_msg(e.T_WC, p["world_frame"], e.frame_id, stamp) for e in self.extra),
        ]))

    def publish_hand_tf(self, stamp: Time) -> None:
        """world -> camera_hand_link on /tf (eye-in-hand), and the camera pose it implies into the renderer."""
        p = self.params
        T_W_hand = self.cell.arm.link_pose_W(p["camera_hand_link"])
        self.cell.T_WC = T_W_hand @ pose7_to_matrix(p["camera_pose_hand"])
        if self.hand_tf_pub is not None:
            self.hand_tf_pub.publish(self._tf_message(transforms=[transform_to_msg(T_W_hand, p["world_frame"],
                                                                                   p["camera_hand_link"], stamp)]))

    def publish_frame(self) -> None:
        """Render one depth frame and publish it with its CameraInfo (eye-in-hand: from the pose on /tf now)."""
        stamp = self.node.get_clock().now().to_msg()
        if self.eye_in_hand:  # the pose this frame is rendered from, with its stamp
            self.publish_hand_tf(stamp)
        cameras = [(self.params["camera_frame"], None, self.image_pub, self.info_pub),
                   *((e.frame_id, e.T_WC, e.image_pub, e.info_pub) for e in self.extra)]
        for frame_id, T_WC, image_pub, info_pub in cameras:
            frame = self.cell.render(T_WC)
            header = Header(stamp=stamp, frame_id=frame_id)
            image_pub.publish(depth_to_image(frame.depth_m, header, self.params["depth_encoding"]))
            info_pub.publish(intrinsics_to_camera_info(frame.K, frame.depth_m.shape[1], frame.depth_m.shape[0],
                                                       header))
