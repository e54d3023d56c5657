"""``ros2 run bayesgrasp_ros planner_node``: grasp candidates -> joint trajectories (Pinocchio IK, OMPL, Ruckig).

Serves ``/bayesgrasp/execute_grasp`` (bayesgrasp_interfaces/srv/ExecuteGrasp): for each candidate in order (the
ranked candidates of infer_node), :func:`bayesgrasp_core.planning.plan_grasp_motion` from the current joint state
(``/joint_states``) with the latest object cloud (``/bayesgrasp/object_points``, workspace frame) as obstacles; the
first candidate with IK solutions and a collision-free path wins, and every failure is reported with its reason.
With ``execute`` it first brings the arm to its ready pose, opens the gripper, sends the approach (pre-grasp path + straight approach) on
``/panda_arm_controller/joint_trajectory``, waits until ``/joint_states`` reaches its last point, closes the gripper on
``/panda_hand_controller/joint_trajectory``, waits, sends the lift and waits again (each wait bounded by
``motion_timeout_s``, and ended early when the arm stops short of the goal); after a failed motion the arm goes back
to its ready pose, and so it does after every executed grasp (a lifted arm over the workspace would be in the next
camera frame). Grasp poses are converted from the workspace frame with ``workspace_pose_W``; the robot base is
at the world origin.
"""

from __future__ import annotations

import math
import sys
import threading
import time

import numpy as np
from builtin_interfaces.msg import Duration
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import JointState, PointCloud2
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from bayesgrasp_core.frames import pose7_to_matrix, transform_points
from bayesgrasp_core.planning import (
    PANDA_READY_Q,
    PlanningConfig,
    Trajectory,
    plan_grasp_motion,
    plan_path,
    time_parametrize,
    top_down_grasp_pose,
)
from bayesgrasp_interfaces.srv import ExecuteGrasp
from bayesgrasp_ros.conversions import cloud_msg_to_points, msg_to_scored_grasp
from bayesgrasp_ros.planner_inputs import PlannerLimits, check_candidate, check_cloud, check_orientation
from bayesgrasp_ros.qos import COMMANDS, SENSOR
from bayesgrasp_ros.node_main import run_node
from bayesgrasp_ros.params import declare

ARM_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
FINGER_JOINTS = ["panda_finger_joint1", "panda_finger_joint2"]
_NS_PER_S = 1_000_000_000
_POLL_S = 0.25
"""How often a motion's progress is checked."""
_STALL_S = 1.5
"""A motion that has not moved for this long has stopped (blocked, or finished short of its goal)."""
_STALL_MOTION_RAD = 1e-4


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
        self.motion_timeout_s = float(d("motion_timeout_s", 30.0).value)
        self.reach_tolerance_rad = float(d("reach_tolerance_rad", 0.01).value)
        self.gripper_open_m = float(d("gripper_open_m", 0.08).value)
        self.gripper_time_s = float(d("gripper_time_s", 0.5).value)
        self.config = PlanningConfig(dynamics_scale=float(d("dynamics_scale", 0.3).value))
        self.limits = PlannerLimits(
            max_execute_candidates=int(d("max_execute_candidates", PlannerLimits.max_execute_candidates).value),
            max_cloud_points=int(d("max_cloud_points", PlannerLimits.max_cloud_points).value))
        self._busy = threading.Lock()
        self.q: np.ndarray | None = None
        self.fingers: np.ndarray | None = None
        self.cloud_W: np.ndarray | None = None
        self._state_cv = threading.Condition()
        sensors = MutuallyExclusiveCallbackGroup()
        self.create_subscription(JointState, d("joint_states_topic", "/joint_states").value, self._on_joints, 10,
                                 callback_group=sensors)
        self.create_subscription(PointCloud2, d("cloud_topic", "/bayesgrasp/object_points").value, self._on_cloud,
                                 SENSOR, callback_group=sensors)
        self.arm_pub = self.create_publisher(JointTrajectory, d("arm_trajectory_topic",
                                                                "/panda_arm_controller/joint_trajectory").value, COMMANDS)
        self.hand_pub = self.create_publisher(JointTrajectory, d("gripper_trajectory_topic",
                                                                 "/panda_hand_controller/joint_trajectory").value, COMMANDS)
        self.create_service(ExecuteGrasp, d("service", "/bayesgrasp/execute_grasp").value, self._on_execute,
                            callback_group=ReentrantCallbackGroup())

    def _declare(self, name: str, default: object) -> _Value:
        """Declare with dynamic typing (an integer for a float parameter is accepted: bayesgrasp_ros.params)."""
        return _Value(declare(self, name, default))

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
            self.get_logger().warn(f"cloud dropped: {err}", throttle_duration_sec=5.0)
            return
        self.cloud_W = transform_points(self.T_WS, points.astype(float))

    def _wait_until(self, predicate, timeout_s: float) -> bool:  # noqa: ANN001
        with self._state_cv:
            return self._state_cv.wait_for(predicate, timeout=timeout_s)

    def _on_execute(self, request: ExecuteGrasp.Request, response: ExecuteGrasp.Response) -> ExecuteGrasp.Response:
        response.chosen = -1
        if len(request.candidates) > self.limits.max_execute_candidates:
            response.success = False
            response.message = (f"invalid request: {len(request.candidates)} candidates, beyond "
                                f"max_execute_candidates = {self.limits.max_execute_candidates}")
            return response
        if not self._busy.acquire(blocking=False):
            response.success, response.message = False, "busy: another grasp is being planned or executed; try again"
            return response
        try:
            return self._execute_request(request, response)
        except Exception as err:  # noqa: BLE001 - no request may stop the node; the reason goes back
            self.get_logger().error(f"execute_grasp failed: {err}")
            response.success, response.message = False, f"planning failed: {err}"
            return response
        finally:
            self._busy.release()

    def _execute_request(self, request: ExecuteGrasp.Request, response: ExecuteGrasp.Response) -> ExecuteGrasp.Response:
        if not self._wait_until(lambda: self.q is not None, 5.0):
            response.success, response.message = False, "no /joint_states received"
            return response
        if not request.candidates:
            response.success, response.message = False, "no candidate given"
            return response
        if request.execute and not self._go_home():
            response.success, response.message = False, "the arm cannot get back to its ready pose"
            return response
        reasons = []
        for k, cand in enumerate(request.candidates):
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
            motion = plan_grasp_motion(self.q.copy(), top_down_grasp_pose(x_W, yaw_W), self.cloud_W, self.config)
            if not motion.success:
                reasons.append(f"candidate {k}: {motion.reason}")
                continue
            response.chosen = k
            approach = concatenate(motion.to_pregrasp, motion.approach)
            response.approach = trajectory_msg(approach, ARM_JOINTS)
            response.lift = trajectory_msg(motion.lift, ARM_JOINTS)
            break
        if response.chosen < 0:
            response.success, response.message = False, "no candidate is reachable: " + "; ".join(reasons)
            self.get_logger().warn(response.message)
            return response
        note = f" (after {len(reasons)} unreachable: {'; '.join(reasons)})" if reasons else ""
        if not request.execute:
            response.success, response.message = True, f"planned candidate {response.chosen}{note}"
            return response
        ok, what = self._execute(response.approach, response.lift)
        if not ok:
            self._gripper(self.gripper_open_m)
        # back out of the camera's view: a lifted arm over the workspace is seen (and segmented) in the next frame
        self._go_home()
        response.success = ok
        response.message = f"candidate {response.chosen}: {what}{note}"
        return response

    def _gripper(self, width_m: float) -> None:
        ns = int(self.gripper_time_s * _NS_PER_S)
        self.hand_pub.publish(JointTrajectory(joint_names=FINGER_JOINTS, points=[JointTrajectoryPoint(
            positions=[0.5 * width_m] * 2, time_from_start=Duration(sec=ns // _NS_PER_S, nanosec=ns % _NS_PER_S))]))

    def _send_and_wait(self, traj: JointTrajectory) -> bool:
        """Send the trajectory; True once /joint_states is within tolerance of its last point, False when the arm
        stops short of it (no motion for `stall_s`) or after motion_timeout_s."""
        goal = np.array(traj.points[-1].positions)
        self.arm_pub.publish(traj)
        start = time.monotonic()
        last_q, last_change = None, time.monotonic()
        while time.monotonic() - start < self.motion_timeout_s:
            if self._wait_until(lambda: np.abs(self.q - goal).max() < self.reach_tolerance_rad, _POLL_S):
                return True
            q = self.q.copy()
            if last_q is None or np.abs(q - last_q).max() > _STALL_MOTION_RAD:
                last_q, last_change = q, time.monotonic()
            elif time.monotonic() - last_change > _STALL_S:
                return False
        return False

    def _go_home(self) -> bool:
        """Back to the ready pose (the cloud is not an obstacle here: the arm may be touching an object)."""
        home = np.array(PANDA_READY_Q)
        if np.abs(self.q - home).max() < self.reach_tolerance_rad:
            return True
        path = plan_path(self.q.copy(), home, None, self.config) or [self.q.copy(), home]
        times, q, dq = time_parametrize(np.array(path), self.config)
        return self._send_and_wait(trajectory_msg(Trajectory(times=times, q=q, dq=dq), ARM_JOINTS))

    def _execute(self, approach: JointTrajectory, lift: JointTrajectory) -> tuple[bool, str]:
        self._gripper(self.gripper_open_m)
        if not self._send_and_wait(approach):
            return False, f"the arm stopped short of the grasp (max error {self._error(approach):.3f} rad: blocked?)"
        before = time.monotonic()
        self._gripper(0.0)
        self._wait_until(lambda: time.monotonic() - before > self.gripper_time_s, 2 * self.gripper_time_s + 1.0)
        if not self._send_and_wait(lift):
            return False, f"the arm stopped short of the lift (max error {self._error(lift):.3f} rad)"
        return True, "executed: approach, close, lift"

    def _error(self, traj: JointTrajectory) -> float:
        return float(np.abs(self.q - np.array(traj.points[-1].positions)).max())


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run bayesgrasp_ros planner_node``."""
    return run_node(PlannerNode, "planner_node", threads=3, args=args)


if __name__ == "__main__":
    sys.exit(main())
