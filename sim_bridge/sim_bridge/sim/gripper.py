"""The free-floating Franka hand and one grasp trial, as VGN executes it (Breyer et al. 2020).

The hand (pybullet_data's Franka meshes: ``hand.obj``, two ``finger.obj``) is a free body held by a fixed
constraint whose pose is moved; its TCP is 0.105 m along the hand's z axis (Franka's ``panda_grasptarget``),
between the fingertips. A 4-DoF grasp h = (x_S, theta) places the TCP at x_S with R_SE = Rz(theta) Rx(pi).

Trial: teleport to the pre-grasp (5 cm back along the approach, i.e. above), open; fail if the hand touches
anything there; move straight to the grasp in 2 mm steps at 0.1 m/s, **abort on contact** (configurable); close
(position targets 0, force-limited) for 0.5 s; lift 10 cm straight up. Success iff both fingers touch the same
object and the opening is above 10 % of the maximum (0.08 m). Outcomes are labelled for failure analysis.

The hand's body, its configuration and motion primitives are :mod:`sim_bridge.sim.hand_motion`
(:class:`~sim_bridge.sim.hand_motion.FreeHand`); this module adds the trial and its outcome logic.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from sim_bridge.sim.geometry import grasp_pose_S, invert_transform, transform_points
from sim_bridge.sim.hand_motion import FreeHand, GripperConfig
from sim_bridge.sim.world import SIM_TIME_STEP_S

__all__ = ["GripperConfig", "GraspOutcome", "GraspResult", "EarlyStop", "FrankaHand", "TOUCHED_KINDS"]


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


TOUCHED_KINDS = ("table", "target", "other object")
"""What a collision outcome's hand touched (:attr:`GraspResult.touched`): the table; the target, an object whose
axis-aligned bounding box holds the grasp point in x and y (a diagnostic: a long object lying diagonally holds more
than itself); or another object."""


@dataclass
class GraspResult:
    """A trial's outcome: success flag, outcome label, the held object's body id (or -1), final opening (m), and for
    a collision outcome what the hand touched (a sorted tuple of ``TOUCHED_KINDS``; empty otherwise)."""

    success: bool
    outcome: GraspOutcome
    object_id: int
    opening_m: float
    touched: tuple[str, ...] = ()
    contact_S: np.ndarray | None = None
    """For a collision outcome, the mean of the hand's contact points with what it touched (3,), metres in S."""


class FrankaHand(FreeHand):
    """The free-floating hand in a SimWorld with the grasp trial (:meth:`execute`, :meth:`close_and_lift`) and its
    outcome logic. Loaded once per scene; trials reuse it (state snapshots stay valid). The body and the motion
    primitives are :class:`~sim_bridge.sim.hand_motion.FreeHand`'s."""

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
            return GraspResult(False, GraspOutcome.COLLISION_PREGRASP, -1, cfg.max_opening_m, self.touched(x_S),
                               self.contact_point_S())
        if not self.move_linear(T_grasp, cfg.abort_on_contact):
            return GraspResult(False, GraspOutcome.COLLISION_APPROACH, -1, self.opening_m(), self.touched(x_S),
                               self.contact_point_S())
        return self.close_and_lift(early)

    def contact_point_S(self) -> np.ndarray | None:
        """The mean of the hand's current contact points with other bodies (3,), metres in S; None without one."""
        points_W = [p[5] for p in pb.getContactPoints(bodyA=self.body, physicsClientId=self.world.client)
                    if p[2] != self.body]
        if not points_W:
            return None
        T_SW = invert_transform(self.world.workspace.T_WS)
        return transform_points(T_SW, np.asarray(points_W, dtype=float)).mean(axis=0)

    def touched(self, grasp_S: np.ndarray) -> tuple[str, ...]:
        """What the hand touches now, of ``TOUCHED_KINDS`` (sorted; empty when nothing); the target by the grasp
        point ``grasp_S`` (3,), metres in S."""
        grasp_W = transform_points(self.world.workspace.T_WS, np.asarray(grasp_S, dtype=float)[None])[0]
        kinds = set()
        for body in {body for _link, body in self.contacts()}:
            if body == self.world.table_id:
                kinds.add("table")
                continue
            low_W, high_W = (np.asarray(v) for v in pb.getAABB(body, physicsClientId=self.world.client))
            holds = bool(np.all(low_W[:2] <= grasp_W[:2]) and np.all(grasp_W[:2] <= high_W[:2]))
            kinds.add("target" if holds else "other object")
        return tuple(sorted(kinds))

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
