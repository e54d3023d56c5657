"""planner_node between processes (trajectories within the joint and Ruckig limits, ending at the IK solution,
unreachable candidates refused with the reason) and one clutter-removal round of the whole cell over ROS."""

from __future__ import annotations

import json
import math
import os
import subprocess
import threading
from collections.abc import Iterator

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from bayesgrasp_core.planning import (  # noqa: E402
    PANDA_MAX_ACCELERATION,
    PANDA_MAX_VELOCITY,
    PANDA_READY_Q,
    PlanningConfig,
    forward_kinematics,
    load_panda,
    top_down_grasp_pose,
)
from bayesgrasp_interfaces.srv import ExecuteGrasp  # noqa: E402
from bayesgrasp_ros.conversions import ScoredGrasp, scored_grasp_to_msg  # noqa: E402

ENV = dict(os.environ, PYTHONUNBUFFERED="1")


def _seconds(d) -> float:  # noqa: ANN001
    return d.sec + d.nanosec * 1e-9


@pytest.fixture
def planner() -> Iterator[tuple[Node, object]]:
    proc = subprocess.Popen(["ros2", "run", "bayesgrasp_ros", "planner_node"], env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = Node("planner_probe", context=context)
    pub = node.create_publisher(JointState, "/joint_states", 10)
    names = [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint1", "panda_finger_joint2"]
    node.create_timer(0.05, lambda: pub.publish(JointState(header=Header(stamp=node.get_clock().now().to_msg()),
                                                           name=names, position=[*PANDA_READY_Q, 0.04, 0.04])))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    client = node.create_client(ExecuteGrasp, "/bayesgrasp/execute_grasp")
    try:
        assert client.wait_for_service(timeout_sec=60)
        yield node, client
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
        proc.terminate()
        try:
            proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:  # the stop on a signal is tested per executable in the reliability corpus
            proc.kill()  # (test_item7_...): here only no orphan may be left; seen once in CI (2026-12-16), not since
            proc.communicate(timeout=20)


def _call(client, candidates: list) -> ExecuteGrasp.Response:  # noqa: ANN001
    event = threading.Event()
    future = client.call_async(ExecuteGrasp.Request(candidates=candidates, execute=False))
    future.add_done_callback(lambda _: event.set())
    assert event.wait(60)
    return future.result()


def _candidate(x_S: tuple[float, float, float], yaw: float):  # noqa: ANN202
    return scored_grasp_to_msg(ScoredGrasp(x_S, yaw, 0.08, 0.0, 0.0, 0.0), Header(frame_id="workspace"))


def test_trajectories_respect_limits_and_end_at_the_ik_solution(planner) -> None:  # noqa: ANN001
    _, client = planner
    far = _candidate((2.0, 2.0, 0.1), 0.0)  # 2 m away: no IK
    good = _candidate((0.15, 0.15, 0.08), 0.4)
    resp = _call(client, [far, good])
    assert resp.success and resp.chosen == 1, resp.message
    assert "candidate 0: IK failed" in resp.message
    cfg = PlanningConfig()
    kin = load_panda()
    lo, hi = kin.q_min, kin.q_max
    vmax = cfg.dynamics_scale * np.array(PANDA_MAX_VELOCITY)
    amax = cfg.dynamics_scale * np.array(PANDA_MAX_ACCELERATION)
    for traj in (resp.approach, resp.lift):
        t = np.array([_seconds(p.time_from_start) for p in traj.points])
        q = np.array([p.positions for p in traj.points])
        dq = np.array([p.velocities for p in traj.points])
        assert np.all(np.diff(t) > 0)
        assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
        assert np.all(np.abs(dq) <= vmax * (1 + 1e-6))
        acc = np.diff(dq, axis=0) / np.diff(t)[:, None]
        assert np.all(np.abs(acc) <= amax * 1.05)
        assert np.abs(dq[-1]).max() < 1e-6  # at rest at the end
    # the approach ends at the grasp: FK of its last point is the top-down pose (workspace origin at (0.35, -0.15, -0.05))
    T = forward_kinematics(np.array(resp.approach.points[-1].positions))
    target = top_down_grasp_pose([0.35 + 0.15, -0.15 + 0.15, -0.05 + 0.08], 0.4)
    assert np.linalg.norm(T[:3, 3] - target[:3, 3]) < 1e-3
    assert math.acos(np.clip((np.trace(T[:3, :3].T @ target[:3, :3]) - 1) / 2, -1, 1)) < 1e-2
    lift_T = forward_kinematics(np.array(resp.lift.points[-1].positions))
    assert lift_T[2, 3] == pytest.approx(target[2, 3] + cfg.lift_m, abs=1e-3)  # 10 cm straight up
    none = _call(client, [far])
    assert not none.success and none.chosen == -1 and "no candidate is reachable" in none.message


def test_one_cell_round_over_ros(tmp_path) -> None:  # noqa: ANN001
    out = subprocess.run(["ros2", "run", "bayesgrasp_ros", "cell", "--rounds", "1", "--seed", "1", "--summary",
                          str(tmp_path / "summary.json")], env=ENV, cwd=tmp_path, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["completed"] and summary["rounds_requested"] == 1 and summary["first_seed"] == 1
    assert summary["num_samples"] == 320 and summary["max_candidates"] == 20  # posterior samples, not prior ones
    assert 0 <= summary["successes"] <= summary["grasps"] and summary["success_rate_ci95"][0] <= summary["success_rate"]
    assert summary["abort_on_contact"] and 0 <= summary["approach_failures"] <= summary["grasps"] - summary["successes"]
    lines = out.stdout.splitlines()
    assert lines[0].startswith("round seed 1:")
    assert any(line.strip().startswith("grasp 1:") for line in lines)
    assert any("round end:" in line for line in lines)
    assert lines[-1].startswith("cell: 1 rounds, success rate")
    assert (tmp_path / "cell_logs" / "infer_node.log").exists()
