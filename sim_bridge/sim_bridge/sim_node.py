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

Executes ``trajectory_msgs/JointTrajectory`` on ``/panda_arm_controller/joint_trajectory`` (arm joints) and
``/panda_hand_controller/joint_trajectory`` (finger joints; the last point's two finger positions, each half the
opening), as a ros2_control JointTrajectoryController would take them: a slice of ``trajectory_chunk_s`` simulated
seconds per timer tick (:mod:`sim_bridge.trajectory_runner`), so frames, joint states and services go on while one
runs, and a new trajectory preempts the running one (a new scene cancels it). Trajectories run in simulated time as
fast as the CPU allows (not paced to the wall clock); longer than ``max_trajectory_duration_s`` or with more than
``max_trajectory_points`` they are refused with the reason. Integer values for float parameters are accepted.

Services: ``/sim/new_scene`` (bayesgrasp_interfaces/srv/NewScene) and ``/sim/scene_status`` (SceneStatus).
Bad requests (unknown object set, bad trajectory) are answered or logged with the reason; the node keeps running.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pybullet
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory

from bayesgrasp_core.frames import pose7_to_matrix
from bayesgrasp_interfaces.srv import NewScene, SceneStatus
from bayesgrasp_ros.node_main import run_node
from bayesgrasp_ros.params import declare
from sim_bridge.conversions import (
    DEPTH_ENCODINGS,
    depth_to_image,
    intrinsics_to_camera_info,
    joint_state_msg,
    matrix_to_pose,
    trajectory_to_arrays,
    transform_to_msg,
)
from sim_bridge.sim.arm import ARM_JOINT_NAMES, FINGER_JOINT_NAMES
from sim_bridge.sim.cell import CellConfig, SimCell
from sim_bridge.sim.geometry import CameraIntrinsics
from sim_bridge.sim.world import NoiseConfig, SceneConfig
from sim_bridge.trajectory_runner import TrajectoryLimits, TrajectoryRunner

pb_error = pybullet.error

TRAJECTORY_TICK_S = 0.002
"""Period of the timer that simulates the next slice of the active trajectory (trajectory_chunk_s of sim time)."""
MAX_SCENE_OBJECTS = 20
"""Objects a NewScene request may ask for (placement tries grow with N; the cell uses 5)."""

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
COMMANDS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


class SimNode(Node):
    """The simulated cell's ROS face (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("sim_node")
        p = self._declare_parameters()
        intr = CameraIntrinsics(width=p["width"], height=p["height"], fx=p["fx"], fy=p["fy"], cx=p["cx"], cy=p["cy"])
        T_WC = pose7_to_matrix(p["camera_pose_W"]) if p["camera_pose_W"] else None
        self.scene = SceneConfig(scene_type=p["scene_type"], num_objects=p["num_objects"], object_set=p["object_set"])
        cfg = CellConfig(scene=self.scene, camera=intr, noise=NoiseConfig(enabled=p["noise"]),
                         camera_radius_m=p["camera_radius_m"], camera_polar_rad=p["camera_polar_rad"],
                         camera_azimuth_rad=p["camera_azimuth_rad"], T_WC=T_WC)
        self.params = p
        self.next_seed = p["seed"]
        self.cell = SimCell(cfg, seed=p["seed"])
        names = self.cell.new_scene(self.scene, seed=self._take_seed())
        self.get_logger().info(f"scene with {len(names)} objects: {names}")

        self.image_pub = self.create_publisher(Image, p["image_topic"], qos_profile_sensor_data)
        self.info_pub = self.create_publisher(CameraInfo, p["camera_info_topic"], qos_profile_sensor_data)
        self.joint_pub = self.create_publisher(JointState, p["joint_states_topic"], 10)
        self.pose_pub = self.create_publisher(PoseStamped, p["camera_pose_topic"], LATCHED)
        self._publish_camera_pose()
        self.create_subscription(JointTrajectory, p["arm_trajectory_topic"], self._on_arm_trajectory, COMMANDS)
        self.create_subscription(JointTrajectory, p["gripper_trajectory_topic"], self._on_gripper_trajectory, COMMANDS)
        self.create_service(NewScene, p["new_scene_service"], self._on_new_scene)
        self.create_service(SceneStatus, p["scene_status_service"], self._on_scene_status)
        self.create_timer(1.0 / p["camera_rate_hz"], self._publish_frame)
        self.create_timer(1.0 / p["joint_state_rate_hz"], self._publish_joints)
        self.runner = TrajectoryRunner(self.cell, TrajectoryLimits(
            p["max_trajectory_duration_s"], p["max_trajectory_points"], p["trajectory_chunk_s"]),
            lambda text: self.get_logger().info(text))
        self.create_timer(TRAJECTORY_TICK_S, self._step_trajectory)

    def destroy_node(self) -> None:
        """Disconnect the simulator with the node."""
        self.cell.close()
        super().destroy_node()

    # ---------------------------------------------------------------------------------------------- params
    def _declare_parameters(self) -> dict:
        defaults = {
            "depth_encoding": "32FC1", "camera_rate_hz": 5.0, "joint_state_rate_hz": 50.0,
            "image_topic": "/camera/depth/image_raw", "camera_info_topic": "/camera/depth/camera_info",
            "camera_pose_topic": "/camera/depth/pose", "joint_states_topic": "/joint_states",
            "arm_trajectory_topic": "/panda_arm_controller/joint_trajectory",
            "gripper_trajectory_topic": "/panda_hand_controller/joint_trajectory",
            "new_scene_service": "/sim/new_scene", "scene_status_service": "/sim/scene_status",
            "camera_frame": "camera_depth_optical_frame", "world_frame": "world", "workspace_frame": "workspace",
            "width": 640, "height": 480, "fx": 540.0, "fy": 540.0, "cx": 320.0, "cy": 240.0,
            "camera_radius_m": 0.6, "camera_polar_rad": math.pi / 3, "camera_azimuth_rad": 0.0,
            "camera_pose_W": None, "noise": True, "seed": 0, "object_set": "test", "num_objects": 5,
            "scene_type": "packed",
            "max_trajectory_duration_s": TrajectoryLimits.max_duration_s,
            "max_trajectory_points": TrajectoryLimits.max_points, "trajectory_chunk_s": TrajectoryLimits.chunk_s,
        }
        values = {}
        for name, default in defaults.items():
            if name == "camera_pose_W":  # a float list, no default: unset means "on the camera sphere"
                values[name] = declare(self, name, None, "[x, y, z, qx, qy, qz, qw] of the optical frame in world",
                                       float_array=True) or []
            else:  # dynamic typing: an integer for a float parameter is accepted (bayesgrasp_ros.params)
                values[name] = declare(self, name, default)
        if values["depth_encoding"] not in DEPTH_ENCODINGS:
            raise ValueError(f"depth_encoding must be one of {DEPTH_ENCODINGS}, got {values['depth_encoding']!r}")
        if values["camera_pose_W"] and len(values["camera_pose_W"]) != 7:
            raise ValueError("camera_pose_W needs 7 numbers [x, y, z, qx, qy, qz, qw] (or none)")
        for rate in ("camera_rate_hz", "joint_state_rate_hz", "max_trajectory_duration_s", "max_trajectory_points",
                     "trajectory_chunk_s"):
            if not values[rate] > 0:
                raise ValueError(f"{rate} must be > 0")
        return values

    def _take_seed(self) -> int:
        seed = self.next_seed
        self.next_seed += 1
        return seed

    # -------------------------------------------------------------------------------------------- publishing
    def _publish_camera_pose(self) -> None:
        p = self.params
        stamp = self.get_clock().now().to_msg()
        self.pose_pub.publish(PoseStamped(header=Header(stamp=stamp, frame_id=p["world_frame"]),
                                          pose=matrix_to_pose(self.cell.T_WC)))
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:
            self.get_logger().info("tf2_msgs not available (ROS 2 from PyPI): the camera pose is the camera_pose_W "
                                   f"parameter and is latched on {p['camera_pose_topic']}")
            return
        self.tf_pub = self.create_publisher(TFMessage, "/tf_static", LATCHED)
        self.tf_pub.publish(TFMessage(transforms=[
            transform_to_msg(self.cell.T_WC, p["world_frame"], p["camera_frame"], stamp),
            transform_to_msg(self.cell.world.workspace.T_WS, p["world_frame"], p["workspace_frame"], stamp),
        ]))

    def _publish_frame(self) -> None:
        frame = self.cell.render()
        header = Header(stamp=self.get_clock().now().to_msg(), frame_id=self.params["camera_frame"])
        self.image_pub.publish(depth_to_image(frame.depth_m, header, self.params["depth_encoding"]))
        self.info_pub.publish(intrinsics_to_camera_info(frame.K, frame.depth_m.shape[1], frame.depth_m.shape[0], header))

    def _publish_joints(self) -> None:
        q, dq, names = self.cell.joint_state()
        self.joint_pub.publish(joint_state_msg(names, q, dq, self.get_clock().now().to_msg()))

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
            report = self.runner.step()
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

    def _on_new_scene(self, request: NewScene.Request, response: NewScene.Response) -> NewScene.Response:
        seed = int(request.seed) if request.seed >= 0 else self._take_seed()
        try:
            scene = SceneConfig(scene_type=request.scene_type or self.scene.scene_type,
                                num_objects=request.num_objects or self.scene.num_objects,
                                object_set=request.object_set or self.scene.object_set)
            if not 0 < scene.num_objects <= MAX_SCENE_OBJECTS:
                raise ValueError(f"num_objects {scene.num_objects} is beyond {MAX_SCENE_OBJECTS}")
            self.runner.cancel("a new scene")
            names = self.cell.new_scene(scene, seed=seed)
        except (ValueError, FileNotFoundError, OSError, pb_error) as err:
            response.success, response.message = False, f"new scene refused: {err}"
            self.get_logger().error(response.message)
            return response
        response.success = True
        response.num_objects = len(names)
        response.object_names = names
        response.message = f"seed {seed}: {len(names)} objects ({scene.scene_type}, {scene.object_set})"
        self.get_logger().info(response.message)
        return response

    def _on_scene_status(self, request: SceneStatus.Request, response: SceneStatus.Response) -> SceneStatus.Response:
        response.remaining_objects = self.cell.remaining_objects()
        response.holding = self.cell.holding() >= 0
        response.last_grasp_held = self.cell.last_grasp_held
        response.last_grasp_object = self.cell.last_grasp_object
        response.grasps_attempted = self.cell.grasps_attempted
        return response


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run sim_bridge sim_node``."""
    return run_node(SimNode, "sim_node: bad configuration", args=args)


if __name__ == "__main__":
    sys.exit(main())
