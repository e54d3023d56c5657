"""Depth-camera input shared by the nodes: image + CameraInfo paired by stamp, checked, kept as the latest frame.

An image is used with the CameraInfo of the same header stamp (as an image_transport camera subscriber pairs them),
checked against it (size, encoding, step) and converted to metric depth (REP 118; NaN / inf / negative read as "no
reading"). Bad input never raises: the reason is kept in ``last_input_error`` and given to the ``warn`` callback.

With ``require_mask`` a frame is complete only with its object mask (``segmentation_node``'s mono8 image of the same
stamp, :meth:`DepthCamera.on_mask`): checked frames wait in a short buffer for their mask, and only a frame with a
mask becomes the latest one. :meth:`DepthCamera.on_cloud` takes ``segmentation_node``'s object cloud instead (a
PointCloud2 already in the workspace frame, 24 kB against a 1.2 MB depth image: no pairing, no conversion of depth):
its frames carry ``points_S`` and no depth. A cloud arrives after its depth frame by the segmentation's time, so its
"received" time is taken back to its depth frame's stamp (with ``stamp_clock``, the ROS clock the stamps are on:
received = now - (clock now - stamp)); a stamp more than ``MAX_CLOUD_LAG_S`` old or in the future (another clock:
a bag not restamped, sim time) counts as received on arrival.

Freshness: :meth:`DepthCamera.wait_for_frame` returns the first frame received after the request, or with
``max_age_s > 0`` the newest frame at once when it was received at most that long ago (docs/latency.md).
Threads: the callbacks and :meth:`DepthCamera.wait_for_frame` may run on different executor threads.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from sensor_msgs.msg import CameraInfo, Image, PointCloud2
from std_msgs.msg import Header

from bayesgrasp_ros.conversions import camera_info_to_intrinsics, cloud_msg_to_points, image_to_depth, image_to_mask

__all__ = ["Frame", "DepthCamera", "DEFAULT_MAX_IMAGE_PIXELS", "DEFAULT_MAX_CLOUD_POINTS"]

DEFAULT_MAX_IMAGE_PIXELS = 1280 * 1024
"""Largest depth image accepted (a node's ``max_image_pixels``): 1.3 Mpx covers the common depth cameras (RealSense
D4xx 1280x720, Azure Kinect 1024x1024); a 4000x3000 frame was planned in 2.7 s at ~1 GB peak before this bound."""

PAIRING_BUFFER = 30
"""Images, CameraInfos and unmasked frames kept while waiting for their partner of the same stamp (1 s at 30 Hz: a
segmentation node that lags a few frames behind still finds its depth frame)."""


DEFAULT_MAX_CLOUD_POINTS = 65536
"""Largest object cloud accepted (segmentation_node sends 2048 points)."""
MAX_CLOUD_LAG_S = 2.0
"""A cloud whose stamp is older than this (or in the future) is taken as on another clock (module docstring)."""


@dataclass
class Frame:
    """A checked frame: metric depth (H, W) float32 and K (3, 3) (None for a cloud frame), its header, monotonic
    receive time (s), the object mask (H, W) bool when the frame was paired with one, and the object points
    (N, 3) float32 in the workspace frame, metres, for a cloud frame (N = 0: no object)."""

    depth_m: np.ndarray | None
    K: np.ndarray | None
    header: Header
    received_s: float
    mask: np.ndarray | None = None
    points_S: np.ndarray | None = None


def _stamp_key(header: Header) -> tuple[int, int]:
    return header.stamp.sec, header.stamp.nanosec


class DepthCamera:
    """The latest checked frame of a depth camera (see the module docstring); on_frame is called with each new one."""

    def __init__(self, warn: Callable[[str], None], on_frame: Callable[[Frame], None] | None = None,
                 require_mask: bool = False, max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS) -> None:
        self.warn = warn
        self.max_image_pixels = max_image_pixels
        self.on_frame = on_frame
        self.require_mask = require_mask
        self.frame: Frame | None = None
        self.last_input_error = ""
        self._infos: dict[tuple[int, int], CameraInfo] = {}
        self._pending: dict[tuple[int, int], Image] = {}
        self._unmasked: dict[tuple[int, int], Frame] = {}
        self._masks: dict[tuple[int, int], Image] = {}
        self.interrupted = ""
        self.cloud_frame = "workspace"
        """The frame_id an object cloud must carry (on_cloud)."""
        self.max_cloud_points = DEFAULT_MAX_CLOUD_POINTS
        self.stamp_clock: Callable[[], float] | None = None
        """The stamps' clock now, in seconds (a node's ROS clock); None: clouds count as received on arrival."""
        self._cv = threading.Condition()

    def _too_large(self, width: int, height: int, what: str) -> bool:
        if width * height <= self.max_image_pixels:
            return False
        self._error(f"{what} of {width}x{height} = {width * height} pixels is beyond max_image_pixels = "
                    f"{self.max_image_pixels}")
        return True

    def on_info(self, msg: CameraInfo) -> None:
        if self._too_large(msg.width, msg.height, "CameraInfo"):
            return
        key = _stamp_key(msg.header)
        image = self._pending.pop(key, None)
        self._infos[key] = msg
        while len(self._infos) > PAIRING_BUFFER:
            self._infos.pop(next(iter(self._infos)))
        if image is not None:
            self._accept(image, msg)

    def on_image(self, msg: Image) -> None:
        if self._too_large(msg.width, msg.height, "an image"):
            return
        info = self._infos.get(_stamp_key(msg.header))
        if info is None:
            self._pending[_stamp_key(msg.header)] = msg
            while len(self._pending) > PAIRING_BUFFER:
                self._pending.pop(next(iter(self._pending)))
                self._error("images arrive without a CameraInfo of the same stamp")
            return
        self._accept(msg, info)

    def _error(self, reason: str) -> None:
        self.last_input_error = reason
        self.warn(f"frame dropped: {reason}")

    def _accept(self, msg: Image, info: CameraInfo) -> None:
        try:
            K, width, height = camera_info_to_intrinsics(info)
            if (msg.width, msg.height) != (width, height):
                raise ValueError(f"image is {msg.width}x{msg.height} but CameraInfo says {width}x{height}")
            depth = image_to_depth(msg)
        except ValueError as err:
            self._error(str(err))
            return
        frame = Frame(depth, K, msg.header, time.monotonic())
        if not self.require_mask:
            self._publish(frame)
            return
        key = _stamp_key(msg.header)
        mask = self._masks.pop(key, None)
        if mask is not None:
            self._attach_mask(frame, mask)
            return
        self._unmasked[key] = frame
        while len(self._unmasked) > PAIRING_BUFFER:
            self._unmasked.pop(next(iter(self._unmasked)))

    def on_mask(self, msg: Image) -> None:
        """The object mask of a frame (mono8, same stamp as its depth image)."""
        if self._too_large(msg.width, msg.height, "a mask"):
            return
        key = _stamp_key(msg.header)
        frame = self._unmasked.pop(key, None)
        if frame is None:
            self._masks[key] = msg
            while len(self._masks) > PAIRING_BUFFER:
                self._masks.pop(next(iter(self._masks)))
                self._error("masks arrive without a depth frame of the same stamp")
            return
        self._attach_mask(frame, msg)

    def on_cloud(self, msg: PointCloud2) -> None:
        """An object cloud in the workspace frame (segmentation_node's; no points: no object in the frame)."""
        try:
            if msg.header.frame_id != self.cloud_frame:
                raise ValueError(f"the object cloud is in frame {msg.header.frame_id!r}, not the workspace frame "
                                 f"{self.cloud_frame!r}")
            if msg.width * msg.height > self.max_cloud_points:
                raise ValueError(f"an object cloud of {msg.width * msg.height} points is beyond max_cloud_points = "
                                 f"{self.max_cloud_points}")
            points = cloud_msg_to_points(msg)
        except ValueError as err:
            self._error(str(err))
            return
        points = points[np.isfinite(points).all(axis=1)]
        received = time.monotonic()
        if self.stamp_clock is not None:
            lag = self.stamp_clock() - (msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
            received -= lag if 0.0 <= lag <= MAX_CLOUD_LAG_S else 0.0
        self._publish(Frame(None, None, msg.header, received, points_S=points))

    def _attach_mask(self, frame: Frame, msg: Image) -> None:
        try:
            mask = image_to_mask(msg)
            if mask.shape != frame.depth_m.shape:
                raise ValueError(f"mask is {mask.shape[1]}x{mask.shape[0]} but the depth image is "
                                 f"{frame.depth_m.shape[1]}x{frame.depth_m.shape[0]}")
        except ValueError as err:
            self._error(str(err))
            return
        frame.mask = mask
        self._publish(frame)

    def _publish(self, frame: Frame) -> None:
        with self._cv:
            self.frame = frame
            self.last_input_error = ""
            self._cv.notify_all()
        if self.on_frame is not None:
            try:
                self.on_frame(frame)
            except Exception as err:  # noqa: BLE001 - no frame may stop the node; the reason is logged
                self._error(f"processing failed: {type(err).__name__}: {err}")

    def interrupt(self, reason: str) -> None:
        """Wake every waiting request: they return None at once (see :attr:`interrupted`) until :meth:`resume`."""
        with self._cv:
            self.interrupted = reason
            self._cv.notify_all()

    def resume(self) -> None:
        with self._cv:
            self.interrupted = ""

    def wait_for_frame(self, newer_than_s: float, timeout_s: float, max_age_s: float = 0.0) -> Frame | None:
        """The first frame received after the monotonic time newer_than_s, waiting at most timeout_s; else None
        (at once while interrupted). With max_age_s > 0 the latest frame is returned at once when it was received
        at most max_age_s before newer_than_s (a caller that knows the scene is static)."""
        deadline = newer_than_s + timeout_s
        with self._cv:
            if max_age_s > 0 and self.frame is not None and newer_than_s - self.frame.received_s <= max_age_s:
                return None if self.interrupted else self.frame
            while self.frame is None or self.frame.received_s <= newer_than_s:
                if self.interrupted:
                    return None
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                self._cv.wait(timeout=remaining)
            return self.frame

    def staleness(self) -> str:
        """A human-readable note on the latest frame, for "no fresh frame" answers."""
        if self.frame is None and self._unmasked:
            age = "depth frames arrive but no object mask of the same stamp (is segmentation_node running?)"
        elif self.frame is None:
            age = "no frame received yet"
        else:
            age = f"the last frame is {time.monotonic() - self.frame.received_s:.2f} s old"
        return age + (f"; last input error: {self.last_input_error}" if self.last_input_error else "")
