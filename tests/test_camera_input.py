"""DepthCamera (bayesgrasp_ros.camera_input) in-process: stamp pairing of image, CameraInfo and mask; bad input
recorded, never raised."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("sensor_msgs")

from builtin_interfaces.msg import Time  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from bayesgrasp_ros.camera_input import DepthCamera, Frame  # noqa: E402
from bayesgrasp_ros.conversions import depth_to_image, intrinsics_to_camera_info, mask_to_image  # noqa: E402

K = np.array([[100.0, 0.0, 16.0], [0.0, 100.0, 12.0], [0.0, 0.0, 1.0]])


def _header(sec: int) -> Header:
    return Header(stamp=Time(sec=sec, nanosec=0), frame_id="camera_depth_optical_frame")


def _feed(camera: DepthCamera, sec: int, mask: np.ndarray | None = None, mask_first: bool = False) -> None:
    depth = np.full((24, 32), 0.5, np.float32)
    if mask is not None and mask_first:
        camera.on_mask(mask_to_image(mask, _header(sec)))
    camera.on_image(depth_to_image(depth, _header(sec)))
    camera.on_info(intrinsics_to_camera_info(K, 32, 24, _header(sec)))
    if mask is not None and not mask_first:
        camera.on_mask(mask_to_image(mask, _header(sec)))


def test_without_mask_a_frame_is_its_image_and_info() -> None:
    seen: list[Frame] = []
    camera = DepthCamera(lambda _: None, seen.append)
    _feed(camera, 1)
    assert len(seen) == 1 and seen[0].mask is None and seen[0].header.stamp.sec == 1


@pytest.mark.parametrize("mask_first", [False, True])
def test_a_frame_waits_for_the_mask_of_its_stamp(mask_first: bool) -> None:
    seen: list[Frame] = []
    camera = DepthCamera(lambda _: None, seen.append, require_mask=True)
    _feed(camera, 1)  # no mask for stamp 1: not a frame yet
    assert seen == [] and "no object mask" in camera.staleness()
    mask = np.zeros((24, 32), bool)
    mask[5:9, 10:20] = True
    _feed(camera, 2, mask, mask_first)
    assert len(seen) == 1 and seen[0].header.stamp.sec == 2
    np.testing.assert_array_equal(seen[0].mask, mask)
    camera.on_mask(mask_to_image(mask, _header(1)))  # the late mask of stamp 1 completes that frame
    assert [f.header.stamp.sec for f in seen] == [2, 1]


def test_a_mask_of_the_wrong_size_is_reported() -> None:
    warnings: list[str] = []
    camera = DepthCamera(warnings.append, require_mask=True)
    _feed(camera, 1, np.zeros((12, 16), bool))
    assert camera.frame is None
    assert "mask is 16x12 but the depth image is 32x24" in camera.last_input_error and warnings
