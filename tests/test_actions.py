"""The ros2_control actions between real processes: sim_node's FollowJointTrajectory and GripperCommand servers
(feedback, cancel mid-motion with the arm stopped, a goal rejected for a joint-limit violation or wrong joints, a
preempting goal) and planner_node's ExecuteGrasp action over them (feedback phases, cancel mid-approach)."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

from action_msgs.msg import GoalStatus  # noqa: E402
from builtin_interfaces.msg import Duration  # noqa: E402
from control_msgs.action import FollowJointTrajectory, GripperCommand  # noqa: E402
from bayesgrasp_ros.controller_clients import RaceFreeActionClient as ActionClient  # noqa: E402  (no lost responses)
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from bayesgrasp_interfaces.action import ExecuteGrasp  # noqa: E402
from bayesgrasp_ros.conversions import ScoredGrasp, scored_grasp_to_msg  # noqa: E402
from helpers.nodes import NodeProcess, Probe, wait_until  # noqa: E402

ARM = [f"panda_joint{i}" for i in range(1, 8)]
Q_READY = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
WAIT_S = 60.0
MOVED_RAD = 0.01
"""a joint this far (radians) from Q_READY: the arm has moved"""
SIM_ARGS = ["-p", "camera_rate_hz:=1.0", "-p", "width:=160", "-p", "height:=120", "-p", "fx:=135.0", "-p",
            "fy:=135.0", "-p", "cx:=80.0", "-p", "cy:=60.0", "-p", "noise:=false", "-p", "feedback_period_s:=0.02"]


class ActionProbe(Probe):
    def __init__(self) -> None:
        super().__init__("action_probe")
        self.arm = ActionClient(self.node, FollowJointTrajectory, "/panda_arm_controller/follow_joint_trajectory")
        self.hand = ActionClient(self.node, GripperCommand, "/panda_hand_controller/gripper_cmd")
        self.grasp = ActionClient(self.node, ExecuteGrasp, "/bayesgrasp/execute_grasp")
        self.record(JointState, "/joint_states")

    def q(self) -> np.ndarray:
        msg = self.latest["/joint_states"]
        pos = dict(zip(msg.name, msg.position))
        return np.array([pos[j] for j in ARM])

    def send(self, client: ActionClient, goal: object, feedback: list | None = None) -> object:
        """The goal handle (accepted or not)."""
        assert client.wait_for_server(timeout_sec=WAIT_S)
        event = threading.Event()
        future = client.send_goal_async(goal, feedback_callback=None if feedback is None else feedback.append)
        future.add_done_callback(lambda _: event.set())
        assert event.wait(WAIT_S)
        return future.result()

    def result(self, handle: object, timeout_s: float = WAIT_S) -> object:
        event = threading.Event()
        future = handle.get_result_async()
        future.add_done_callback(lambda _: event.set())
        assert event.wait(timeout_s)
        return future.result()


def _trajectory(points: list[tuple[float, np.ndarray]], names: list[str] = ARM) -> JointTrajectory:
    return JointTrajectory(joint_names=names, points=[JointTrajectoryPoint(
        positions=[float(v) for v in q], time_from_start=Duration(sec=int(t), nanosec=int((t % 1) * 1e9)))
        for t, q in points])


def _goal(points: list[tuple[float, np.ndarray]], names: list[str] = ARM) -> FollowJointTrajectory.Goal:
    return FollowJointTrajectory.Goal(trajectory=_trajectory(points, names))


def _at(q1: float) -> np.ndarray:
    q = Q_READY.copy()
    q[0] = q1
    return q


@pytest.fixture(scope="module")
def sim() -> Iterator[NodeProcess]:
    proc = NodeProcess("sim_bridge", "sim_node", ros_args=SIM_ARGS)
    try:
        yield proc
    finally:
        proc.stop()


@pytest.fixture
def probe(sim: NodeProcess) -> Iterator[ActionProbe]:
    p = ActionProbe()
    try:
        assert wait_until(lambda: "/joint_states" in p.latest, WAIT_S), sim.output()[-3000:]
        yield p
    finally:
        p.close()


def _home(probe: ActionProbe) -> None:
    handle = probe.send(probe.arm, _goal([(2.0, Q_READY)]))
    assert handle.accepted
    assert probe.result(handle).status == GoalStatus.STATUS_SUCCEEDED


def test_round_trip_with_feedback_and_cancel_mid_motion(probe: ActionProbe, sim: NodeProcess) -> None:
    _home(probe)
    feedback: list = []
    handle = probe.send(probe.arm, _goal([(250.0, _at(1.5))]), feedback)  # long in sim time: seconds of wall time
    assert handle.accepted
    assert wait_until(lambda: len(feedback) >= 3, WAIT_S), sim.output()[-3000:]
    fb = feedback[-1].feedback
    assert list(fb.joint_names) == ARM and len(fb.desired.positions) == 7 and len(fb.actual.positions) == 7
    np.testing.assert_allclose(np.array(fb.error.positions), np.array(fb.desired.positions)
                               - np.array(fb.actual.positions), atol=1e-9)
    assert 0.0 < fb.desired.positions[0] < 1.5
    event = threading.Event()
    handle.cancel_goal_async().add_done_callback(lambda _: event.set())
    assert event.wait(WAIT_S)
    answer = probe.result(handle)
    assert answer.status == GoalStatus.STATUS_CANCELED
    assert answer.result.error_code == FollowJointTrajectory.Result.SUCCESSFUL
    time.sleep(0.5)
    q_stop = probe.q()
    time.sleep(1.0)
    np.testing.assert_allclose(probe.q(), q_stop, atol=1e-4)  # the arm holds where it was stopped
    assert 0.0 < q_stop[0] < 1.5  # mid-motion


def test_goals_rejected_for_joint_limits_and_wrong_joints(probe: ActionProbe, sim: NodeProcess) -> None:
    assert not probe.send(probe.arm, _goal([(2.0, _at(3.5))])).accepted  # panda_joint1 is limited to +-2.8973
    assert sim.wait_for_output("outside the joint limits", 10.0)
    wrong = [*ARM[:6], "elbow_joint"]
    assert not probe.send(probe.arm, _goal([(2.0, Q_READY)], wrong)).accepted
    assert sim.wait_for_output("are not the controller's", 10.0)
    assert not probe.send(probe.arm, FollowJointTrajectory.Goal(trajectory=JointTrajectory(joint_names=ARM))).accepted
    bad_width = GripperCommand.Goal()
    bad_width.command.position = 0.5  # half a metre per finger
    assert not probe.send(probe.hand, bad_width).accepted
    _home(probe)  # the server still works


def test_a_new_goal_preempts_the_running_one(probe: ActionProbe) -> None:
    _home(probe)
    feedback: list = []
    first = probe.send(probe.arm, _goal([(250.0, _at(1.5))]), feedback)
    assert first.accepted and wait_until(lambda: len(feedback) >= 2, WAIT_S)
    second = probe.send(probe.arm, _goal([(3.0, _at(-0.3))]))
    assert second.accepted
    old = probe.result(first)
    assert old.status == GoalStatus.STATUS_ABORTED
    assert old.result.error_code == FollowJointTrajectory.Result.INVALID_GOAL
    assert "new incoming action" in old.result.error_string
    new = probe.result(second)
    assert new.status == GoalStatus.STATUS_SUCCEEDED and new.result.error_code == 0
    assert wait_until(lambda: abs(probe.q()[0] + 0.3) < 0.02, 10.0)


def test_gripper_command_reaches_its_position(probe: ActionProbe) -> None:
    for position in (0.01, 0.04):
        goal = GripperCommand.Goal()
        goal.command.position, goal.command.max_effort = position, 20.0
        answer = probe.result(probe.send(probe.hand, goal))
        assert answer.status == GoalStatus.STATUS_SUCCEEDED and answer.result.reached_goal
        assert answer.result.position == pytest.approx(position, abs=0.004)


def test_execute_grasp_action_feedback_and_cancel_mid_approach(probe: ActionProbe, sim: NodeProcess) -> None:
    _home(probe)
    planner = NodeProcess("bayesgrasp_ros", "planner_node", ros_args=["-p", "dynamics_scale:=0.01"])
    try:
        cand = scored_grasp_to_msg(ScoredGrasp((0.15, 0.15, 0.08), 0.4, 0.08, 0.0, 0.0, 0.0),
                                   Header(frame_id="workspace"))
        feedback: list = []
        handle = probe.send(probe.grasp, ExecuteGrasp.Goal(candidates=[cand], execute=True), feedback)
        assert handle.accepted
        phases = lambda: [f.feedback.phase for f in feedback]  # noqa: E731
        approach_motion = lambda: any(  # noqa: E731
            f.feedback.phase == ExecuteGrasp.Feedback.PHASE_APPROACH and "tracking error" in f.feedback.status
            for f in feedback)
        # cancel once the arm is visibly on its way (the first tracking-error feedback may come before it has moved)
        moved = lambda: np.abs(probe.q() - Q_READY).max() > 2 * MOVED_RAD  # noqa: E731
        assert wait_until(lambda: approach_motion() and moved(), 120.0), planner.output()[-3000:]
        assert ExecuteGrasp.Feedback.PHASE_PLANNING in phases()
        assert all(f.feedback.candidate in (-1, 0) for f in feedback)
        event = threading.Event()
        handle.cancel_goal_async().add_done_callback(lambda _: event.set())
        assert event.wait(WAIT_S)
        answer = probe.result(handle)
        assert answer.status == GoalStatus.STATUS_CANCELED, answer.result.message
        assert not answer.result.success and "canceled" in answer.result.message
        assert answer.result.chosen == 0 and len(answer.result.approach.points) > 2
        time.sleep(0.5)
        q_stop = probe.q()
        time.sleep(1.0)
        np.testing.assert_allclose(probe.q(), q_stop, atol=1e-4)  # stopped, and not sent home
        assert np.abs(q_stop - Q_READY).max() > MOVED_RAD
        assert ExecuteGrasp.Feedback.PHASE_CLOSE not in phases()
    finally:
        planner.stop()
