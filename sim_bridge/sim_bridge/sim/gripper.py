"""The free-floating Franka hand and one grasp trial, as VGN executes it (Breyer et al. 2020).

The hand (pybullet_data's Franka meshes: ``hand.obj``, two ``finger.obj``) is a free body held by a fixed
constraint whose pose is moved; its TCP is 0.105 m along the hand's z axis (Franka's ``panda_grasptarget``),
between the fingertips. A 4-DoF grasp h = (x_S, theta) places the TCP at x_S with R_SE = Rz(theta) Rx(pi).

Trial: teleport to the pre-grasp (5 cm back along the approach, i.e. above), open; fail if the hand touches
anything there; move straight to the grasp in 2 mm steps at 0.1 m/s, **abort on contact** (configurable); close
(position targets 0, force-limited) for 0.5 s; lift 10 cm straight up. Success iff both fingers touch the same
object and the opening is above 10 % of the maximum (0.08 m). Outcomes are labelled for failure analysis.
"""

from __future__ import annotations

import enum
import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb

from sim_bridge.sim.geometry import grasp_pose_S, make_transform, matrix_to_quat_xyzw
from sim_bridge.sim.world import SIM_TIME_STEP_S, SimWorld

__all__ = ["GripperConfig", "GraspOutcome", "GraspResult", "EarlyStop", "FrankaHand"]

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


class GraspOutcome(str, enum.Enum):
    """Why a trial ended."""

    SUCCESS = "success"
    COLLISION_PREGRASP = "collision_at_pregrasp"
    COLLISION_APPROACH = "collision_on_approach"
    MISSED = "missed"  # closed on nothing (or on one finger only)
    SLIPPED = "slipped"  # held after closing, lost during the lift


@dataclass
class EarlyStop:
    """When a fast trial may read its outcome before the protocol's full close and lift (the defaults: measured
    against the full trial on the dynamic path's trials, no loss of agreement; ``python -m
    sim_bridge.sim.label_agreement`` measures the whole fast label, docs/data_engine.md).

    Counted in lift steps (``GripperConfig.step_m`` each) unless named otherwise."""

    finger_still_m_s: float = 0.005
    """The close ends once both fingers move slower than this ..."""
    still_steps: int = 6
    """... for this many physics steps (1/240 s each)."""
    clear_height_m: float = 0.01
    """A grasp counts as held once lifted this far ..."""
    clear_steps: int = 3
    """... with the object touching nothing but the hand for this many lift steps."""
    lost_steps: int = 3
    """A grasp counts as lost after this many lift steps with no object between both fingers."""


@dataclass
class GraspResult:
    """A trial's outcome: success flag, outcome label, the held object's body id (or -1), final opening (m)."""

    success: bool
    outcome: GraspOutcome
    object_id: int
    opening_m: float


class FrankaHand:
    """The free-floating hand in a SimWorld. Loaded once per scene; trials reuse it (state snapshots stay valid)."""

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

    # --------------------------------------------------------------------------------------------- motions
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

    # ----------------------------------------------------------------------------------------------- trial
    def execute(self, x_S: np.ndarray, yaw_rad: float, early: EarlyStop | None = None) -> GraspResult:
        """Run one grasp trial at h = (x_S, yaw) from the current world state (see the module docstring); with
        ``early``, the close and lift stop once the outcome is decided (:meth:`close_and_lift`)."""
        cfg = self.config
        T_grasp = grasp_pose_S(np.asarray(x_S, dtype=float), yaw_rad)
        approach_S = T_grasp[:3, 2]  # the TCP's z axis, pointing into the grasp
        T_pre = T_grasp.copy()
        T_pre[:3, 3] -= cfg.pregrasp_offset_m * approach_S
        self.teleport(T_pre, cfg.max_opening_m)
        pb.performCollisionDetection(physicsClientId=self.world.client)
        if self.contacts():
            return GraspResult(False, GraspOutcome.COLLISION_PREGRASP, -1, cfg.max_opening_m)
        if not self.move_linear(T_grasp, cfg.abort_on_contact):
            return GraspResult(False, GraspOutcome.COLLISION_APPROACH, -1, self.opening_m())
        return self.close_and_lift(early)

    def close_and_lift(self, early: EarlyStop | None = None) -> GraspResult:
        """Close at the current pose, lift straight up, and judge the grasp (the trial after a free approach).

        With ``early`` the outcome is read as soon as it is decided (see :class:`EarlyStop`); without, the close
        runs its full ``close_time_s`` and the lift its full ``lift_m``, as the VGN protocol does.
        """
        cfg = self.config
        self._command_opening(0.0)
        close_steps = int(cfg.close_time_s / SIM_TIME_STEP_S)
        if early is None:
            self.world.step(close_steps)
        else:
            self._close_until_still(close_steps, early)
        held_before = self._held_object()
        if early is not None and self.opening_m() <= cfg.success_opening_fraction * cfg.max_opening_m:
            # the fingers only close further during the lift: the opening test fails whatever happens next
            return self._failure(held_before)
        T_lift = self._T_S_tcp.copy()
        T_lift[2, 3] += cfg.lift_m
        if early is None:
            self.move_linear(T_lift, abort_on_contact=False)
        else:
            decided = self._lift_until_decided(T_lift, early)
            if decided is not None:
                return decided if decided.success else self._failure(held_before)
        held = self._held_object()
        opening = self.opening_m()
        if held >= 0 and opening > cfg.success_opening_fraction * cfg.max_opening_m:
            return GraspResult(True, GraspOutcome.SUCCESS, held, opening)
        return self._failure(held_before)

    def _failure(self, held_before: int) -> GraspResult:
        outcome = GraspOutcome.SLIPPED if held_before >= 0 else GraspOutcome.MISSED
        return GraspResult(False, outcome, -1, self.opening_m())

    def _close_until_still(self, max_steps: int, early: EarlyStop) -> None:
        """Step the closing fingers until both have been still for ``early.still_steps`` steps (or max_steps)."""
        still = 0
        c = self.world.client
        for _ in range(max_steps):
            self.world.step()
            speeds = [abs(pb.getJointState(self.body, j, physicsClientId=c)[1]) for j in self.fingers]
            still = still + 1 if max(speeds) < early.finger_still_m_s else 0
            if still >= early.still_steps:
                return

    def _lift_until_decided(self, T_lift: np.ndarray, early: EarlyStop) -> GraspResult | None:
        """Lift in the trial's steps, stopping once the outcome is decided: the object held clear of everything
        else for ``early.clear_steps`` steps above ``early.clear_height_m`` (success), or no object held by both
        fingers for ``early.lost_steps`` steps (failure). None when the lift ran to its end undecided."""
        cfg = self.config
        start = self._T_S_tcp[:3, 3].copy()
        counts = {"clear": 0, "lost": 0}
        decided: list[GraspResult] = []

        def judge(T: np.ndarray) -> bool:
            held = self._held_object()
            counts["lost"] = counts["lost"] + 1 if held < 0 else 0
            if counts["lost"] >= early.lost_steps:
                decided.append(GraspResult(False, GraspOutcome.SLIPPED, -1, self.opening_m()))
                return True
            lifted = np.linalg.norm(T[:3, 3] - start) >= early.clear_height_m
            counts["clear"] = counts["clear"] + 1 if held >= 0 and lifted and self._touches_only_hand(held) else 0
            if counts["clear"] >= early.clear_steps:
                opening = self.opening_m()
                held_ok = opening > cfg.success_opening_fraction * cfg.max_opening_m
                decided.append(GraspResult(held_ok, GraspOutcome.SUCCESS if held_ok else GraspOutcome.SLIPPED,
                                           held if held_ok else -1, opening))
                return True
            return False

        self.move_linear(T_lift, abort_on_contact=False, after_step=judge)
        return decided[0] if decided else None

    def _touches_only_hand(self, body: int) -> bool:
        """Whether every contact of the body is with the hand."""
        pts = pb.getContactPoints(bodyA=body, physicsClientId=self.world.client)
        return all(p[2] == self.body for p in pts)

    def _held_object(self) -> int:
        """The object body both fingers touch, or -1."""
        c = self.world.client
        touching = []
        for j in self.fingers:
            bodies = {p[2] for p in pb.getContactPoints(bodyA=self.body, linkIndexA=j, physicsClientId=c)}
            touching.append(bodies & set(self.world.objects))
        common = touching[0] & touching[1]
        return min(common) if common else -1

