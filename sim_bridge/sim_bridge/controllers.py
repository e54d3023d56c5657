"""The simulated cell's ros2_control face: the actions a ``joint_trajectory_controller`` and a
``gripper_action_controller`` serve, over :class:`sim_bridge.trajectory_runner.TrajectoryRunner` and the SimCell.

* :class:`ArmActionServer`: ``control_msgs/action/FollowJointTrajectory`` on ``<arm_controller>/follow_joint_trajectory``.
  A goal is rejected (logged with the reason) when its joints are not the arm's seven (any order; no partial goals,
  JTC's default), it carries a ``multi_dof_trajectory``, or the trajectory is empty, too long, non-monotonic,
  non-finite or outside the joint limits. An accepted goal preempts the running one (which ends ABORTED with
  ``INVALID_GOAL`` and "Current goal cancelled due to new incoming action.", JTC's words; JTC reports it as canceled,
  which an rclpy server cannot do without a cancel request); a trajectory on the topic or a new scene also ends it.
  Feedback (``desired``, ``actual``, ``error`` positions and velocities) every ``feedback_period_s`` of wall time.
  Cancel: the arm holds where it is, the result is CANCELED with ``SUCCESSFUL``. At the end each joint must be within
  its goal tolerance (the goal's ``goal_tolerance``, else ``goal_tolerance_rad``; -1 erases it) or the goal aborts
  with ``GOAL_TOLERANCE_VIOLATED``; during the motion, with a path tolerance set (the goal's or
  ``path_tolerance_rad``; 0 = unchecked as in JTC), a larger tracking error aborts with ``PATH_TOLERANCE_VIOLATED``
  and the arm holds.
* :class:`GripperActionServer`: ``control_msgs/action/GripperCommand`` on ``gripper_action``. ``command.position`` is
  one finger's joint position (half the opening, metres, as the Panda hand's ``panda_finger_joint1`` and
  franka_gripper take it); a non-finite or out-of-range position, or a negative or non-finite ``max_effort``, is
  rejected. The sim does not model effort (``effort`` is 0). Closing on an object stalls: the goal succeeds with
  ``stalled`` when ``allow_stalling`` (gripper_action_controller's parameter), else aborts.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from control_msgs.action import FollowJointTrajectory, GripperCommand
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectoryPoint

from sim_bridge.conversions import trajectory_to_arrays

__all__ = ["ControllerConfig", "ArmActionServer", "GripperActionServer", "PREEMPTED_MESSAGE"]

PREEMPTED_MESSAGE = "Current goal cancelled due to new incoming action."
_Result = FollowJointTrajectory.Result


@dataclass(frozen=True)
class ControllerConfig:
    """sim_node's controller parameters (names in ``config/sim_node.yaml``)."""

    arm_action: str = "/panda_arm_controller/follow_joint_trajectory"
    gripper_action: str = "/panda_hand_controller/gripper_cmd"
    goal_tolerance_rad: float = 0.02
    """Default per-joint goal tolerance (a goal's positive ``goal_tolerance`` entries override it)."""
    path_tolerance_rad: float = 0.0
    """Default per-joint path tolerance; 0: not checked (JTC's default)."""
    feedback_period_s: float = 0.05
    """Wall time between two feedback messages of the running goal."""
    gripper_tolerance_m: float = 0.004
    """A finger within this of its commanded position has reached it."""
    gripper_allow_stalling: bool = True


def _tolerances(entries: list, joint_names: list[str], default: float) -> np.ndarray:
    """Per-joint position tolerances (J,) in joint_names' order; inf where unchecked (0 default or -1 erased)."""
    tol = np.full(len(joint_names), default if default > 0.0 else math.inf)
    for e in entries:
        if e.name in joint_names and math.isfinite(e.position):
            if e.position > 0.0:
                tol[joint_names.index(e.name)] = e.position
            elif e.position < 0.0:
                tol[joint_names.index(e.name)] = math.inf
    return tol


def _point(q: np.ndarray, qd: np.ndarray | None, t_s: float | None = None) -> JointTrajectoryPoint:
    p = JointTrajectoryPoint(positions=[float(v) for v in q], velocities=[] if qd is None else [float(v) for v in qd])
    if t_s is not None:
        p.time_from_start.sec, p.time_from_start.nanosec = int(t_s), int(round((t_s - int(t_s)) * 1e9)) % 1_000_000_000
    return p


class _ActiveGoal:
    def __init__(self, handle: object, generation: int, goal_tol: np.ndarray, path_tol: np.ndarray) -> None:
        self.handle, self.generation, self.goal_tol, self.path_tol = handle, generation, goal_tol, path_tol
        self.done = Future()
        self.last_feedback = 0.0


class ArmActionServer:
    """FollowJointTrajectory over the runner (see the module docstring); :meth:`step` replaces ``runner.step``."""

    def __init__(self, node: Node, runner: object, joint_names: list[str], config: ControllerConfig) -> None:
        self.node, self.runner, self.joints, self.config = node, runner, list(joint_names), config
        self.log = node.get_logger()
        self._active: _ActiveGoal | None = None
        self._pending: dict[bytes, tuple] = {}
        self.server = ActionServer(node, FollowJointTrajectory, config.arm_action, self._execute,
                                   goal_callback=self._on_goal, cancel_callback=self._on_cancel,
                                   handle_accepted_callback=self._on_accepted)

    def _on_goal(self, goal: FollowJointTrajectory.Goal) -> GoalResponse:
        try:
            if goal.multi_dof_trajectory.points or goal.multi_dof_trajectory.joint_names:
                raise ValueError("multi_dof_trajectory is not supported (the arm has only revolute joints)")
            names = list(goal.trajectory.joint_names)
            if sorted(names) != sorted(self.joints):
                raise ValueError(f"joints {names} are not the controller's {self.joints}")
            self.runner.check_size(len(goal.trajectory.points))
            arrays = trajectory_to_arrays(goal.trajectory, self.joints)
            self.runner.validate(*arrays)
        except ValueError as err:
            self.log.error(f"follow_joint_trajectory goal rejected: {err}")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle: object) -> CancelResponse:
        return CancelResponse.ACCEPT

    def _on_accepted(self, goal_handle: object) -> None:
        goal_handle.execute()

    async def _execute(self, goal_handle: object) -> FollowJointTrajectory.Result:
        goal = goal_handle.request
        try:  # validated on arrival; the arm may have moved since (a start at t = 0 away from it)
            self.runner.start(*trajectory_to_arrays(goal.trajectory, self.joints))
        except ValueError as err:
            goal_handle.abort()
            return _Result(error_code=_Result.INVALID_GOAL, error_string=str(err))
        self._finish(_Result(error_code=_Result.INVALID_GOAL, error_string=PREEMPTED_MESSAGE), "abort")
        active = _ActiveGoal(goal_handle, self.runner.generation,
                             _tolerances(goal.goal_tolerance, self.joints, self.config.goal_tolerance_rad),
                             _tolerances(goal.path_tolerance, self.joints, self.config.path_tolerance_rad))
        self._active = active
        outcome, result = await active.done
        getattr(goal_handle, {"succeed": "succeed", "abort": "abort", "canceled": "canceled"}[outcome])()
        return result

    def _finish(self, result: FollowJointTrajectory.Result, outcome: str) -> None:
        """End the active goal (if any) with outcome 'succeed' | 'abort' | 'canceled'."""
        active, self._active = self._active, None
        if active is not None and not active.done.done():
            if outcome != "succeed":
                self.log.info(f"follow_joint_trajectory goal {outcome}: {result.error_string}")
            active.done.set_result((outcome, result))

    def step(self) -> object | None:
        """runner.step(), then the active goal's cancel, preemption, tolerance checks, feedback and result."""
        active = self._active
        if active is not None and active.handle.is_cancel_requested:
            self.runner.cancel("follow_joint_trajectory goal canceled")
            self._finish(_Result(error_code=_Result.SUCCESSFUL, error_string="canceled: holding position"),
                         "canceled")
            return None
        if active is not None and active.generation != self.runner.generation:
            self._finish(_Result(error_code=_Result.INVALID_GOAL, error_string=PREEMPTED_MESSAGE), "abort")
            active = None
        try:
            report = self.runner.step()
        except ValueError as err:
            if active is not None:
                self._finish(_Result(error_code=_Result.PATH_TOLERANCE_VIOLATED, error_string=str(err)), "abort")
            raise
        if active is None or self.runner.last_report is None:
            return report
        if report is not None:  # the trajectory ended: goal tolerances on the settled state
            err = np.abs(np.asarray(report.final_error_per_joint_rad))
            self._check(err, active.goal_tol, _Result.GOAL_TOLERANCE_VIOLATED, "goal")
            if self._active is active:
                self._finish(_Result(error_code=_Result.SUCCESSFUL, error_string=""), "succeed")
            return report
        self._check(np.asarray(self.runner.last_report.max_error_per_joint_rad), active.path_tol,
                    _Result.PATH_TOLERANCE_VIOLATED, "path")
        if self._active is active and time.monotonic() - active.last_feedback >= self.config.feedback_period_s:
            active.last_feedback = time.monotonic()
            self._feedback(active)
        return None

    def _check(self, error_rad: np.ndarray, tol_rad: np.ndarray, code: int, what: str) -> None:
        bad = np.flatnonzero(error_rad > tol_rad)
        if bad.size:
            j = int(bad[0])
            self.runner.cancel(f"{what} tolerance violated")
            self._finish(_Result(error_code=code, error_string=(
                f"{self.joints[j]} is {error_rad[j]:.4f} rad off ({what} tolerance {tol_rad[j]:.4f} rad)")), "abort")

    def _feedback(self, active: _ActiveGoal) -> None:
        desired = self.runner.desired()
        if desired is None:
            return
        t_s, q_ref, qd_ref = desired
        q, dq, names = self.runner.cell.joint_state()
        q_arm = np.array([q[names.index(j)] for j in self.joints])
        dq_arm = np.array([dq[names.index(j)] for j in self.joints])
        err_qd = None if qd_ref is None else qd_ref - dq_arm
        active.handle.publish_feedback(FollowJointTrajectory.Feedback(
            header=Header(stamp=self.node.get_clock().now().to_msg()), joint_names=self.joints,
            desired=_point(q_ref, qd_ref, t_s), actual=_point(q_arm, dq_arm, t_s),
            error=_point(q_ref - q_arm, err_qd, t_s)))


class GripperActionServer:
    """GripperCommand over SimCell.command_gripper (see the module docstring)."""

    def __init__(self, node: Node, cell: object, config: ControllerConfig,
                 on_done: Callable[[], None] = lambda: None) -> None:
        self.node, self.cell, self.config, self.on_done = node, cell, config, on_done
        self.log = node.get_logger()
        self.server = ActionServer(node, GripperCommand, config.gripper_action, self._execute,
                                   goal_callback=self._on_goal, cancel_callback=lambda _: CancelResponse.REJECT)

    @property
    def max_position_m(self) -> float:
        return 0.5 * self.cell.config.arm.gripper_max_width_m

    def _on_goal(self, goal: GripperCommand.Goal) -> GoalResponse:
        p, effort = goal.command.position, goal.command.max_effort
        if not (math.isfinite(p) and 0.0 <= p <= self.max_position_m):
            self.log.error(f"gripper_cmd goal rejected: position {p} m is not in [0, {self.max_position_m}] "
                           "(one finger's position, half the opening)")
            return GoalResponse.REJECT
        if not (math.isfinite(effort) and effort >= 0.0):
            self.log.error(f"gripper_cmd goal rejected: max_effort {effort} N must be finite and >= 0")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _execute(self, goal_handle: object) -> GripperCommand.Result:
        target = goal_handle.request.command.position
        self.cell.command_gripper(2.0 * target)  # the sim gives the fingers their close time
        position = 0.5 * self.cell.arm.gripper_width()
        reached = abs(position - target) <= self.config.gripper_tolerance_m
        stalled = not reached and position > target  # blocked by what the fingers hold
        result = GripperCommand.Result(position=position, effort=0.0, stalled=stalled, reached_goal=reached)
        if reached or (stalled and self.config.gripper_allow_stalling):
            goal_handle.succeed()
        else:
            self.log.warn(f"gripper_cmd aborted: at {position:.4f} m, commanded {target:.4f} m")
            goal_handle.abort()
        self.on_done()
        return result
