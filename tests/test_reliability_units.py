"""The ROS-light pieces behind issue 12's fixes, in process: request bounds, candidate ranking without duplicates and
with the MAP as ``best``, parameters typed as users type them, cloud checks, and the sliced trajectory execution
matching the simulator's own tracking."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytestmark = pytest.mark.ros

from bayesgrasp_core.posterior import PlanResult  # noqa: E402
from bayesgrasp_core.candidates import ranked_rows  # noqa: E402
from bayesgrasp_ros.params import ParameterError, coerce  # noqa: E402
from bayesgrasp_ros.request_limits import RequestLimits, check_request  # noqa: E402


def _h(x: float, yaw: float) -> list[float]:
    return [x, 0.1, 0.05, math.cos(yaw), math.sin(yaw)]


def _result(samples: list[list[float]], lps: list[float]) -> PlanResult:
    s = np.array(samples)
    return PlanResult(h_map=np.array(_h(0.1, 0.2)), log_posterior_map=5.0, log_ratio_map=1.0, log_prior_map=4.0,
                      samples=s, sample_log_posterior=np.array(lps), sample_log_ratio=np.zeros(len(s)),
                      prior_samples=np.zeros((0, 5)), prior_log_posterior=np.zeros(0), prior_log_ratio=np.zeros(0),
                      num_object_points=2048, timings_ms={}, acceptance_rate=1.0)


def test_best_is_the_map_and_duplicates_are_dropped():
    # a sample equal to the MAP (the ascent started there), one scoring above it, two equal samples
    result = _result([_h(0.1, 0.2), _h(0.2, 1.0), _h(0.15, -1.0), _h(0.15, -1.0 + 1e-5)], [5.0, 7.0, 3.0, 3.0])
    best, rows = ranked_rows(result, 10)
    assert best.log_posterior == 5.0 and best.h[0] == pytest.approx(0.1)
    assert [r.log_posterior for r in rows] == [7.0, 5.0, 3.0]  # ranked, unique, the MAP among them
    _, rows = ranked_rows(result, 1)
    assert rows == [best]  # the MAP is always listed


def test_request_bounds():
    limits = RequestLimits(max_num_samples=100, max_candidates_limit=5, max_timeout_s=10.0)
    assert check_request(100, 5, 10, 0, limits) is None
    assert "max_num_samples" in check_request(2**32 - 1, 0, 0, 0, limits)
    assert "max_candidates_limit" in check_request(0, 6, 0, 0, limits)
    assert "negative" in check_request(0, 0, -1, 0, limits)
    assert "malformed" in check_request(0, 0, 0, 2**32 - 1, limits)
    assert "max_timeout_s" in check_request(0, 0, 2**31 - 1, 0, limits)


def test_parameters_accept_integers_for_floats():
    assert coerce("fx", 605, 540.0) == 605.0 and isinstance(coerce("fx", 605, 540.0), float)
    assert coerce("pose", [0, 0, 1, 0, 0, 0, 1], [0.0]) == [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    assert coerce("n", 3.0, 5) == 3
    for name, value, default in (("fx", "abc", 540.0), ("n", 2.5, 5), ("flag", 1, True)):
        with pytest.raises(ParameterError, match=name):
            coerce(name, value, default)


def test_cloud_checks():
    from sensor_msgs.msg import PointCloud2, PointField
    from std_msgs.msg import Header

    from bayesgrasp_ros.conversions import cloud_msg_to_points, points_to_cloud_msg
    from bayesgrasp_ros.planner_inputs import PlannerLimits, check_cloud

    good = points_to_cloud_msg(np.ones((4, 3)), Header(frame_id="workspace"))
    assert cloud_msg_to_points(good).shape == (4, 3)
    short = points_to_cloud_msg(np.ones((4, 3)), Header())
    short.data = bytes(short.data)[:-1]
    no_xyz = PointCloud2(width=1, height=1, point_step=4, fields=[PointField(name="a", datatype=PointField.FLOAT32)],
                         data=bytes(4))
    for bad in (short, no_xyz):
        with pytest.raises(ValueError):
            cloud_msg_to_points(bad)
    with pytest.raises(ValueError, match="max_cloud_points"):
        check_cloud(np.zeros((10, 3)), "workspace", PlannerLimits(max_cloud_points=5))
    with pytest.raises(ValueError, match="workspace frame"):
        check_cloud(np.zeros((1, 3)), "camera", PlannerLimits())


def test_sliced_trajectory_matches_the_arm_and_bounds_the_duration():
    from sim_bridge.sim.cell import CellConfig, SimCell
    from sim_bridge.trajectory_runner import TrajectoryLimits, TrajectoryRunner

    q0 = np.array([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])
    goal = q0 + np.array([0.3, -0.2, 0.1, 0.2, 0.0, 0.1, 0.0])
    times = np.array([0.0, 1.0, 2.0])
    pos = np.stack([q0, 0.5 * (q0 + goal), goal])
    vel = np.stack([np.zeros(7), (goal - q0) / 2.0, np.zeros(7)])
    finals = []
    for sliced in (False, True):
        cell = SimCell(CellConfig(), seed=0)
        cell.new_scene(seed=0)
        if sliced:
            runner = TrajectoryRunner(cell, TrajectoryLimits(max_duration_s=10.0, chunk_s=0.2), lambda _: None)
            with pytest.raises(ValueError, match="max_trajectory_duration_s"):
                runner.start(np.array([0.0, 11.0]), np.stack([q0, goal]), None)
            runner.start(times, pos, vel)
            steps, report = 0, None
            while report is None:
                report = runner.step()
                steps += 1
            assert steps == 10 and not runner.active
        else:
            cell.execute_arm(times, pos, vel)
        finals.append(cell.arm.arm_positions())
        cell.close()
    assert np.abs(finals[0] - goal).max() < 0.01
    assert np.abs(finals[1] - finals[0]).max() < 2e-3


def test_a_signal_raced_into_spin_is_a_clean_stop():
    """rclpy raises RCLError (a RuntimeError) from spin_once when a signal shut the context down between the loop's
    check and the spin's timer (seen in CI from record_bag): that is a stop, not a crash; the same error with the
    context alive is re-raised."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from bayesgrasp_ros.node_main import signal_stops, stopped_by_signal

    assert stopped_by_signal(KeyboardInterrupt()) and stopped_by_signal(ExternalShutdownException())
    rclpy.init()
    try:
        assert not stopped_by_signal(RuntimeError("context valid: a real error"))
        with pytest.raises(RuntimeError):
            with signal_stops():
                raise RuntimeError("a real error")
    finally:
        rclpy.try_shutdown()
    assert stopped_by_signal(RuntimeError("failed to create timer: the given context is not valid"))
    with signal_stops():
        raise RuntimeError("failed to create timer: the given context is not valid")
