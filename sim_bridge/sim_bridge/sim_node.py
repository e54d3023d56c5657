"""``ros2 run sim_bridge sim_node``: the pybullet cell publishing and executing what a real cell does.

Publishes (names are parameters; defaults in ``config/sim_node.yaml``):

* ``/camera/depth/image_raw`` (sensor_msgs/Image, ``32FC1`` metres or ``16UC1`` millimetres by ``depth_encoding``)
  and ``/camera/depth/camera_info``, frame ``camera_depth_optical_frame``, at ``camera_rate_hz``, sensor-data QoS;
* ``/joint_states`` (sensor_msgs/JointState: ``panda_joint1..7``, ``panda_finger_joint1..2``) at
  ``joint_state_rate_hz``;
* the camera pose: on ``/tf_static`` (``world`` -> camera frame, and ``world`` -> ``workspace``) where tf2_msgs is
  importable (a regular Jazzy install); where it is not (ROS 2 from PyPI), the pose is the ``camera_pose_W``
  parameter, which the consumers read from the same YAML (``[x, y, z, qx, qy, qz, qw]`` of the optical frame in
  ``world``; empty means "on the camera sphere" from ``camera_radius_m``, ``camera_polar_rad``,
  ``camera_azimuth_rad``). The pose in use is also latched on ``/camera/depth/pose`` (PoseStamped in ``world``).
* ``camera_file`` (a camera YAML, :mod:`bayesgrasp_core.camera_config`, docs/camera.md), when set, describes the
  camera instead of those parameters: resolution, K, encoding, near/far, noise level and pose in one file.

Executes ``trajectory_msgs/JointTrajectory`` on ``/panda_arm_controller/joint_trajectory`` (arm joints) and
``/panda_hand_controller/joint_trajectory`` (finger joints; the last point's two finger positions, each half the
opening), as a ros2_control JointTrajectoryController would take them: a slice of ``trajectory_chunk_s`` simulated
seconds per timer tick (:mod:`sim_bridge.trajectory_runner`), so frames, joint states and services go on while one
runs, and a new trajectory preempts the running one (a new scene cancels it). Trajectories run in simulated time as
fast as the CPU allows (not paced to the wall clock); longer than ``max_trajectory_duration_s`` or with more than
``max_trajectory_points`` they are refused with the reason. Integer values for float parameters are accepted.

Serves the ros2_control actions (:mod:`sim_bridge.controllers`): ``control_msgs/action/FollowJointTrajectory`` on
``arm_action`` (``/panda_arm_controller/follow_joint_trajectory``) and ``control_msgs/action/GripperCommand`` on
``gripper_action`` (``/panda_hand_controller/gripper_cmd``), as joint_trajectory_controller and
gripper_action_controller do (goal checks, feedback, error codes, preemption, cancel); the topics above stay.

With ``camera_mount: hand`` the camera is eye-in-hand: its optical frame sits at ``camera_pose_hand`` (7 numbers) in
``camera_hand_link`` (``panda_hand``), ``/tf_static`` carries ``camera_hand_link`` -> camera frame, and ``/tf`` carries
``world`` -> ``camera_hand_link`` (the arm's forward kinematics) at the joint-state rate and at every frame, with the
frame's stamp, so a consumer looking the camera up at the image's stamp gets the pose it was rendered from.

Services: ``/sim/new_scene`` (bayesgrasp_interfaces/srv/NewScene) and ``/sim/scene_status`` (SceneStatus).
Bad requests (unknown object set, bad trajectory) are answered or logged with the reason; the node keeps running.

The node wires its collaborators: :mod:`sim_bridge.sim_node_params` (parameters, defaults and checks),
:mod:`sim_bridge.camera_publisher` (frames, camera pose, eye-in-hand /tf), :mod:`sim_bridge.scene_services`
(NewScene, SceneStatus) and :mod:`sim_bridge.controllers` (the actions); it keeps the joint states and the
trajectory topics.
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from bayesgrasp_core.frames import pose7_to_matrix
from bayesgrasp_ros.node_main import run_node
from sim_bridge.camera_publisher import LATCHED, CameraPublisher
from sim_bridge.controllers import ArmActionServer, ControllerConfig, GripperActionServer
from sim_bridge.conversions import joint_state_msg, trajectory_to_arrays
from sim_bridge.scene_services import MAX_SCENE_OBJECTS, SceneServices
from sim_bridge.sim.arm import ARM_JOINT_NAMES, FINGER_JOINT_NAMES
from sim_bridge.sim.camera import camera_fields, camera_of_parameters
from sim_bridge.sim.cell import CellConfig, SimCell
from sim_bridge.sim.world import SceneConfig
from sim_bridge.sim_node_params import EYE_IN_HAND_POSE, declare_sim_parameters
from sim_bridge.trajectory_runner import TrajectoryLimits, TrajectoryRunner

__all__ = ["SimNode", "main", "TRAJECTORY_TICK_S", "COMMANDS",
           # moved to their modules, importable from here as before
           "LATCHED", "MAX_SCENE_OBJECTS", "EYE_IN_HAND_POSE"]

TRAJECTORY_TICK_S = 0.002
"""Period of the timer that simulates the next slice of the active trajectory (trajectory_chunk_s of sim time)."""
COMMANDS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
"""QoS of the trajectory command topics."""
_JOINT_STATES_DEPTH = 10
"""History depth of the /joint_states publisher."""


class SimNode(Node):
    """The simulated cell's ROS face (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("sim_node")
        p = declare_sim_parameters(self)
        camera = camera_of_parameters(p)  # camera_file if set, else the camera parameters (sim_bridge.sim.camera)
        p["depth_encoding"] = camera.depth_encoding
        sim_camera = camera_fields(camera)
        T_WC = pose7_to_matrix(camera.pose_W) if sim_camera.pop("camera_pose_W") else None
        if p["camera_file"]:
            self.get_logger().info(f"camera from {p['camera_file']}: {camera}")
        self.scene = SceneConfig(scene_type=p["scene_type"], num_objects=p["num_objects"], object_set=p["object_set"])
        cfg = CellConfig(scene=self.scene, **sim_camera, T_WC=T_WC, abort_on_contact=p["abort_on_contact"])
        self.params = p
        self.cell = SimCell(cfg, seed=p["seed"])
        self.scenes = SceneServices(self, self.cell, self.scene, first_seed=p["seed"])
        names = self.cell.new_scene(self.scene, seed=self.scenes.take_seed())
        self.get_logger().info(f"scene with {len(names)} objects: {names}")

        self.joint_pub = self.create_publisher(JointState, p["joint_states_topic"], _JOINT_STATES_DEPTH)
        self.camera = CameraPublisher(self, self.cell, p)  # publishes the camera pose now
        self.create_subscription(JointTrajectory, p["arm_trajectory_topic"], self._on_arm_trajectory, COMMANDS)
        self.create_subscription(JointTrajectory, p["gripper_trajectory_topic"], self._on_gripper_trajectory, COMMANDS)
        self.scenes.serve(p["new_scene_service"], p["scene_status_service"], lambda reason: self.runner.cancel(reason))
        self.create_timer(1.0 / p["camera_rate_hz"], self.camera.publish_frame)
        self.create_timer(1.0 / p["joint_state_rate_hz"], self._publish_joints)
        self.runner = TrajectoryRunner(self.cell, TrajectoryLimits(
            p["max_trajectory_duration_s"], p["max_trajectory_points"], p["trajectory_chunk_s"]),
            lambda text: self.get_logger().info(text))
        ctl = ControllerConfig(p["arm_action"], p["gripper_action"], p["goal_tolerance_rad"], p["path_tolerance_rad"],
                               p["feedback_period_s"], gripper_allow_stalling=p["gripper_allow_stalling"])
        self.arm_action = ArmActionServer(self, self.runner, list(ARM_JOINT_NAMES), ctl)
        self.gripper_action = GripperActionServer(self, self.cell, ctl, self._publish_joints)
        self.create_timer(TRAJECTORY_TICK_S, self._step_trajectory)

    def destroy_node(self) -> None:
        """Disconnect the simulator with the node."""
        self.cell.close()
        super().destroy_node()

    def _publish_joints(self) -> None:
        """The arm's and fingers' joint states (and, eye-in-hand, the hand's pose on /tf with the same stamp)."""
        q, dq, names = self.cell.joint_state()
        stamp = self.get_clock().now().to_msg()
        self.joint_pub.publish(joint_state_msg(names, q, dq, stamp))
        if self.camera.eye_in_hand:
            self.camera.publish_hand_tf(stamp)

    # -------------------------------------------------------------------------------------------- commands
    def _on_arm_trajectory(self, msg: JointTrajectory) -> None:
        """Accept (preempting a running one) or reject with the reason; the timer executes it a slice at a time."""
        try:
            self.runner.check_size(len(msg.points))
            times, positions, velocities = trajectory_to_arrays(msg, list(ARM_JOINT_NAMES))
            self.runner.start(times, positions, velocities)
        except ValueError as err:
            self.get_logger().error(f"arm trajectory rejected: {err}")

    def _step_trajectory(self) -> None:
        try:
            report = self.arm_action.step()  # runner.step() plus the FollowJointTrajectory goal's bookkeeping
        except ValueError as err:
            self.get_logger().error(f"arm trajectory aborted: {err}")
            return
        if report is not None:
            self.get_logger().info(f"arm trajectory done: max tracking error {self.runner.max_error_rad:.2e} rad, "
                                   f"final {report.final_error_rad:.2e} rad")
            self._publish_joints()

    def _on_gripper_trajectory(self, msg: JointTrajectory) -> None:
        try:
            self.runner.check_size(len(msg.points))
            _, positions, _ = trajectory_to_arrays(msg, list(FINGER_JOINT_NAMES))
            if not np.isfinite(positions[-1]).all():
                raise ValueError("non-finite finger positions")
            self.cell.command_gripper(float(positions[-1].sum()))
        except ValueError as err:
            self.get_logger().error(f"gripper command rejected: {err}")
            return
        self._publish_joints()


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run sim_bridge sim_node``."""
    return run_node(SimNode, "sim_node: bad configuration", args=args)


if __name__ == "__main__":
    sys.exit(main())
