"""The free-floating Franka hand's body and its motion primitives (the trial is :mod:`sim_bridge.sim.gripper`).

The hand (pybullet_data's Franka meshes: ``hand.obj``, two ``finger.obj``) is a free body held by a fixed
constraint whose pose is moved; its TCP is ``tcp_offset_m`` (0.105 m) along the hand's z axis (Franka's
``panda_grasptarget``), between the fingertips. Poses are of the TCP in the workspace frame S (4, 4), metres.
Primitives: teleport (at rest, with an opening), park, command an opening, read the opening, list contacts, and move
the TCP in a straight line in ``step_m`` steps at ``speed_m_s`` (optionally aborting on contact).
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb

from sim_bridge.sim.geometry import make_transform, matrix_to_quat_xyzw
from sim_bridge.sim.world import SIM_TIME_STEP_S, SimWorld

__all__ = ["GripperConfig", "FreeHand"]

_HAND_URDF = """<?xml version="1.0"?>
<robot name="franka_hand">
  <link name="panda_hand">
    <inertial><origin xyz="0 0 0"/><mass value="0.81"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="{mesh}/visual/hand.obj"/></geometry></visual>
    <collision><geometry><mesh filename="{mesh}/collision/hand.obj"/></geometry></collision>
  </link>
  <link name="panda_leftfinger">
    <contact><lateral_friction value="{friction}"/><spinning_friction value="0.1"/></contact>
    <inertial><origin xyz="0 0.01 0.02"/><mass value="0.1"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><geometry><mesh filename="{mesh}/visual/finger.obj"/></geometry></visual>
    <collision><geometry><mesh filename="{mesh}/collision/finger.obj"/></geometry></collision>
  </link>
  <link name="panda_rightfinger">
    <contact><lateral_friction value="{friction}"/><spinning_friction value="0.1"/></contact>
    <inertial><origin xyz="0 -0.01 0.02"/><mass value="0.1"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin rpy="0 0 3.14159265359"/><geometry><mesh filename="{mesh}/visual/finger.obj"/></geometry></visual>
    <collision><origin rpy="0 0 3.14159265359"/><geometry><mesh filename="{mesh}/collision/finger.obj"/></geometry></collision>
  </link>
  <joint name="panda_finger_joint1" type="prismatic">
    <parent link="panda_hand"/><child link="panda_leftfinger"/><origin xyz="0 0 0.0584"/><axis xyz="0 1 0"/>
    <limit effort="20" lower="0.0" upper="0.04" velocity="0.2"/>
  </joint>
  <joint name="panda_finger_joint2" type="prismatic">
    <parent link="panda_hand"/><child link="panda_rightfinger"/><origin xyz="0 0 0.0584"/><axis xyz="0 -1 0"/>
    <limit effort="20" lower="0.0" upper="0.04" velocity="0.2"/>
  </joint>
</robot>
"""


@dataclass
class GripperConfig:
    """The Franka hand and the trial motions (defaults: the VGN protocol)."""

    max_opening_m: float = 0.08
    """Full opening (0.04 m per finger)."""
    finger_depth_m: float = 0.05
    """Length of the fingers' grasping surface."""
    tcp_offset_m: float = 0.105
    """TCP distance from the hand frame along its z axis."""
    pregrasp_offset_m: float = 0.05
    """Pre-grasp distance back along the approach."""
    lift_m: float = 0.10
    """Lift height after closing."""
    step_m: float = 0.002
    """Linear motion step."""
    speed_m_s: float = 0.10
    """Linear motion speed."""
    close_time_s: float = 0.5
    """Time given to close."""
    finger_force_n: float = 20.0
    """Force limit of each finger."""
    constraint_force_n: float = 300.0
    """Force limit of the constraint that moves the hand."""
    success_opening_fraction: float = 0.1
    """After the lift the opening must exceed this fraction of max_opening."""
    abort_on_contact: bool = True
    """Abort the approach as soon as the hand touches anything."""
    finger_friction: float = 1.0
    """Lateral friction of the fingers."""



class FreeHand:
    """The free-floating hand in a SimWorld and its motion primitives (teleport, park, finger command, straight
    TCP moves, contact queries). Loaded once per scene; :class:`sim_bridge.sim.gripper.FrankaHand` adds the trial."""

    PARK_S = np.array([0.15, 0.15, 1.0])
    """Where the hand waits, far above the workspace (S, metres)."""

    def __init__(self, world: SimWorld, config: GripperConfig | None = None, park_S: np.ndarray | None = None) -> None:
        import pybullet_data

        self.park_S = np.asarray(park_S if park_S is not None else self.PARK_S, dtype=float)
        """Where this hand waits (a second hand in the same world needs another place)."""
        self.world = world
        self.config = config if config is not None else GripperConfig()
        mesh_dir = Path(pybullet_data.getDataPath()) / "franka_panda" / "meshes"
        urdf_text = _HAND_URDF.format(mesh=mesh_dir.as_posix(), friction=self.config.finger_friction)
        self._tmp = tempfile.TemporaryDirectory(prefix="bayesgrasp_hand_")
        urdf = Path(self._tmp.name) / "franka_hand.urdf"
        urdf.write_text(urdf_text)
        c = world.client
        T_W_hand = self._hand_pose_W(make_transform(np.eye(3), self.park_S))
        pos, orn = T_W_hand[:3, 3], matrix_to_quat_xyzw(T_W_hand[:3, :3])
        self.body = pb.loadURDF(str(urdf), pos.tolist(), orn.tolist(), physicsClientId=c)
        self.constraint = pb.createConstraint(self.body, -1, -1, -1, pb.JOINT_FIXED, [0, 0, 0], [0, 0, 0],
                                              pos.tolist(), childFrameOrientation=orn.tolist(), physicsClientId=c)
        pb.changeConstraint(self.constraint, maxForce=self.config.constraint_force_n, physicsClientId=c)
        self.fingers = (0, 1)
        self._T_S_tcp = make_transform(np.eye(3), self.park_S)

    def close(self) -> None:
        """Remove the hand from the world."""
        pb.removeConstraint(self.constraint, physicsClientId=self.world.client)
        pb.removeBody(self.body, physicsClientId=self.world.client)
        self._tmp.cleanup()

    def _hand_pose_W(self, T_S_tcp: np.ndarray) -> np.ndarray:
        T_tcp_hand = make_transform(np.eye(3), np.array([0.0, 0.0, -self.config.tcp_offset_m]))
        return self.world.workspace.T_WS @ T_S_tcp @ T_tcp_hand

    def _set_constraint(self, T_S_tcp: np.ndarray) -> None:
        T = self._hand_pose_W(T_S_tcp)
        pb.changeConstraint(self.constraint, T[:3, 3].tolist(), matrix_to_quat_xyzw(T[:3, :3]).tolist(),
                            maxForce=self.config.constraint_force_n, physicsClientId=self.world.client)

    def teleport(self, T_S_tcp: np.ndarray, opening_m: float) -> None:
        """Put the TCP at T_S_tcp (4, 4) with the given opening, at rest."""
        c = self.world.client
        T = self._hand_pose_W(T_S_tcp)
        pb.resetBasePositionAndOrientation(self.body, T[:3, 3].tolist(), matrix_to_quat_xyzw(T[:3, :3]).tolist(),
                                           physicsClientId=c)
        pb.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        for j in self.fingers:
            pb.resetJointState(self.body, j, 0.5 * opening_m, physicsClientId=c)
        self._set_constraint(T_S_tcp)
        self._command_opening(opening_m)
        self._T_S_tcp = T_S_tcp.copy()

    def park(self) -> None:
        """Move the hand out of the way (far above the workspace)."""
        self.teleport(make_transform(np.eye(3), self.park_S), self.config.max_opening_m)

    def _command_opening(self, opening_m: float) -> None:
        for j in self.fingers:
            pb.setJointMotorControl2(self.body, j, pb.POSITION_CONTROL, targetPosition=0.5 * opening_m,
                                     force=self.config.finger_force_n, physicsClientId=self.world.client)

    def opening_m(self) -> float:
        """Current distance between the fingers."""
        return sum(pb.getJointState(self.body, j, physicsClientId=self.world.client)[0] for j in self.fingers)

    def contacts(self) -> list[tuple[int, int]]:
        """(hand link, other body) of every current contact of the hand."""
        pts = pb.getContactPoints(bodyA=self.body, physicsClientId=self.world.client)
        return [(p[3], p[2]) for p in pts if p[2] != self.body]

    def move_linear(self, T_S_target: np.ndarray, abort_on_contact: bool,
                    after_step: Callable[[np.ndarray], bool] | None = None) -> bool:
        """Move the TCP in a straight line to the target in ``step_m`` steps; False if aborted on contact, or when
        ``after_step(T_S_tcp)`` (called after each step's physics) returns True."""
        cfg = self.config
        start = self._T_S_tcp[:3, 3].copy()
        delta = T_S_target[:3, 3] - start
        n = max(1, int(math.ceil(np.linalg.norm(delta) / cfg.step_m)))
        substeps = max(1, int(round(cfg.step_m / cfg.speed_m_s / SIM_TIME_STEP_S)))
        T = T_S_target.copy()
        for i in range(1, n + 1):
            T[:3, 3] = start + delta * (i / n)
            self._set_constraint(T)
            for _ in range(substeps):
                self.world.step()
                if abort_on_contact and self.contacts():
                    self._T_S_tcp = T.copy()
                    return False
            self._T_S_tcp = T.copy()
            if after_step is not None and after_step(T):
                return False
        return True
