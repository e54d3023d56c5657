"""infer_node's further cameras without a running node (bayesgrasp_ros.extra_cameras): topic names, what is refused,
and which frames a plan gets: a fresh frame with its pose, a camera left out for want of a frame or of a pose, the
answer's words, and the TF listener shared with the first camera's pose source."""

from __future__ import annotations

import time

import numpy as np
import pytest

pytestmark = pytest.mark.ros

from geometry_msgs.msg import PoseStamped  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from bayesgrasp_core.frames import make_transform, rot_x  # noqa: E402
from bayesgrasp_ros.camera_pose import CameraPose  # noqa: E402
from bayesgrasp_ros.conversions import depth_to_image, intrinsics_to_camera_info, matrix_to_pose  # noqa: E402
from bayesgrasp_ros.extra_cameras import ExtraCameras, camera_topics  # noqa: E402
from bayesgrasp_ros.params import ParameterError, string_list  # noqa: E402

K = np.array([[100.0, 0.0, 32.0], [0.0, 100.0, 24.0], [0.0, 0.0, 1.0]])
T_WC = make_transform(rot_x(np.pi), np.array([0.1, 0.0, 0.6]))
WAIT_S = 0.05


def _cameras(*namespaces: str) -> ExtraCameras:
    return ExtraCameras(namespaces, "world", lambda text: None, 640 * 480, None)


def _send_frame(cameras: ExtraCameras, index: int, sec: int = 1) -> None:
    header = Header(frame_id="cam_optical")
    header.stamp.sec = sec
    depth = np.full((48, 64), 0.5, dtype=np.float32)
    cameras.cameras[index].on_info(intrinsics_to_camera_info(K, 64, 48, header))
    cameras.cameras[index].on_image(depth_to_image(depth, header, "32FC1"))


def _send_pose(cameras: ExtraCameras, index: int) -> None:
    cameras.poses[index]._on_pose(PoseStamped(header=Header(frame_id="world"), pose=matrix_to_pose(T_WC)))


def test_topics_and_refusals() -> None:
    assert camera_topics("/camera2/depth/") == ("/camera2/depth/image_raw", "/camera2/depth/camera_info",
                                                "/camera2/depth/pose")
    with pytest.raises(ValueError, match="empty"):
        camera_topics("/")
    with pytest.raises(ValueError, match="twice"):
        _cameras("/a", "/a/")
    with pytest.raises(ValueError, match="first camera"):
        ExtraCameras(["/camera/depth"], "world", lambda text: None, 100, None, "/camera/depth/image_raw")
    assert string_list("extra_cameras", None) == [] and string_list("extra_cameras", [" /a "]) == ["/a"]
    for bad in ("/a", [""], [1.5]):
        with pytest.raises(ParameterError, match="extra_cameras"):
            string_list("extra_cameras", bad)


def test_views_take_fresh_posed_frames_and_name_the_cameras_left_out() -> None:
    cameras = _cameras("/cam2", "/cam3", "/cam4")
    t_request = time.monotonic()
    _send_frame(cameras, 0)
    _send_pose(cameras, 0)
    _send_frame(cameras, 1)  # a frame, but no pose (no TF, nothing on /cam3/pose)
    views = cameras.views(t_request, 0.0, WAIT_S)  # /cam4 sends nothing
    assert len(views.frames) == 1 and len(views.keys) == 1 and views.keys[0][:3] == ("/cam2", 1, 0)
    np.testing.assert_allclose(views.frames[0].T_WC, T_WC, atol=1e-12)
    assert views.frames[0].depth_m.shape == (48, 64) and np.allclose(views.frames[0].K, K)
    assert views.left_out[0].startswith("/cam3 left out: no camera pose for frame 'cam_optical'")
    assert views.left_out[1].startswith(f"/cam4 left out: no frame within {WAIT_S:.2f} s (no frame received yet")
    assert views.note().startswith("; 2 of 4 cameras (/cam3 left out")
    later = time.monotonic()
    assert not cameras.views(later, 0.0, WAIT_S).frames  # /cam2's frame came before: not fresh
    assert len(cameras.views(later, 10.0, WAIT_S).frames) == 1  # unless a frame age allows it
    cameras.interrupt("deactivated")
    t0 = time.monotonic()
    assert cameras.views(t_request, 0.0, 5.0).left_out[-1] == "/cam4 left out: deactivated"
    assert time.monotonic() - t0 < 4.0  # at once, not after each camera's 5 s
    cameras.resume()
    silent = _cameras("/a", "/b", "/c")
    t0 = time.monotonic()
    assert len(silent.views(time.monotonic(), 0.0, 0.5).left_out) == 3
    assert time.monotonic() - t0 < 1.25  # one wait of 0.5 s for them all, not 0.5 s each (1.5 s)


def test_further_cameras_share_the_first_cameras_tf_listener_unless_it_has_a_fixed_pose() -> None:
    listening = CameraPose(None, "world", "")
    fixed = CameraPose([0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0], "world", "")
    shared = ExtraCameras(["/cam2"], "world", lambda text: None, 100, listening).poses[0]
    own = ExtraCameras(["/cam2"], "world", lambda text: None, 100, fixed).poses[0]
    assert shared._tf_from is listening and own._tf_from is None
