"""sim_bridge.conversions: every message <-> array function round-trips; bad images are refused with the reason."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytestmark = pytest.mark.ros

from builtin_interfaces.msg import Duration, Time  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from sim_bridge.conversions import (  # noqa: E402
    camera_info_to_intrinsics,
    depth_to_image,
    image_to_depth,
    intrinsics_to_camera_info,
    matrix_to_pose,
    msg_to_transform,
    trajectory_to_arrays,
    transform_to_msg,
)
from bayesgrasp_core.frames import make_transform, pose7_to_matrix, rot_x, rot_z  # noqa: E402


def _depth() -> np.ndarray:
    d = np.random.default_rng(0).uniform(0.3, 1.5, size=(48, 64)).astype(np.float32)
    d[0, :5] = 0.0
    return d


def test_depth_round_trips_in_both_encodings() -> None:
    d = _depth()
    back = image_to_depth(depth_to_image(d, Header(frame_id="cam"), "32FC1"))
    assert np.array_equal(back, d)
    mm = depth_to_image(d, Header(), "16UC1")
    assert mm.encoding == "16UC1" and mm.step == 2 * 64
    assert np.abs(image_to_depth(mm) - d).max() <= 0.0005 + 1e-6  # millimetre rounding
    assert (image_to_depth(mm)[0, :5] == 0).all()


def test_bad_images_are_refused_with_the_reason() -> None:
    img = depth_to_image(_depth(), Header(), "32FC1")
    img.encoding = "rgb8"
    with pytest.raises(ValueError, match="unsupported depth encoding 'rgb8'"):
        image_to_depth(img)
    img = depth_to_image(_depth(), Header(), "32FC1")
    img.step = 100
    with pytest.raises(ValueError, match="step"):
        image_to_depth(img)
    img = depth_to_image(_depth(), Header(), "32FC1")
    img.height = 47
    with pytest.raises(ValueError, match="bytes"):
        image_to_depth(img)
    with pytest.raises(ValueError, match="unsupported"):
        depth_to_image(_depth(), Header(), "mono8")


def test_non_finite_depth_reads_as_no_reading() -> None:
    d = _depth()
    d[1, 1], d[2, 2], d[3, 3] = np.nan, np.inf, -1.0
    back = image_to_depth(depth_to_image(d, Header(), "32FC1"))
    assert back[1, 1] == 0 and back[2, 2] == 0 and back[3, 3] == 0


def test_camera_info_round_trip() -> None:
    K = np.array([[540.0, 0, 320], [0, 540.0, 240], [0, 0, 1]])
    info = intrinsics_to_camera_info(K, 640, 480, Header(frame_id="cam"))
    K2, w, h = camera_info_to_intrinsics(info)
    assert np.array_equal(K, K2) and (w, h) == (640, 480)
    info.k = [0.0] * 9
    with pytest.raises(ValueError, match="pinhole"):
        camera_info_to_intrinsics(info)


def test_transform_and_pose_round_trip() -> None:
    T = make_transform(rot_z(0.3) @ rot_x(2.0), np.array([0.1, -0.2, 0.6]))
    msg = transform_to_msg(T, "world", "cam", Time(sec=1))
    assert msg.header.frame_id == "world" and msg.child_frame_id == "cam"
    assert np.allclose(msg_to_transform(msg), T)
    pose = matrix_to_pose(T)
    o = pose.orientation
    assert np.allclose(pose7_to_matrix([pose.position.x, pose.position.y, pose.position.z, o.x, o.y, o.z, o.w]), T)
    with pytest.raises(ValueError):
        pose7_to_matrix([0, 0, 0, 0, 0, 0, 0])


def test_trajectory_reorders_joints_and_reads_times() -> None:
    msg = JointTrajectory(joint_names=["b", "a"], points=[
        JointTrajectoryPoint(positions=[2.0, 1.0], velocities=[0.2, 0.1], time_from_start=Duration(sec=0, nanosec=500_000_000)),
        JointTrajectoryPoint(positions=[4.0, 3.0], velocities=[0.0, 0.0], time_from_start=Duration(sec=1)),
    ])
    t, q, dq = trajectory_to_arrays(msg, ["a", "b"])
    assert np.allclose(t, [0.5, 1.0]) and np.allclose(q, [[1, 2], [3, 4]]) and np.allclose(dq, [[0.1, 0.2], [0, 0]])
    with pytest.raises(ValueError, match="lacks joints"):
        trajectory_to_arrays(msg, ["a", "c"])
    with pytest.raises(ValueError, match="no points"):
        trajectory_to_arrays(JointTrajectory(joint_names=["a"]), ["a"])
    assert math.isclose(t[-1], 1.0)
