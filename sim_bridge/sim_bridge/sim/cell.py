"""The simulated cell as a real one behaves: a fixed camera, a Panda with its hand, a scene on the table (no ROS).

This is what the ROS bridge node wraps. It owns a :class:`~sim_bridge.sim.world.SimWorld` and a
:class:`~sim_bridge.sim.arm.PandaArm` (base ``panda_link0`` at ``T_W_base``, default the world origin; the
workspace lies in front of it, see :class:`~sim_bridge.sim.geometry.WorkspaceConfig`).

Grasp bookkeeping, as an operator would see it: closing the gripper counts a grasp attempt; the next arm motion
(the lift) decides whether it held: both fingers touch the same object with the opening above 10 % of the
maximum at the end of the motion. With ``remove_held_after_motion`` the held object is then taken out of the
scene (the robot "places it in a bin") and the gripper opens.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet as pb

from sim_bridge.sim.arm import PandaArm, PandaArmConfig, TrackingReport
from sim_bridge.sim.geometry import CameraIntrinsics, camera_pose_on_sphere
from sim_bridge.sim.world import DepthFrame, NoiseConfig, SceneConfig, SimWorld

__all__ = ["CellConfig", "SimCell"]


@dataclass
class CellConfig:
    """The cell: scene defaults, camera (intrinsics, pose), noise, arm."""

    scene: SceneConfig = field(default_factory=lambda: SceneConfig(object_set="test"))
    camera: CameraIntrinsics = field(default_factory=CameraIntrinsics)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    camera_radius_m: float = 0.6
    camera_polar_rad: float = math.pi / 3
    camera_azimuth_rad: float = 0.0
    T_WC: np.ndarray | None = None
    """Camera pose override (4, 4); None: on the sphere given by radius, polar and azimuth."""
    arm: PandaArmConfig = field(default_factory=PandaArmConfig)
    T_W_base: np.ndarray = field(default_factory=lambda: np.eye(4))
    gripper_close_time_s: float = 0.5
    """Simulated time given to a gripper command."""
    success_opening_fraction: float = 0.1
    remove_held_after_motion: bool = True


class SimCell:
    """The simulated cell (see the module docstring)."""

    def __init__(self, config: CellConfig | None = None, seed: int = 0) -> None:
        self.config = config if config is not None else CellConfig()
        self.world = SimWorld(seed=seed)
        cfg = self.config
        self.T_WC = cfg.T_WC if cfg.T_WC is not None else camera_pose_on_sphere(
            self.world.workspace, cfg.camera_radius_m, cfg.camera_polar_rad, cfg.camera_azimuth_rad)
        self.arm = PandaArm(self.world.client, cfg.T_W_base, cfg.arm)
        self.grasps_attempted = 0
        self.last_grasp_held = False
        self.last_grasp_object = ""
        self._grasp_pending = False

    def close(self) -> None:
        """Disconnect the simulator."""
        self.world.close()

    # ------------------------------------------------------------------------------------------------ scene
    def new_scene(self, scene: SceneConfig | None = None, seed: int | None = None) -> list[str]:
        """A new scene (the arm back at its ready pose, gripper open); returns the objects' names."""
        self.world.new_scene(scene if scene is not None else self.config.scene, seed=seed)
        self.arm = PandaArm(self.world.client, self.config.T_W_base, self.config.arm)
        self.grasps_attempted = 0
        self.last_grasp_held = False
        self.last_grasp_object = ""
        self._grasp_pending = False
        return self.remaining_objects()

    def remaining_objects(self) -> list[str]:
        """Names (URDF stems) of the objects in the workspace."""
        return [Path(o.urdf).stem for o in self.world.objects.values()]

    def render(self) -> DepthFrame:
        """One noisy depth frame from the fixed camera."""
        return self.world.render_depth(self.config.camera, self.T_WC, self.config.noise)

    # -------------------------------------------------------------------------------------------------- arm
    def joint_state(self) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Positions (9,), velocities (9,) and names of the 7 arm and 2 finger joints."""
        return self.arm.joint_state()

    def execute_arm(self, times_s: np.ndarray, positions: np.ndarray, velocities: np.ndarray | None) -> TrackingReport:
        """Follow an arm trajectory (raises ValueError on bad input), then settle the grasp bookkeeping."""
        report = self.arm.follow_trajectory(times_s, positions, velocities)
        if self._grasp_pending:
            held = self.holding()
            self._grasp_pending = False
            self.last_grasp_held = held >= 0
            self.last_grasp_object = Path(self.world.objects[held].urdf).stem if held >= 0 else ""
            if held >= 0 and self.config.remove_held_after_motion:
                self.world.remove_object(held)
                self.command_gripper(self.config.arm.gripper_max_width_m)
        self.world.remove_outside_workspace()
        return report

    def command_gripper(self, width_m: float) -> None:
        """Move the fingers to a total opening (m) and give them the close time; closing counts a grasp."""
        closing = width_m < self.arm.gripper_width() - 1e-3
        self.arm.set_gripper(width_m)
        self.arm.step(int(round(self.config.gripper_close_time_s / self.config.arm.dt_s)))
        if closing:
            self.grasps_attempted += 1
            self._grasp_pending = True

    def holding(self) -> int:
        """The object both fingers touch with the opening above the success threshold, or -1."""
        c = self.world.client
        touching = []
        for link in self.arm.finger_link_indices:
            bodies = {p[2] for p in pb.getContactPoints(bodyA=self.arm.body_id, linkIndexA=link, physicsClientId=c)}
            touching.append(bodies & set(self.world.objects))
        common = touching[0] & touching[1]
        opening_ok = self.arm.gripper_width() > self.config.success_opening_fraction * self.config.arm.gripper_max_width_m
        return min(common) if common and opening_ok else -1
