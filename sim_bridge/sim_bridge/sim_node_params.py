"""sim_node's ROS parameters: their names and defaults (``config/sim_node.yaml`` sets the same), declared and checked.

:func:`declare_sim_parameters` declares every parameter with dynamic typing (an integer for a float parameter is
accepted: :mod:`bayesgrasp_ros.params`) and raises ``ValueError`` with the reason on a bad configuration (the node
then exits with that reason, :func:`bayesgrasp_ros.node_main.run_node`). The returned dict maps parameter names to
values; ``camera_pose_W`` is ``[]`` when unset ("on the camera sphere"), ``extra_camera_azimuths_rad`` ``[]`` when unset
(no further camera).
"""

from __future__ import annotations

import math

from rclpy.node import Node

from bayesgrasp_ros.params import declare
from sim_bridge.controllers import ControllerConfig
from sim_bridge.conversions import DEPTH_ENCODINGS
from sim_bridge.sim.cell import CellConfig
from sim_bridge.trajectory_runner import TrajectoryLimits

__all__ = ["EYE_IN_HAND_POSE", "SIM_NODE_DEFAULTS", "declare_sim_parameters"]

EYE_IN_HAND_POSE = [0.06, 0.0, 0.0, 0.0, 0.09983341664682815, 0.0, 0.9950041652780258]
"""camera_pose_hand's default: 6 cm from the hand's axis, tilted 0.2 rad about its y axis (at the ready pose it looks
at the workspace, the fingers out of view)."""

SIM_NODE_DEFAULTS: dict[str, object] = {
    "depth_encoding": "32FC1", "camera_rate_hz": 5.0, "joint_state_rate_hz": 50.0,
    "image_topic": "/camera/depth/image_raw", "camera_info_topic": "/camera/depth/camera_info",
    "camera_pose_topic": "/camera/depth/pose", "joint_states_topic": "/joint_states",
    "arm_trajectory_topic": "/panda_arm_controller/joint_trajectory",
    "gripper_trajectory_topic": "/panda_hand_controller/joint_trajectory",
    "new_scene_service": "/sim/new_scene", "scene_status_service": "/sim/scene_status",
    "camera_frame": "camera_depth_optical_frame", "world_frame": "world", "workspace_frame": "workspace",
    "width": 640, "height": 480, "fx": 540.0, "fy": 540.0, "cx": 320.0, "cy": 240.0,
    "camera_radius_m": 0.6, "camera_polar_rad": math.pi / 3, "camera_azimuth_rad": 0.0,
    "camera_pose_W": None, "noise": True, "camera_file": "", "seed": 0, "object_set": "test", "num_objects": 5,
    "scene_type": "packed",
    "max_trajectory_duration_s": TrajectoryLimits.max_duration_s,
    "max_trajectory_points": TrajectoryLimits.max_points, "trajectory_chunk_s": TrajectoryLimits.chunk_s,
    "arm_action": ControllerConfig.arm_action, "gripper_action": ControllerConfig.gripper_action,
    "goal_tolerance_rad": ControllerConfig.goal_tolerance_rad,
    "path_tolerance_rad": ControllerConfig.path_tolerance_rad,
    "feedback_period_s": ControllerConfig.feedback_period_s,
    "gripper_allow_stalling": ControllerConfig.gripper_allow_stalling,
    "camera_mount": "fixed", "camera_hand_link": "panda_hand", "camera_pose_hand": EYE_IN_HAND_POSE,
    "abort_on_contact": CellConfig.abort_on_contact, "extra_camera_azimuths_rad": None,
}
"""Every sim_node parameter and its default, in declaration order (``camera_pose_W``, ``extra_camera_azimuths_rad``:
no default, a float list)."""
_FLOAT_LISTS = {"camera_pose_W": "[x, y, z, qx, qy, qz, qw] of the optical frame in world",
                "extra_camera_azimuths_rad": "further cameras: the camera turned by each angle about the workspace's "
                                             "vertical axis (pi: across it), as the benchmark's --extra-view-azimuths"}

_POSITIVE = ("camera_rate_hz", "joint_state_rate_hz", "max_trajectory_duration_s", "max_trajectory_points",
             "trajectory_chunk_s")


def declare_sim_parameters(node: Node) -> dict:
    """Declare sim_node's parameters on ``node`` and return their values; ``ValueError`` names a bad one."""
    values = {}
    for name, default in SIM_NODE_DEFAULTS.items():
        if name in _FLOAT_LISTS:  # a float list, no default: unset means "on the camera sphere" / "none"
            values[name] = declare(node, name, None, _FLOAT_LISTS[name], float_array=True) or []
        else:  # dynamic typing: an integer for a float parameter is accepted (bayesgrasp_ros.params)
            values[name] = declare(node, name, default)
    if values["depth_encoding"] not in DEPTH_ENCODINGS:
        raise ValueError(f"depth_encoding must be one of {DEPTH_ENCODINGS}, got {values['depth_encoding']!r}")
    if values["camera_mount"] not in ("fixed", "hand") or len(values["camera_pose_hand"]) != 7:
        raise ValueError("camera_mount must be 'fixed' or 'hand', camera_pose_hand 7 numbers")
    if values["camera_pose_W"] and len(values["camera_pose_W"]) != 7:
        raise ValueError("camera_pose_W needs 7 numbers [x, y, z, qx, qy, qz, qw] (or none)")
    if values["extra_camera_azimuths_rad"] and (values["camera_mount"] != "fixed" or
                                                not all(math.isfinite(a) for a in values["extra_camera_azimuths_rad"])):
        raise ValueError("extra_camera_azimuths_rad needs camera_mount 'fixed' and finite radians, got "
                         f"{values['extra_camera_azimuths_rad']}")
    for rate in _POSITIVE:
        if not values[rate] > 0:
            raise ValueError(f"{rate} must be > 0")
    return values
