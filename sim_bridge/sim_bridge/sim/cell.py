"""The simulated cell as a real one behaves: a fixed camera, a Panda with its hand, a scene on the table (no ROS).

This is what the ROS bridge node wraps. It owns a :class:`~sim_bridge.sim.world.SimWorld` and a
:class:`~sim_bridge.sim.arm.PandaArm` (base ``panda_link0`` at ``T_W_base``, default the world origin; the
workspace lies in front of it, see :class:`~sim_bridge.sim.geometry.WorkspaceConfig`).

Grasp bookkeeping, as an operator would see it: closing the gripper counts a grasp attempt; the next arm motion
(the lift) decides whether it held: both fingers touch the same object with the opening above 10 % of the
maximum at the end of the motion. With ``remove_held_after_motion`` the held object is then taken out of the
scene (the robot "places it in a bin") and the gripper opens.

Contact stop (``abort_on_contact``, on by default): the benchmark's protocol aborts the free hand's approach at its
first contact (:mod:`sim_bridge.sim.gripper`); the cell does the same for the arm. While no grasp is pending (the
gripper has not closed since the last lift), an arm motion stops at the first physics step in which any robot link
touches a body (an object, the table) that the robot did not touch when the motion began, and the trajectory goal
aborts with the link and the body. Bodies already touched at the start (an arm backing out of a contact) are not a
new contact. Off, the arm pushes through whatever it meets, as a robot with its collision reflexes set high would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet as pb

from sim_bridge.sim.arm import ContactStop, PandaArm, PandaArmConfig, TrackingReport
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
    abort_on_contact: bool = True
    """Stop an arm motion at a new contact while no grasp is pending (see the module docstring)."""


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
        self._touching_at_start: set[int] | None = None
        self.contact_stops = 0
        """Arm motions stopped by the contact stop since the last new scene."""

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
        self._touching_at_start = None
        self.contact_stops = 0
        return self.remaining_objects()

    def remaining_objects(self) -> list[str]:
        """Names (URDF stems) of the objects in the workspace."""
        return [Path(o.urdf).stem for o in self.world.objects.values()]

    def render(self, T_WC: np.ndarray | None = None) -> DepthFrame:
        """One noisy depth frame from the cell's camera, or from another camera of its intrinsics at T_WC (4, 4)."""
        return self.world.render_depth(self.config.camera, self.T_WC if T_WC is None else T_WC, self.config.noise)

    # -------------------------------------------------------------------------------------------------- arm
    def joint_state(self) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Positions (9,), velocities (9,) and names of the 7 arm and 2 finger joints."""
        return self.arm.joint_state()

    def begin_arm_motion(self) -> None:
        """A new arm motion starts: the bodies the robot touches now are not a new contact for the contact stop."""
        self._touching_at_start = {body for _, body in self.arm.contacts()}

    def execute_arm(self, times_s: np.ndarray, positions: np.ndarray, velocities: np.ndarray | None,
                    final: bool = True) -> TrackingReport:
        """Follow an arm trajectory, or one slice of it (``final=False``: the motion goes on with the next call),
        then, after the final slice, settle the grasp bookkeeping.

        Raises:
            ValueError: on bad input (nothing moved).
            ContactStop: when the contact stop ended the motion (the arm holds there).
        """
        if self._touching_at_start is None:
            self.begin_arm_motion()
        stop = self._new_contact if self.config.abort_on_contact and not self._grasp_pending else None
        try:
            report = self.arm.follow_trajectory(times_s, positions, velocities, stop_check=stop)
        except ContactStop:
            self._touching_at_start = None
            self.contact_stops += 1
            self.world.remove_outside_workspace()
            raise
        if not final:
            return report
        self._touching_at_start = None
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

    def _new_contact(self) -> str | None:
        """'contact stop: <link> touched <body>' for the first contact with a body not touched at the motion's start."""
        for link, body in self.arm.contacts():
            if body not in self._touching_at_start:
                return f"contact stop: {link} touched {self._body_name(body)}"
        return None

    def _body_name(self, body: int) -> str:
        if body == self.world.table_id:
            return "the table"
        obj = self.world.objects.get(body)
        return f"object {Path(obj.urdf).stem}" if obj is not None else f"body {body}"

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
