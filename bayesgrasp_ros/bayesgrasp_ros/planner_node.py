"""``ros2 run bayesgrasp_ros planner_node``: grasp candidates -> joint trajectories (Pinocchio IK, OMPL, Ruckig).

Serves the ``/bayesgrasp/execute_grasp`` action (bayesgrasp_interfaces/action/ExecuteGrasp: feedback with the phase
and the candidate, cancelable at any phase) and, for one-shot callers, the service of the same name
(bayesgrasp_interfaces/srv/ExecuteGrasp: the same work, without feedback or cancel). For each candidate in order
(the ranked candidates of infer_node), :func:`bayesgrasp_core.planning.plan_grasp_motion` from the current joint state
(``/joint_states``) with the latest object cloud (``/bayesgrasp/object_points``, workspace frame) as obstacles; the
first candidate with IK solutions and a collision-free path wins, and every failure is reported with its reason.
With ``execute`` it first brings the arm to its ready pose, opens the gripper, runs the approach (pre-grasp path +
straight approach), closes the gripper, runs the lift, and goes back to its ready pose (a lifted arm over the
workspace would be in the next camera frame; so it does after a failed motion, with the gripper opened).

The arm and the hand are driven through ros2_control's actions (:mod:`bayesgrasp_ros.controller_clients`):
``control_msgs/action/FollowJointTrajectory`` on ``<arm_controller>/follow_joint_trajectory`` and
``control_msgs/action/GripperCommand`` on ``gripper_action``; their result codes (goal rejected, path or goal
tolerance violated, aborted) are in the answer's message. ``controller_interface: topic`` uses the bare
JointTrajectory topics instead. A cancel stops the arm where it is (the FollowJointTrajectory goal is canceled: the
controller holds position), leaves the gripper as it is (a held object stays held) and does not send the arm home.
Grasp poses are converted from the workspace frame with ``workspace_pose_W``; the robot base is at the world origin.

The node holds the parameters, the sensor state and the service / action servers; the planning and the execution
sequence are :mod:`bayesgrasp_ros.grasp_execution` (:class:`~bayesgrasp_ros.grasp_execution.CandidatePlanner`,
:class:`~bayesgrasp_ros.grasp_execution.GraspExecution`).
"""
from __future__ import annotations

import math
import sys
import threading
from collections.abc import Callable

import numpy as np
from rclpy.action import ActionServer, CancelResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import JointState, PointCloud2

from bayesgrasp_core.frames import pose7_to_matrix, transform_points
from bayesgrasp_core.planning import PlanningConfig
from bayesgrasp_interfaces.action import ExecuteGrasp
from bayesgrasp_interfaces.srv import ExecuteGrasp as ExecuteGraspSrv
from bayesgrasp_ros.controller_clients import (
    ActionArm,
    ActionGripper,
    ControllerConfig,
    TopicArm,
    TopicGripper,
)
from bayesgrasp_ros.conversions import cloud_msg_to_points
from bayesgrasp_ros.grasp_execution import (
    ARM_JOINTS,
    FINGER_JOINTS,
    CandidatePlanner,
    GraspExecution,
    GraspJob,
    concatenate,
    trajectory_msg,
)
from bayesgrasp_ros.planner_inputs import PlannerLimits, check_cloud
from bayesgrasp_ros.qos import SENSOR
from bayesgrasp_ros.node_main import run_node
from bayesgrasp_ros.params import declare

__all__ = ["PlannerNode", "main",
           # moved to bayesgrasp_ros.grasp_execution, importable from here as before
           "ARM_JOINTS", "FINGER_JOINTS", "trajectory_msg", "concatenate"]

_JOINT_STATES_DEPTH = 10
"""History depth of the /joint_states subscription."""
_CLOUD_DROP_LOG_PERIOD_S = 5.0
"""At most one "cloud dropped" warning per this many seconds."""


class _Value:
    """The ``.value`` of a declared parameter (what rclpy's declare_parameter returns)."""

    def __init__(self, value: object) -> None:
        self.value = value


class PlannerNode(Node):
    """See the module docstring."""

    def __init__(self) -> None:
        super().__init__("planner_node")
        d = self._declare
        self.T_WS = pose7_to_matrix(d("workspace_pose_W", [0.35, -0.15, -0.05, 0.0, 0.0, 0.0, 1.0]).value)
        self.reach_tolerance_rad = float(d("reach_tolerance_rad", 0.01).value)
        self.gripper_open_m = float(d("gripper_open_m", 0.08).value)
        self.ctl = ControllerConfig(
            interface=str(d("controller_interface", "action").value),
            arm_controller=str(d("arm_controller", ControllerConfig.arm_controller).value),
            gripper_action=str(d("gripper_action", ControllerConfig.gripper_action).value),
            gripper_position_scale=float(d("gripper_position_scale", ControllerConfig.gripper_position_scale).value),
            gripper_max_effort_n=float(d("gripper_max_effort_n", ControllerConfig.gripper_max_effort_n).value),
            server_timeout_s=float(d("server_timeout_s", ControllerConfig.server_timeout_s).value),
            motion_timeout_s=float(d("motion_timeout_s", 30.0).value), reach_tolerance_rad=self.reach_tolerance_rad,
            gripper_time_s=float(d("gripper_time_s", 0.5).value))
        if self.ctl.interface not in ("action", "topic"):
            raise ValueError(f"controller_interface must be 'action' or 'topic', got {self.ctl.interface!r}")
        self.config = PlanningConfig(dynamics_scale=float(d("dynamics_scale", 0.3).value))
        self.limits = PlannerLimits(
            max_execute_candidates=int(d("max_execute_candidates", PlannerLimits.max_execute_candidates).value),
            max_cloud_points=int(d("max_cloud_points", PlannerLimits.max_cloud_points).value))
        self.arm_joints = ARM_JOINTS
        self.q: np.ndarray | None = None
        self.fingers: np.ndarray | None = None
        self.cloud_W: np.ndarray | None = None
        self._state_cv = threading.Condition()
        sensors = MutuallyExclusiveCallbackGroup()
        self.create_subscription(JointState, d("joint_states_topic", "/joint_states").value, self._on_joints,
                                 _JOINT_STATES_DEPTH, callback_group=sensors)
        self.create_subscription(PointCloud2, d("cloud_topic", "/bayesgrasp/object_points").value, self._on_cloud,
                                 SENSOR, callback_group=sensors)
        arm_topic = d("arm_trajectory_topic", "/panda_arm_controller/joint_trajectory").value
        hand_topic = d("gripper_trajectory_topic", "/panda_hand_controller/joint_trajectory").value
        if self.ctl.interface == "action":
            self.arm = ActionArm(self, self.ctl, MutuallyExclusiveCallbackGroup())
            self.hand = ActionGripper(self, self.ctl, MutuallyExclusiveCallbackGroup())
        else:
            self.arm = TopicArm(self, arm_topic, self.ctl, self)
            self.hand = TopicGripper(self, hand_topic, self.ctl, FINGER_JOINTS)
        self.execution = GraspExecution(self, CandidatePlanner(self.T_WS, self.config, self.limits), self.arm,
                                        self.hand, self.gripper_open_m, self.reach_tolerance_rad, self.get_logger())
        name = d("service", "/bayesgrasp/execute_grasp").value
        self.create_service(ExecuteGraspSrv, name, self._on_service, callback_group=ReentrantCallbackGroup())
        self.action = ActionServer(self, ExecuteGrasp, d("action", name).value, self._on_goal_execute,
                                   cancel_callback=lambda _: CancelResponse.ACCEPT,
                                   callback_group=ReentrantCallbackGroup())

    def _declare(self, name: str, default: object) -> _Value:
        """Declare with dynamic typing (an integer for a float parameter is accepted: bayesgrasp_ros.params)."""
        return _Value(declare(self, name, default))

    # ------------------------------------------------------------------------------------------ sensor state
    def _on_joints(self, msg: JointState) -> None:
        pos = dict(zip(msg.name, msg.position))
        if all(j in pos for j in ARM_JOINTS) and all(math.isfinite(pos[j]) for j in ARM_JOINTS):
            with self._state_cv:
                self.q = np.array([pos[j] for j in ARM_JOINTS])
                if all(j in pos for j in FINGER_JOINTS):
                    self.fingers = np.array([pos[j] for j in FINGER_JOINTS])
                self._state_cv.notify_all()

    def _on_cloud(self, msg: PointCloud2) -> None:
        try:
            points = check_cloud(cloud_msg_to_points(msg), msg.header.frame_id, self.limits)
        except ValueError as err:
            self.get_logger().warn(f"cloud dropped: {err}", throttle_duration_sec=_CLOUD_DROP_LOG_PERIOD_S)
            return
        self.cloud_W = transform_points(self.T_WS, points.astype(float))

    def wait_until(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Block until predicate() holds (re-checked on each joint state) or timeout_s passes."""
        with self._state_cv:
            return self._state_cv.wait_for(predicate, timeout=timeout_s)

    # ------------------------------------------------------------------------------------ service and action
    def _on_service(self, request: ExecuteGraspSrv.Request, response: ExecuteGraspSrv.Response
                    ) -> ExecuteGraspSrv.Response:
        result = self.execution.run(request.candidates, request.execute, GraspJob())
        for field in ("success", "message", "chosen", "approach", "lift"):
            setattr(response, field, getattr(result, field))
        return response

    def _on_goal_execute(self, goal_handle: object) -> ExecuteGrasp.Result:
        def feedback(phase: int, candidate: int, text: str) -> None:
            goal_handle.publish_feedback(ExecuteGrasp.Feedback(phase=phase, candidate=candidate, status=text))

        job = GraspJob(canceled=lambda: goal_handle.is_cancel_requested, feedback=feedback)
        result = self.execution.run(goal_handle.request.candidates, goal_handle.request.execute, job)
        if goal_handle.is_cancel_requested and not result.success:
            goal_handle.canceled()
        elif result.success:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return result


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run bayesgrasp_ros planner_node``."""
    return run_node(PlannerNode, "planner_node", threads=4, args=args)


if __name__ == "__main__":
    sys.exit(main())
