"""The interface package: types import, fields are as documented, messages round-trip through rclpy's serializer;
the conversions module round-trips grasps and durations."""

from __future__ import annotations

import math

import pytest
import torch

pytestmark = pytest.mark.ros

import rclpy.serialization as rclpy_serialization  # noqa: E402  (needs ROS: run via scripts/run_tests.sh)
from builtin_interfaces.msg import Duration  # noqa: E402
from geometry_msgs.msg import Pose  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from bayesgrasp_core.grasp import tcp_rotation_S  # noqa: E402
from bayesgrasp_interfaces.msg import GraspCandidate, GraspCandidateArray  # noqa: E402
from bayesgrasp_interfaces.srv import RequestGrasp  # noqa: E402
from bayesgrasp_ros.conversions import (  # noqa: E402
    ScoredGrasp,
    duration_to_seconds,
    grasp_to_pose,
    msg_to_scored_grasp,
    pose_to_grasp,
    scored_grasp_to_msg,
    seconds_to_duration,
)


def _candidate(k: int) -> GraspCandidate:
    grasp = ScoredGrasp((0.11 + k, 0.12, 0.13), 0.3 * k - 1.0, 0.08, -1.5 * k, -1.0 * k, -0.5 * k,
                        success_probability=0.5 + 0.1 * k)
    return scored_grasp_to_msg(grasp, Header(frame_id="workspace"))


def test_fields_are_as_documented() -> None:
    assert set(GraspCandidate.get_fields_and_field_types()) == {
        "pose", "yaw", "width", "log_posterior", "log_ratio", "log_prior", "approach_occupancy", "score",
        "success_probability"}
    assert GraspCandidate.get_fields_and_field_types()["pose"] == "geometry_msgs/PoseStamped"
    assert set(RequestGrasp.Request.get_fields_and_field_types()) == {"num_samples", "timeout", "max_candidates",
                                                                      "map_only", "max_frame_age"}
    assert set(RequestGrasp.Response.get_fields_and_field_types()) == {
        "success", "message", "observation_stamp", "best", "candidates", "stage_names", "stage_ms", "shared_plan"}
    assert GraspCandidateArray.get_fields_and_field_types()["candidates"] == "sequence<bayesgrasp_interfaces/GraspCandidate>"


def test_messages_round_trip_through_rclpy_serialization() -> None:
    ser, deser = rclpy_serialization.serialize_message, rclpy_serialization.deserialize_message
    cand = _candidate(2)
    assert deser(ser(cand), GraspCandidate) == cand
    array = GraspCandidateArray(header=Header(frame_id="workspace"), candidates=[_candidate(k) for k in range(4)])
    back = deser(ser(array), GraspCandidateArray)
    assert back == array and len(back.candidates) == 4
    req = RequestGrasp.Request(num_samples=256, timeout=Duration(sec=1, nanosec=500_000_000), max_candidates=5)
    assert deser(ser(req), RequestGrasp.Request) == req
    resp = RequestGrasp.Response(success=True, message="ok", best=_candidate(0), candidates=[_candidate(0), _candidate(1)])
    assert deser(ser(resp), RequestGrasp.Response) == resp


@pytest.mark.parametrize("yaw", [-math.pi + 1e-6, -2.0, -0.3, 0.0, 0.7, 1.5707963, 3.0])
def test_grasp_pose_round_trip_and_convention(yaw: float) -> None:
    pose = grasp_to_pose((0.1, 0.2, 0.05), yaw)
    x_S, yaw_back = pose_to_grasp(pose)
    assert x_S == pytest.approx((0.1, 0.2, 0.05))
    assert math.cos(yaw_back - yaw) == pytest.approx(1.0, abs=1e-12)
    # quaternion (x, y, z, w) -> rotation matrix equals Rz(yaw) Rx(pi) of the core
    x, y, z, w = pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w
    R = torch.tensor([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ], dtype=torch.float64)
    q = torch.tensor([math.cos(yaw), math.sin(yaw)], dtype=torch.float64)
    torch.testing.assert_close(R, tcp_rotation_S(q))
    assert R[2, 2] == pytest.approx(-1.0)  # the approach (TCP z) points down


def test_candidate_round_trip_and_bad_poses() -> None:
    grasp = ScoredGrasp((0.1, 0.2, 0.03), 1.2, 0.07, -3.0, -2.0, -1.0, 0.25, -5.5)
    back = msg_to_scored_grasp(scored_grasp_to_msg(grasp, Header(frame_id="workspace")))
    assert back.x_S == pytest.approx(grasp.x_S) and back.yaw_rad == pytest.approx(grasp.yaw_rad)
    assert (back.width_m, back.log_posterior, back.log_ratio, back.log_prior) == (0.07, -3.0, -2.0, -1.0)
    assert (back.approach_occupancy, back.score) == (0.25, -5.5)
    assert back.success_probability is None  # not computed for this grasp: -1 in the message, None back
    assert scored_grasp_to_msg(grasp, Header()).success_probability == -1.0
    assert scored_grasp_to_msg(grasp, Header()) == scored_grasp_to_msg(grasp, Header())  # comparable
    scored = ScoredGrasp((0.1, 0.2, 0.03), 1.2, 0.07, -3.0, -2.0, -1.0, success_probability=0.8)
    assert msg_to_scored_grasp(scored_grasp_to_msg(scored, Header())).success_probability == 0.8
    tilted = Pose()
    tilted.orientation.w = 1.0  # identity: the approach points up, not a top-down grasp
    with pytest.raises(ValueError, match="top-down"):
        pose_to_grasp(tilted)


def test_durations() -> None:
    for s in (0.0, 0.25, 1.5, 12.000000001):
        assert duration_to_seconds(seconds_to_duration(s)) == pytest.approx(s, abs=1e-9)
    assert seconds_to_duration(2.75) == Duration(sec=2, nanosec=750_000_000)
    with pytest.raises(ValueError):
        seconds_to_duration(-1.0)


def test_cloud_and_mask_conversions_round_trip() -> None:
    import numpy as np

    from bayesgrasp_ros.conversions import cloud_msg_to_points, image_to_mask, mask_to_image, points_to_cloud_msg

    pts = np.random.default_rng(0).uniform(0, 0.3, size=(2048, 3)).astype(np.float32)
    msg = points_to_cloud_msg(pts, Header(frame_id="workspace"))
    assert msg.width == 2048 and msg.point_step == 12
    assert np.array_equal(cloud_msg_to_points(rclpy_serialization.deserialize_message(
        rclpy_serialization.serialize_message(msg), type(msg))), pts)
    mask = np.random.default_rng(1).random((48, 64)) > 0.7
    assert np.array_equal(image_to_mask(mask_to_image(mask, Header())), mask)
    with pytest.raises(ValueError, match="mono8"):
        bad = mask_to_image(mask, Header())
        bad.encoding = "rgb8"
        image_to_mask(bad)


def test_the_cell_hands_the_best_grasp_to_the_planner_first() -> None:
    """With approach_weight 0 a posterior sample can outrank the MAP in candidates; the cell still tries best first."""
    from bayesgrasp_ros.cell import best_first

    def grasp(x: float, log_posterior: float) -> GraspCandidate:
        return GraspCandidate(yaw=0.1 * x, log_posterior=log_posterior, score=log_posterior)

    the_map, sample, other = grasp(1.0, -2.0), grasp(2.0, -1.5), grasp(3.0, -3.0)
    answer = RequestGrasp.Response(success=True, best=the_map, candidates=[sample, the_map, other])
    assert [c.yaw for c in best_first(answer)] == [the_map.yaw, sample.yaw, other.yaw]
    ranked = RequestGrasp.Response(success=True, best=sample, candidates=[sample, the_map, other])
    assert best_first(ranked) == [sample, the_map, other]  # best is first already: the order is kept
