"""infer_node's further depth cameras (``extra_cameras``; beyond the paper: a cell with more than one camera).

Each entry of ``extra_cameras`` is a camera namespace ``N`` whose topics follow the image pipeline's names: the depth
image ``N/image_raw`` and its CameraInfo ``N/camera_info`` (paired by stamp and checked by
:class:`bayesgrasp_ros.camera_input.DepthCamera`, as the first camera's), and the pose of the image's optical frame
(``header.frame_id``) in ``world_frame`` from the TF tree at the frame's stamp, else the latched PoseStamped
``N/pose`` (:class:`bayesgrasp_ros.camera_pose.CameraPose`; one TF listener serves every camera).

A request is planned on the first camera's frame and, for each further camera, its first frame received after the
request (or, with a frame age, its newest frame at most that old), waiting at most ``extra_camera_wait_s`` beyond the
first camera's frame: :func:`bayesgrasp_core.multiview.plan_frames` pools the cameras' object clouds, each frame's
depth scale undone from the table first (``table_depth_scale``), each point keeping its own camera's ray. A camera
without a frame in time or without a pose is left out of that plan, and the answer names it and why: one camera
that fails never stops the others from being served.

Shapes: each view's depth (H, W) metres, K (3, 3), T_WC (4, 4).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image

from bayesgrasp_core.multiview import CameraFrame
from bayesgrasp_ros.camera_input import Frame, DepthCamera
from bayesgrasp_ros.camera_pose import CameraPose

__all__ = ["DEFAULT_EXTRA_CAMERA_WAIT_S", "ExtraCameras", "ExtraViews", "camera_topics", "numbered_camera"]

DEFAULT_EXTRA_CAMERA_WAIT_S = 0.5
"""How long a request waits for the further cameras' frames once the first camera's is in (15 periods at 30 Hz:
cameras that are not triggered together still deliver; a camera that stopped costs each request at most this)."""


def camera_topics(namespace: str) -> tuple[str, str, str]:
    """(image, camera_info, pose) topics of a camera namespace, e.g. ``/camera2/depth``."""
    base = namespace.rstrip("/")
    if not base:
        raise ValueError(f"a camera namespace must not be empty or '/', got {namespace!r}")
    return f"{base}/image_raw", f"{base}/camera_info", f"{base}/pose"


def numbered_camera(index: int) -> tuple[str, str]:
    """(namespace, optical frame) of the numbered further camera index (0: the first further camera):
    ``/camera2/depth`` and ``camera2_depth_optical_frame``, ... (sim_node's ``extra_camera_azimuths_rad``, the cell's
    ``--extra-camera-azimuths``)."""
    return f"/camera{index + 2}/depth", f"camera{index + 2}_depth_optical_frame"


@dataclass(frozen=True)
class ExtraViews:
    """The further cameras' frames of one plan (as :class:`~bayesgrasp_core.multiview.CameraFrame`, posed), the key
    of each frame used (for the plan cache) and why each camera left out was left out."""

    frames: tuple[CameraFrame, ...]
    keys: tuple[tuple[str, int, int, float], ...]
    left_out: tuple[str, ...]

    def note(self) -> str:
        """The answer's words on the cameras: how many were used, and why the others were not."""
        used = f"{len(self.frames) + 1} of {len(self.frames) + len(self.left_out) + 1} cameras"
        return f"; {used}" + (f" ({'; '.join(self.left_out)})" if self.left_out else "")


class ExtraCameras:
    """The further cameras of infer_node (module docstring): their checked frames and poses."""

    def __init__(self, namespaces: Sequence[str], world_frame: str, warn: Callable[[str], None],
                 max_image_pixels: int, tf_from: CameraPose | None, primary_image_topic: str = "") -> None:
        self.namespaces = tuple(namespaces)
        self.topics = [camera_topics(ns) for ns in self.namespaces]
        if len(set(self.topics)) != len(self.topics):
            raise ValueError(f"extra_cameras names a camera twice: {list(self.namespaces)}")
        if primary_image_topic in {image for image, _, _ in self.topics}:
            raise ValueError(f"extra_cameras names the first camera (image_topic {primary_image_topic!r})")
        self.cameras = [DepthCamera(lambda text, ns=ns: warn(f"{ns}: {text}"), max_image_pixels=max_image_pixels)
                        for ns in self.namespaces]
        self.poses = [CameraPose(None, world_frame, pose_topic, tf_from=tf_from) for _, _, pose_topic in self.topics]

    def __len__(self) -> int:
        return len(self.namespaces)

    def subscribe(self, node: Node, qos: object, callback_group: object) -> list:
        """The image, CameraInfo and pose subscriptions of every further camera; their handles."""
        handles = []
        for (image, info, _), camera, pose in zip(self.topics, self.cameras, self.poses):
            handles.append(node.create_subscription(Image, image, camera.on_image, qos, callback_group=callback_group))
            handles.append(node.create_subscription(CameraInfo, info, camera.on_info, qos,
                                                    callback_group=callback_group))
            handles += pose.subscribe(node, callback_group)
        return handles

    def interrupt(self, reason: str) -> None:
        for camera in self.cameras:
            camera.interrupt(reason)

    def resume(self) -> None:
        for camera in self.cameras:
            camera.resume()

    def views(self, newer_than_s: float, max_age_s: float, wait_s: float) -> ExtraViews:
        """Each camera's frame received after the monotonic time newer_than_s (or at most max_age_s before it, with
        max_age_s > 0), waiting at most wait_s from now for them all, with its pose at its stamp (module docstring)."""
        frames, keys, left_out = [], [], []
        deadline = time.monotonic() + wait_s
        for ns, camera, pose in zip(self.namespaces, self.cameras, self.poses):
            frame = camera.wait_for_frame(newer_than_s, max(0.0, deadline - newer_than_s), max_age_s)
            if frame is None:
                why = camera.interrupted or f"no frame within {wait_s:.2f} s ({camera.staleness()})"
                left_out.append(f"{ns} left out: {why}")
                continue
            T_WC = pose.T_WC(frame.header.frame_id, frame.header.stamp)
            if T_WC is None:
                left_out.append(f"{ns} left out: {pose.missing(frame.header.frame_id)}")
                continue
            frames.append(CameraFrame(frame.depth_m, frame.K, T_WC))
            keys.append(_key(ns, frame))
        return ExtraViews(tuple(frames), tuple(keys), tuple(left_out))


def _key(namespace: str, frame: Frame) -> tuple[str, int, int, float]:
    return namespace, frame.header.stamp.sec, frame.header.stamp.nanosec, frame.received_s
