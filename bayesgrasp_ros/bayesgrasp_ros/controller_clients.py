"""How planner_node moves the arm and the hand: ros2_control's actions (the default) or the bare trajectory topics.

* :class:`ActionArm`: ``control_msgs/action/FollowJointTrajectory`` on ``<arm_controller>/follow_joint_trajectory``
  (what a ``joint_trajectory_controller`` serves). The outcome names what happened: the goal rejected (the
  controller's log says why: wrong joints, a bad trajectory), aborted with ``PATH_TOLERANCE_VIOLATED`` /
  ``GOAL_TOLERANCE_VIOLATED`` / ``INVALID_GOAL`` and the controller's ``error_string``, no server, no result within
  the motion timeout (the goal is then canceled). Stopping = canceling the goal: the controller holds position.
* :class:`ActionGripper`: ``control_msgs/action/GripperCommand`` on ``gripper_action`` with ``command.position`` =
  ``gripper_position_scale`` x the opening (0.5: one Panda finger's joint position, as gripper_action_controller on
  ``panda_finger_joint1`` and franka_gripper take it). A stalled close (fingers on an object) is a success.
* :class:`TopicArm` / :class:`TopicGripper`: trajectory_msgs/JointTrajectory on the controllers' topics, the outcome
  inferred from ``/joint_states`` (reached within tolerance, or stopped short: no motion for ``stall_s``).

Every wait is bounded and polls ``should_cancel`` (the ExecuteGrasp action's cancel) every ``poll_s``.

:class:`RaceFreeActionClient` is rclpy's ActionClient without its lost-response race: rclpy (7.1, Jazzy) registers a
request's future only after sending the request, so a response that another executor thread takes in between is
dropped ("Ignoring unexpected goal response"): the goal runs on the controller while the client waits in vain and
cannot cancel it. Measured with the fuzzer (tests/test_fuzz_nodes.py, a client sending from outside its executor's
thread, 2 busy cores): 3 of 200 ExecuteGrasp goals lost their response (0 of 200 FollowJointTrajectory and
GripperCommand goals). Here sending and registering hold a lock, and the response handling waits for it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from action_msgs.msg import GoalStatus
from builtin_interfaces.msg import Duration
from control_msgs.action import FollowJointTrajectory, GripperCommand
from rclpy.action import ActionClient
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from bayesgrasp_ros.qos import COMMANDS

__all__ = ["ControllerConfig", "Outcome", "ActionArm", "ActionGripper", "TopicArm", "TopicGripper", "error_code_name",
           "RaceFreeActionClient"]

_NS_PER_S = 1_000_000_000
_STATUS = {GoalStatus.STATUS_SUCCEEDED: "SUCCEEDED", GoalStatus.STATUS_ABORTED: "ABORTED",
           GoalStatus.STATUS_CANCELED: "CANCELED", GoalStatus.STATUS_UNKNOWN: "UNKNOWN"}
Cancel = Callable[[], bool]
Progress = Callable[[str], None]


@dataclass(frozen=True)
class ControllerConfig:
    """planner_node's controller parameters (``config/planner_node.yaml``)."""

    interface: str = "action"
    """``action`` (FollowJointTrajectory + GripperCommand) or ``topic`` (JointTrajectory topics)."""
    arm_controller: str = "/panda_arm_controller"
    gripper_action: str = "/panda_hand_controller/gripper_cmd"
    gripper_position_scale: float = 0.5
    gripper_max_effort_n: float = 20.0
    server_timeout_s: float = 10.0
    """How long to wait for an action server, and for a goal's acceptance."""
    motion_timeout_s: float = 30.0
    reach_tolerance_rad: float = 0.01
    gripper_time_s: float = 0.5
    poll_s: float = 0.05
    stall_s: float = 1.5
    """Topic interface: a motion that has not moved for this long has stopped (blocked, or finished short)."""
    stall_motion_rad: float = 1e-4


@dataclass(frozen=True)
class Outcome:
    ok: bool
    message: str
    canceled: bool = False


def error_code_name(code: int) -> str:
    """FollowJointTrajectory.Result.error_code -> its constant's name."""
    names = {getattr(FollowJointTrajectory.Result, n): n for n in ("SUCCESSFUL", "INVALID_GOAL", "INVALID_JOINTS",
             "OLD_HEADER_TIMESTAMP", "PATH_TOLERANCE_VIOLATED", "GOAL_TOLERANCE_VIOLATED")}
    return names.get(code, f"error {code}")


class RaceFreeActionClient(ActionClient):
    """ActionClient whose goal, cancel and result requests are registered before their response can be handled
    (module docstring)."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)
        self._register_lock = threading.Lock()

    def send_goal_async(self, *args: object, **kwargs: object) -> object:
        with self._register_lock:
            return super().send_goal_async(*args, **kwargs)

    def _cancel_goal_async(self, *args: object, **kwargs: object) -> object:
        with self._register_lock:
            return super()._cancel_goal_async(*args, **kwargs)

    def _get_result_async(self, *args: object, **kwargs: object) -> object:
        with self._register_lock:
            return super()._get_result_async(*args, **kwargs)

    async def execute(self, taken_data: object) -> None:
        # a response in taken_data was sent for a request whose registration is done or under way: wait for it
        with self._register_lock:
            pass
        await super().execute(taken_data)


def _wait(event: threading.Event, timeout_s: float, should_cancel: Cancel, poll_s: float) -> str:
    """'done' when event is set, 'canceled' when should_cancel() turns true first, else 'timeout'."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if event.wait(poll_s):
            return "done"
        if should_cancel():
            return "canceled"
    return "done" if event.is_set() else "timeout"


class _ActionGoal:
    """send_goal -> (accepted?) -> result, each step bounded, with cancel."""

    def __init__(self, client: ActionClient, config: ControllerConfig) -> None:
        self.client, self.config = client, config

    def run(self, goal: object, timeout_s: float, should_cancel: Cancel, feedback: Callable | None = None
            ) -> tuple[str, object | None, int]:
        """('rejected' | 'no server' | 'timeout' | 'canceled' | 'done', result or None, status)."""
        cfg = self.config
        if not self.client.wait_for_server(timeout_sec=cfg.server_timeout_s):
            return "no server", None, GoalStatus.STATUS_UNKNOWN
        sent, accepted = threading.Event(), threading.Event()
        future = self.client.send_goal_async(goal, feedback_callback=feedback)
        future.add_done_callback(lambda _: sent.set())
        if _wait(sent, cfg.server_timeout_s, lambda: False, cfg.poll_s) != "done":
            return "no server", None, GoalStatus.STATUS_UNKNOWN
        handle = future.result()
        if handle is None or not handle.accepted:
            return "rejected", None, GoalStatus.STATUS_UNKNOWN
        result_future = handle.get_result_async()
        result_future.add_done_callback(lambda _: accepted.set())
        how = _wait(accepted, timeout_s, should_cancel, cfg.poll_s)
        if how != "done":  # canceled or too slow: stop the controller (it holds position), then take its result
            handle.cancel_goal_async()
            _wait(accepted, cfg.server_timeout_s, lambda: False, cfg.poll_s)
        answer = result_future.result() if result_future.done() else None
        return how, (answer.result if answer else None), (answer.status if answer else GoalStatus.STATUS_UNKNOWN)


class ActionArm:
    """FollowJointTrajectory client (see the module docstring)."""

    def __init__(self, node: Node, config: ControllerConfig, callback_group: object) -> None:
        self.name = config.arm_controller.rstrip("/") + "/follow_joint_trajectory"
        self.config = config
        self._goal = _ActionGoal(RaceFreeActionClient(node, FollowJointTrajectory, self.name,
                                                      callback_group=callback_group),
                                 config)

    def run(self, traj: JointTrajectory, should_cancel: Cancel, progress: Progress) -> Outcome:
        total_s = _seconds(traj.points[-1].time_from_start) if traj.points else 0.0

        def on_feedback(msg: object) -> None:
            t_s = _seconds(msg.feedback.desired.time_from_start)
            err = max((abs(e) for e in msg.feedback.error.positions), default=0.0)
            progress(f"{t_s:.1f} of {total_s:.1f} s, tracking error {err:.3f} rad")

        how, result, status = self._goal.run(FollowJointTrajectory.Goal(trajectory=traj),
                                             total_s + self.config.motion_timeout_s, should_cancel, on_feedback)
        if how == "canceled":
            return Outcome(False, "canceled: the arm was stopped (goal canceled, the controller holds position)", True)
        if how in ("rejected", "no server"):
            return Outcome(False, f"{self.name}: goal {how} (see the controller's log)" if how == "rejected"
                           else f"{self.name}: no action server within {self.config.server_timeout_s} s")
        if how == "timeout":
            return Outcome(False, f"{self.name}: no result within {total_s + self.config.motion_timeout_s:.0f} s; "
                           "goal canceled")
        code = result.error_code if result is not None else -100
        if status == GoalStatus.STATUS_SUCCEEDED and code == FollowJointTrajectory.Result.SUCCESSFUL:
            return Outcome(True, "done")
        detail = f": {result.error_string}" if result is not None and result.error_string else ""
        return Outcome(False, f"{_STATUS.get(status, status)} {error_code_name(code)}{detail}")

    def stop(self) -> None:
        """Nothing to do: a canceled goal already holds the arm (run cancels on should_cancel)."""


class ActionGripper:
    """GripperCommand client (see the module docstring)."""

    def __init__(self, node: Node, config: ControllerConfig, callback_group: object) -> None:
        self.config = config
        self._goal = _ActionGoal(RaceFreeActionClient(node, GripperCommand, config.gripper_action,
                                              callback_group=callback_group), config)

    def move(self, width_m: float, should_cancel: Cancel) -> Outcome:
        goal = GripperCommand.Goal()
        goal.command.position = self.config.gripper_position_scale * width_m
        goal.command.max_effort = self.config.gripper_max_effort_n
        how, result, status = self._goal.run(goal, self.config.motion_timeout_s, should_cancel)
        if how == "canceled":
            return Outcome(False, "canceled during the gripper command", True)
        if how != "done" or result is None:
            return Outcome(False, f"{self.config.gripper_action}: {how}")
        if status == GoalStatus.STATUS_SUCCEEDED:
            return Outcome(True, "stalled (holding)" if result.stalled else "reached")
        return Outcome(False, f"gripper {_STATUS.get(status, status)} at {result.position:.4f} m")


class TopicArm:
    """JointTrajectory on a topic; the outcome from the joint state (see the module docstring)."""

    def __init__(self, node: Node, topic: str, config: ControllerConfig, state: object) -> None:
        self.pub = node.create_publisher(JointTrajectory, topic, COMMANDS)
        self.config, self.state = config, state

    def run(self, traj: JointTrajectory, should_cancel: Cancel, progress: Progress) -> Outcome:
        cfg = self.config
        goal = np.array(traj.points[-1].positions)
        self.pub.publish(traj)
        start = last_change = time.monotonic()
        last_q = None
        while time.monotonic() - start < cfg.motion_timeout_s:
            if should_cancel():
                self.stop()
                return Outcome(False, "canceled: the arm was stopped (a hold trajectory at its position)", True)
            if self.state.wait_until(lambda: np.abs(self.state.q - goal).max() < cfg.reach_tolerance_rad,
                                     cfg.poll_s * 5):
                return Outcome(True, "done")
            q = self.state.q.copy()
            if last_q is None or np.abs(q - last_q).max() > cfg.stall_motion_rad:
                last_q, last_change = q, time.monotonic()
            elif time.monotonic() - last_change > cfg.stall_s:
                break
        err = float(np.abs(self.state.q - goal).max())
        return Outcome(False, f"the arm stopped short (max error {err:.3f} rad: blocked?)")

    def stop(self) -> None:
        """A one-point trajectory at the measured configuration: the controller holds there."""
        ns = int(self.config.poll_s * _NS_PER_S)
        self.pub.publish(JointTrajectory(joint_names=list(self.state.arm_joints), points=[JointTrajectoryPoint(
            positions=[float(v) for v in self.state.q], time_from_start=Duration(sec=0, nanosec=ns))]))


class TopicGripper:
    """The finger trajectory on a topic, then gripper_time_s."""

    def __init__(self, node: Node, topic: str, config: ControllerConfig, finger_joints: list[str]) -> None:
        self.pub = node.create_publisher(JointTrajectory, topic, COMMANDS)
        self.config, self.fingers = config, list(finger_joints)

    def move(self, width_m: float, should_cancel: Cancel) -> Outcome:
        ns = int(self.config.gripper_time_s * _NS_PER_S)
        self.pub.publish(JointTrajectory(joint_names=self.fingers, points=[JointTrajectoryPoint(
            positions=[0.5 * width_m] * len(self.fingers),
            time_from_start=Duration(sec=ns // _NS_PER_S, nanosec=ns % _NS_PER_S))]))
        if _wait(threading.Event(), self.config.gripper_time_s, should_cancel, self.config.poll_s) == "canceled":
            return Outcome(False, "canceled during the gripper command", True)
        return Outcome(True, "sent")


def _seconds(d: Duration) -> float:
    return d.sec + d.nanosec / _NS_PER_S
