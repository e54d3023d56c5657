"""What planner_node does for one ExecuteGrasp (action goal or service request): plan, then optionally execute.

:class:`CandidatePlanner` plans the candidates in order (the ranked candidates of infer_node) with
:func:`bayesgrasp_core.planning.plan_grasp_motion` from the current joint state, the latest object cloud (world
frame) as obstacles; the first candidate with IK solutions and a collision-free path wins, every one skipped before
it is reported with its reason. :class:`GraspExecution` runs a whole request: refuses it beyond
``max_execute_candidates`` or while another one runs (``busy``), waits for ``/joint_states``, and with ``execute``
brings the arm to its ready pose, opens the gripper, runs the approach (pre-grasp path + straight approach), closes
the gripper, runs the lift, and goes back to its ready pose (after a failed motion too, with the gripper opened). A
cancel (``GraspJob.canceled``) stops where it is: the arm holds, the gripper stays as it is, no way home.

Nothing here knows whether the request came as an action goal or a service request: the caller passes a
:class:`GraspJob` (its cancel flag and where feedback goes) and gets an ``ExecuteGrasp.Result`` back.
Trajectories are in the arm's joints ``panda_joint1..7`` (radians, rad/s, seconds from the start).
"""
from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from builtin_interfaces.msg import Duration
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from bayesgrasp_core.frames import transform_points
from bayesgrasp_core.planning import (
    PANDA_READY_Q,
    PlanningConfig,
    Trajectory,
    plan_grasp_motion,
    plan_path,
    time_parametrize,
    top_down_grasp_pose,
)
from bayesgrasp_interfaces.action import ExecuteGrasp
from bayesgrasp_ros.controller_clients import Outcome
from bayesgrasp_ros.conversions import msg_to_scored_grasp
from bayesgrasp_ros.planner_inputs import PlannerLimits, check_candidate, check_orientation

__all__ = ["ARM_JOINTS", "FINGER_JOINTS", "trajectory_msg", "concatenate", "GraspJob", "RobotState",
           "CandidatePlanner", "GraspExecution"]

ARM_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
FINGER_JOINTS = ["panda_finger_joint1", "panda_finger_joint2"]
_NS_PER_S = 1_000_000_000
JOINT_STATE_WAIT_S = 5.0
"""How long a request waits for a first /joint_states before it is answered without one."""


def trajectory_msg(traj: Trajectory, joint_names: list[str], time_offset_s: float = 0.0) -> JointTrajectory:
    """A sampled trajectory (times (T,), q (T, J), dq (T, J)) -> JointTrajectory (times from its start)."""
    points = []
    for t, q, dq in zip(traj.times, traj.q, traj.dq):
        ns = int(round((t + time_offset_s) * _NS_PER_S))
        points.append(JointTrajectoryPoint(positions=[float(v) for v in q], velocities=[float(v) for v in dq],
                                           time_from_start=Duration(sec=ns // _NS_PER_S, nanosec=ns % _NS_PER_S)))
    return JointTrajectory(joint_names=list(joint_names), points=points)


def concatenate(a: Trajectory, b: Trajectory) -> Trajectory:
    """b after a (b's first sample, equal to a's last, dropped)."""
    return Trajectory(times=np.concatenate([a.times, b.times[1:] + a.times[-1]]), q=np.concatenate([a.q, b.q[1:]]),
                      dq=np.concatenate([a.dq, b.dq[1:]]))


@dataclass
class GraspJob:
    """One ExecuteGrasp (action goal or service request): its cancel flag and where its progress goes."""

    canceled: Callable[[], bool] = lambda: False
    feedback: Callable[[int, int, str], None] = lambda phase, candidate, text: None


class RobotState(Protocol):
    """What the planner reads of the cell (planner_node's subscriptions fill it)."""

    q: np.ndarray | None
    """The arm's joint positions (7,), radians; None before the first /joint_states."""
    cloud_W: np.ndarray | None
    """The latest object cloud (N, 3) in the world frame, metres; None before the first."""

    def wait_until(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Block until predicate() holds (re-checked on each state update) or timeout_s passes."""


class ArmClient(Protocol):
    """ActionArm or TopicArm (:mod:`bayesgrasp_ros.controller_clients`)."""

    def run(self, traj: JointTrajectory, should_cancel: Callable[[], bool],
            progress: Callable[[str], None]) -> Outcome: ...


class GripperClient(Protocol):
    """ActionGripper or TopicGripper (:mod:`bayesgrasp_ros.controller_clients`)."""

    def move(self, width_m: float, should_cancel: Callable[[], bool]) -> Outcome: ...


class CandidatePlanner:
    """The first reachable candidate of a request, its approach and lift trajectories (see the module docstring)."""

    def __init__(self, T_WS: np.ndarray, config: PlanningConfig, limits: PlannerLimits) -> None:
        self.T_WS = T_WS
        """The workspace frame in the world (4, 4); the robot base is at the world origin."""
        self.config = config
        self.limits = limits

    def plan_first(self, candidates: list, state: RobotState, job: GraspJob, result: ExecuteGrasp.Result
                   ) -> tuple[list[str], bool]:
        """Fill ``result.chosen``, ``approach`` and ``lift`` with the first reachable candidate (``chosen`` stays -1
        when none is). Returns the reasons of the candidates skipped, and whether the job was canceled (then
        ``result.message`` says at which candidate)."""
        reasons = []
        for k, cand in enumerate(candidates):
            if job.canceled():
                result.message = f"canceled while planning (candidate {k})"
                return reasons, True
            job.feedback(ExecuteGrasp.Feedback.PHASE_PLANNING, k, f"planning candidate {k}")
            if cand.pose.header.frame_id not in ("", "workspace"):
                reasons.append(f"candidate {k}: frame {cand.pose.header.frame_id!r} is not the workspace frame")
                continue
            try:
                o = cand.pose.pose.orientation
                check_orientation(o.x, o.y, o.z, o.w, self.limits)
                grasp = check_candidate(msg_to_scored_grasp(cand), self.limits)
            except ValueError as err:
                reasons.append(f"candidate {k}: {err}")
                continue
            x_W = transform_points(self.T_WS, np.array([grasp.x_S]))[0]
            yaw_W = grasp.yaw_rad + math.atan2(self.T_WS[1, 0], self.T_WS[0, 0])
            motion = plan_grasp_motion(state.q.copy(), top_down_grasp_pose(x_W, yaw_W), state.cloud_W, self.config)
            if not motion.success:
                reasons.append(f"candidate {k}: {motion.reason}")
                continue
            result.chosen = k
            result.approach = trajectory_msg(concatenate(motion.to_pregrasp, motion.approach), ARM_JOINTS)
            result.lift = trajectory_msg(motion.lift, ARM_JOINTS)
            break
        return reasons, False


class GraspExecution:
    """One request at a time: plan with ``planner``, then (``execute``) drive ``arm`` and ``hand`` through the grasp.

    ``logger`` is the node's logger (errors and unreachable requests are logged there as well as answered).
    """

    def __init__(self, state: RobotState, planner: CandidatePlanner, arm: ArmClient, hand: GripperClient,
                 gripper_open_m: float, reach_tolerance_rad: float, logger: object) -> None:
        self.state = state
        self.planner = planner
        self.arm = arm
        self.hand = hand
        self.gripper_open_m = gripper_open_m
        self.reach_tolerance_rad = reach_tolerance_rad
        self.logger = logger
        self._busy = threading.Lock()

    def run(self, candidates: list, execute: bool, job: GraspJob) -> ExecuteGrasp.Result:
        """The whole request; never raises (a failure is the result's message)."""
        limits = self.planner.limits
        result = ExecuteGrasp.Result(chosen=-1)
        if len(candidates) > limits.max_execute_candidates:
            result.message = (f"invalid request: {len(candidates)} candidates, beyond "
                              f"max_execute_candidates = {limits.max_execute_candidates}")
            return result
        if not self._busy.acquire(blocking=False):
            result.message = "busy: another grasp is being planned or executed; try again"
            return result
        try:
            return self._execute_request(candidates, execute, job, result)
        except Exception as err:  # noqa: BLE001 - no request may stop the node; the reason goes back
            self.logger.error(f"execute_grasp failed: {err}")
            result.success, result.message = False, f"planning failed: {err}"
            return result
        finally:
            self._busy.release()

    def _execute_request(self, candidates: list, execute: bool, job: GraspJob, result: ExecuteGrasp.Result
                         ) -> ExecuteGrasp.Result:
        if not self.state.wait_until(lambda: self.state.q is not None, JOINT_STATE_WAIT_S):
            result.message = "no /joint_states received"
            return result
        if not candidates:
            result.message = "no candidate given"
            return result
        if execute:
            job.feedback(ExecuteGrasp.Feedback.PHASE_READY, -1, "to the ready pose")
            home = self.go_home(job)
            if not home.ok:
                result.message = ("canceled before planning" if home.canceled
                                  else f"the arm cannot get back to its ready pose: {home.message}")
                return result
        reasons, canceled = self.planner.plan_first(candidates, self.state, job, result)
        if canceled:
            return result
        if result.chosen < 0:
            result.message = "no candidate is reachable: " + "; ".join(reasons)
            self.logger.warn(result.message)
            return result
        note = f" (after {len(reasons)} unreachable: {'; '.join(reasons)})" if reasons else ""
        if not execute:
            result.success, result.message = True, f"planned candidate {result.chosen}{note}"
            return result
        outcome = self._grasp(result, job)
        if outcome.canceled:
            result.message = f"candidate {result.chosen}: {outcome.message}"
            return result
        if not outcome.ok:
            self.hand.move(self.gripper_open_m, lambda: False)
        # back out of the camera's view: a lifted arm over the workspace is seen (and segmented) in the next frame
        job.feedback(ExecuteGrasp.Feedback.PHASE_RETREAT, result.chosen, "to the ready pose")
        self.go_home(job)
        result.success = outcome.ok
        result.message = f"candidate {result.chosen}: {outcome.message}{note}"
        return result

    def go_home(self, job: GraspJob) -> Outcome:
        """Back to the ready pose (the cloud is not an obstacle here: the arm may be touching an object)."""
        config, state = self.planner.config, self.state
        home = np.array(PANDA_READY_Q)
        if np.abs(state.q - home).max() < self.reach_tolerance_rad:
            return Outcome(True, "at the ready pose")
        path = plan_path(state.q.copy(), home, None, config) or [state.q.copy(), home]
        times, q, dq = time_parametrize(np.array(path), config)
        return self.arm.run(trajectory_msg(Trajectory(times=times, q=q, dq=dq), ARM_JOINTS), job.canceled,
                            lambda text: None)

    def _grasp(self, result: ExecuteGrasp.Result, job: GraspJob) -> Outcome:
        """Open, approach, close, lift along the chosen candidate's trajectories (stopping at the first failure)."""
        k, phases = result.chosen, ExecuteGrasp.Feedback
        job.feedback(phases.PHASE_APPROACH, k, "opening the gripper")
        opened = self.hand.move(self.gripper_open_m, job.canceled)
        if not opened.ok:
            return Outcome(False, f"the gripper did not open: {opened.message}", opened.canceled)
        moved = self.arm.run(result.approach, job.canceled, lambda text: job.feedback(phases.PHASE_APPROACH, k,
                                                                                      f"approach: {text}"))
        if not moved.ok:
            return Outcome(False, f"approach: {moved.message}", moved.canceled)
        job.feedback(phases.PHASE_CLOSE, k, "closing the gripper")
        closed = self.hand.move(0.0, job.canceled)
        if not closed.ok:
            return Outcome(False, f"close: {closed.message}", closed.canceled)
        moved = self.arm.run(result.lift, job.canceled, lambda text: job.feedback(phases.PHASE_LIFT, k,
                                                                                  f"lift: {text}"))
        if not moved.ok:
            return Outcome(False, f"lift: {moved.message}", moved.canceled)
        return Outcome(True, f"executed: approach, close ({closed.message}), lift")
