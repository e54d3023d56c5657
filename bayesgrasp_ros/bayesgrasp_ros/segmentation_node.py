"""``ros2 run bayesgrasp_ros segmentation_node``: depth image -> object mask and object cloud in the workspace frame.

Subscribes the depth Image (32FC1 metres or 16UC1 millimetres, any size whose CameraInfo of the same stamp matches)
and its CameraInfo; for every frame publishes ``/bayesgrasp/mask`` (mono8, 255 on objects, the image's header) and
``/bayesgrasp/object_points`` (PointCloud2 in the workspace frame, exactly 2048 points:
``bayesgrasp_core.perception``). Both outputs use the input's ``camera_qos`` (sensor_data or reliable).
``infer_node`` with ``mask_topic`` set consumes the mask; ``infer_node`` with ``cloud_topic`` set consumes the cloud
(docs/latency.md). The segmenter is the shipped U-Net (``weights_dir`` to use others). The camera pose is
``camera_pose_W``, or /tf_static (``world_frame`` -> the image's frame), or the latched PoseStamped on
``camera_pose_topic`` (:mod:`bayesgrasp_ros.camera_pose`); the workspace pose ``workspace_pose_W``.
``table_depth_scale`` (on by default, as infer_node's) undoes each frame's depth scale, read off the table at
``table_height_S_m`` (:mod:`bayesgrasp_core.depth_scale`). A frame without objects (or with fewer valid object
points than the cloud needs) publishes the (empty) mask and an **empty cloud** (0 points, the frame's stamp: "no
object", so that infer_node answers at once instead of waiting for a cloud), with a log line; bad input is logged
and skipped (images beyond ``max_image_pixels`` included).
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, PointCloud2
from std_msgs.msg import Header

from bayesgrasp_core.depth_scale import served_table_scale
from bayesgrasp_core.frames import pose7_to_matrix
from bayesgrasp_core.perception import (CloudConfig, EmptyMaskError, InsufficientPointsError, PerceptionError,
                                        depth_to_cloud_S)
from bayesgrasp_core.plan_types import SERVED_TABLE_SCALE
from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels, PlanConfig, WeightsError
from bayesgrasp_ros.camera_input import DEFAULT_MAX_IMAGE_PIXELS, DepthCamera, Frame
from bayesgrasp_ros.camera_pose import CameraPose
from bayesgrasp_ros.conversions import mask_to_image, points_to_cloud_msg
from bayesgrasp_ros.qos import camera_qos
from bayesgrasp_ros.node_main import limit_torch_threads, run_node
from bayesgrasp_ros.params import declare


class SegmentationNode(Node):
    """See the module docstring."""

    def __init__(self) -> None:
        super().__init__("segmentation_node")
        d = lambda name, default: declare(self, name, default)  # noqa: E731 - ints accepted for floats
        weights = d("weights_dir", "") or str(DEFAULT_WEIGHTS_DIR)
        limit_torch_threads(d("torch_threads", 1))
        image_topic = d("image_topic", "/camera/depth/image_raw")
        info_topic = d("camera_info_topic", "/camera/depth/camera_info")
        pose_topic = d("camera_pose_topic", "/camera/depth/pose")
        cam = declare(self, "camera_pose_W", None, "[x, y, z, qx, qy, qz, qw] of the optical frame in world",
                      float_array=True)
        self.T_WS = pose7_to_matrix(d("workspace_pose_W", [0.35, -0.15, -0.05, 0.0, 0.0, 0.0, 1.0]))
        self.workspace_frame = d("workspace_frame", "workspace")
        self.camera_pose = CameraPose(cam, d("world_frame", "world"), pose_topic)
        self.segmenter = GraspModels.load(weights).segmenter  # raises WeightsError with the reason
        self.cloud_config = CloudConfig(table_scale=served_table_scale(d("table_depth_scale", SERVED_TABLE_SCALE),
                                                                       d("table_height_S_m", PlanConfig.table_height_m)))
        qos = camera_qos(d("camera_qos", "sensor_data"))
        self.mask_pub = self.create_publisher(Image, d("mask_topic", "/bayesgrasp/mask"), qos)
        self.cloud_pub = self.create_publisher(PointCloud2, d("cloud_topic", "/bayesgrasp/object_points"), qos)
        self.camera = DepthCamera(lambda text: self.get_logger().warn(text, throttle_duration_sec=5.0), self._segment,
                                  max_image_pixels=d("max_image_pixels", DEFAULT_MAX_IMAGE_PIXELS))
        self.create_subscription(Image, image_topic, self.camera.on_image, qos)
        self.create_subscription(CameraInfo, info_topic, self.camera.on_info, qos)
        self.camera_pose.subscribe(self)

    def _segment(self, frame: Frame) -> None:
        try:
            self._segment_frame(frame)
        except Exception:
            if not self.context.ok():  # a frame in flight when a signal shut the context: nothing to report
                return
            raise

    def _segment_frame(self, frame: Frame) -> None:
        mask = self.segmenter.mask(frame.depth_m)
        self.mask_pub.publish(mask_to_image(mask, frame.header))
        T_WC = self.camera_pose.T_WC(frame.header.frame_id, frame.header.stamp)  # at the frame's stamp: eye-in-hand
        if T_WC is None:
            self.get_logger().warn(f"mask published, no cloud: {self.camera_pose.missing(frame.header.frame_id)}",
                                   throttle_duration_sec=5.0)
            return
        header = Header(stamp=frame.header.stamp, frame_id=self.workspace_frame)
        try:
            points, _ = depth_to_cloud_S(frame.depth_m, mask, frame.K, T_WC, self.T_WS, self.cloud_config)
        except (EmptyMaskError, InsufficientPointsError) as err:
            self.get_logger().info(f"empty object cloud: {err}", throttle_duration_sec=5.0)
            points = np.zeros((0, 3), dtype=np.float32)
        except PerceptionError as err:
            self.get_logger().info(f"no object cloud: {err}", throttle_duration_sec=5.0)
            return
        self.cloud_pub.publish(points_to_cloud_msg(np.asarray(points), header))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run bayesgrasp_ros segmentation_node``."""
    return run_node(SegmentationNode, "segmentation_node", config_errors=(WeightsError, ValueError), args=args)


if __name__ == "__main__":
    sys.exit(main())
