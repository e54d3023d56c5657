r"""Fast grasp-trial labels: geometry where it decides the outcome, dynamics only where it must.

A dynamic trial (:meth:`FrankaHand.execute`, the VGN protocol) costs ~15 ms when the hand hits something on the
way down and ~130 ms when it closes and lifts. Most trials are decided before the close, so :class:`FastTrial`
labels them on the settled scene with the physics frozen, and runs dynamics only for the rest:

1. **pre-grasp**: the hand teleported to the pre-grasp with the fingers at full opening; d_pre = the smallest
   distance from the hand to any other body (pybullet closest-point queries, bodies pre-selected by the AABB of the
   whole approach). d_pre <= ``pregrasp_contact_m``: ``collision_at_pregrasp``.
2. **approach**: the hand teleported to every ``step_m`` step of the straight approach (the dynamic trial's own
   steps); d_app = the smallest distance on the way. d_app <= ``contact_m``: ``collision_on_approach``.
3. **between the fingers**: a probe box filling the closing volume (the space between the open fingers' inner
   faces, the fingers' width and length, measured from the hand's own collision meshes at start-up); no object
   within ``empty_margin_m`` of it: ``missed`` (the fingers close on nothing).
4. otherwise the **dynamic close and lift** from the grasp pose (reached by teleport: a free approach under
   abort-on-contact touches nothing, so it cannot have moved anything), read as soon as the outcome is decided
   (:class:`~sim_bridge.sim.gripper.EarlyStop`).

Approach distances in the **borderline band** (``contact_m``, ``free_m``] fall back to the whole dynamic trial:
the cut-offs are chosen by measuring agreement with the dynamic trial (``python -m
sim_bridge.sim.fastlabel``, docs/data_engine.md), not guessed.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
import pybullet as pb

from sim_bridge.sim.geometry import grasp_pose_S, make_transform, matrix_to_quat_xyzw, transform_points
from sim_bridge.sim.gripper import EarlyStop, FrankaHand, GraspOutcome, GraspResult, GripperConfig
from sim_bridge.sim.world import SimWorld

__all__ = ["FastLabelConfig", "LabelPath", "FastResult", "FastTrial", "labels_on_snapshot"]


@dataclass
class FastLabelConfig:
    """Cut-offs of the geometric labels (metres); see the module docstring."""

    pregrasp_contact_m: float = 0.001
    """At the pre-grasp a closest distance at or below this is a collision: the dynamic trial's own test reads
    pybullet's contact points, which it reports up to ~1 mm before touch (measured: 0.9 mm collided, 1.0 mm did not)."""
    contact_m: float = 0.0
    """On the approach a closest distance at or below this is a collision (negative = penetration) ..."""
    free_m: float = 0.001
    """Above this the hand is free; in (contact_m, free_m] the whole dynamic trial decides."""
    empty_margin_m: float = 0.002
    """No object this close to the closing volume: the fingers close on nothing."""
    query_m: float = 0.01
    """Search radius of the closest-point queries (larger distances read as +inf)."""
    early: EarlyStop = field(default_factory=EarlyStop)
    """When the dynamic close and lift may stop early."""
    solver_iterations: int = 20
    """Constraint-solver iterations of the dynamic close and lift (the world's own setting, 50, is restored after)."""


class LabelPath(str, enum.Enum):
    """How a fast label was decided."""

    PREGRASP = "geometric_pregrasp"
    APPROACH = "geometric_approach"
    EMPTY = "geometric_empty"
    DYNAMIC = "dynamic_close_lift"
    BORDERLINE = "dynamic_full_trial"


@dataclass
class FastResult:
    """A fast label: the trial's result, how it was decided, and the measured distances (m; inf = beyond query)."""

    result: GraspResult
    path: LabelPath
    d_pregrasp_m: float
    d_approach_m: float
    d_empty_m: float


class FastTrial:
    """Fast labels in one world with one hand. Build it BEFORE taking the snapshot the trials restore (it adds a
    probe body, and pybullet snapshots stay valid only while no body is added or removed)."""

    PROBE_PARK_S = np.array([0.15, 0.15, 2.0])
    """Where the probe waits (S, metres), far above everything."""

    def __init__(self, world: SimWorld, hand: FrankaHand, config: FastLabelConfig | None = None) -> None:
        self.world, self.hand = world, hand
        self.config = config if config is not None else FastLabelConfig()
        self._lower_E, self._upper_E = self._closing_volume_E()
        half = 0.5 * (self._upper_E - self._lower_E)
        c = world.client
        shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half.tolist(), physicsClientId=c)
        self.probe = pb.createMultiBody(0.0, shape, -1, self._probe_pose_W(make_transform(np.eye(3), self.PROBE_PARK_S))[0],
                                        physicsClientId=c)
        pb.setCollisionFilterGroupMask(self.probe, -1, 0, 0, physicsClientId=c)  # never touches anything in the sim

    def close(self) -> None:
        """Remove the probe from the world."""
        pb.removeBody(self.probe, physicsClientId=self.world.client)

    # ------------------------------------------------------------------------------------------- geometry
    def _closing_volume_E(self) -> tuple[np.ndarray, np.ndarray]:
        """Box between the open fingers' inner faces in the TCP frame E, (3,) lower and upper corners (m)."""
        hand, c = self.hand, self.world.client
        T_S_tcp = make_transform(np.eye(3), hand.park_S)
        hand.teleport(T_S_tcp, hand.config.max_opening_m)
        T_ES = np.linalg.inv(self.world.workspace.T_WS @ T_S_tcp)
        corners = []
        for j in hand.fingers:
            lo, hi = pb.getAABB(hand.body, j, physicsClientId=c)
            box = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
            corners.append(transform_points(T_ES, box))
        a, b = corners
        inner_y = sorted([a[:, 1].max() if a[:, 1].mean() < 0 else a[:, 1].min(),
                          b[:, 1].max() if b[:, 1].mean() < 0 else b[:, 1].min()])
        lower = np.array([min(a[:, 0].min(), b[:, 0].min()), inner_y[0], min(a[:, 2].min(), b[:, 2].min())])
        upper = np.array([max(a[:, 0].max(), b[:, 0].max()), inner_y[1], max(a[:, 2].max(), b[:, 2].max())])
        hand.park()
        return lower, upper

    def _probe_pose_W(self, T_S_tcp: np.ndarray) -> tuple[list[float], list[float]]:
        centre_E = 0.5 * (self._lower_E + self._upper_E)
        T = self.world.workspace.T_WS @ T_S_tcp @ make_transform(np.eye(3), centre_E)
        return T[:3, 3].tolist(), matrix_to_quat_xyzw(T[:3, :3]).tolist()

    def _place_hand(self, T_S_tcp: np.ndarray) -> None:
        """Put the hand's base at the TCP pose T_S_tcp (physics frozen: no constraint or motor update)."""
        T = self.hand._hand_pose_W(T_S_tcp)
        pb.resetBasePositionAndOrientation(self.hand.body, T[:3, 3].tolist(), matrix_to_quat_xyzw(T[:3, :3]).tolist(),
                                           physicsClientId=self.world.client)

    def _min_distance(self, body: int, others: list[int]) -> float:
        c, q = self.world.client, self.config.query_m
        best = math.inf
        for other in others:
            for p in pb.getClosestPoints(body, other, q, physicsClientId=c):
                best = min(best, p[8])
        return best

    def _bodies_near(self, T_a: np.ndarray, T_b: np.ndarray) -> list[int]:
        """Bodies (not the hand, not the probe) whose AABB meets the hand's swept between poses T_a and T_b."""
        c, hand = self.world.client, self.hand
        lows, highs = [], []
        for T in (T_a, T_b):
            hand.teleport(T, hand.config.max_opening_m)
            for link in (-1, *hand.fingers):
                lo, hi = pb.getAABB(hand.body, link, physicsClientId=c)
                lows.append(lo)
                highs.append(hi)
        q = self.config.query_m
        lo, hi = np.min(lows, axis=0) - q, np.max(highs, axis=0) + q
        found = pb.getOverlappingObjects(lo.tolist(), hi.tolist(), physicsClientId=c) or []
        return sorted({b for b, _ in found if b not in (hand.body, self.probe)})

    # -------------------------------------------------------------------------------------------- a trial
    def _poses(self, x_S: np.ndarray, yaw_rad: float) -> tuple[np.ndarray, np.ndarray]:
        T_grasp = grasp_pose_S(np.asarray(x_S, dtype=float), yaw_rad)
        T_pre = T_grasp.copy()
        T_pre[:3, 3] -= self.hand.config.pregrasp_offset_m * T_grasp[:3, 2]
        return T_pre, T_grasp

    def _sweep(self, T_pre: np.ndarray, T_grasp: np.ndarray, others: list[int], stop_at: float,
               stop_at_pregrasp: float) -> tuple[float, float]:
        """(d_pre, d_app): the hand's smallest distance to the others at the pre-grasp (stopping there if it is
        <= stop_at_pregrasp), and over the approach's steps (the grasp pose first: any step in contact decides, in
        whatever order), stopping once <= stop_at."""
        gcfg = self.hand.config
        self.hand.teleport(T_pre, gcfg.max_opening_m)
        d_pre = self._min_distance(self.hand.body, others)
        d_app = math.inf
        if d_pre <= stop_at_pregrasp:
            return d_pre, d_app
        n = max(1, int(math.ceil(gcfg.pregrasp_offset_m / gcfg.step_m)))
        T = T_grasp.copy()
        for i in range(n, 0, -1):
            T[:3, 3] = T_pre[:3, 3] + (T_grasp[:3, 3] - T_pre[:3, 3]) * (i / n)
            self._place_hand(T)
            d_app = min(d_app, self._min_distance(self.hand.body, others))
            if d_app <= stop_at:
                break
        return d_pre, d_app

    def _empty_distance(self, T_grasp: np.ndarray, others: list[int]) -> float:
        """Smallest distance from the closing volume at T_grasp to any object."""
        c = self.world.client
        pos, orn = self._probe_pose_W(T_grasp)
        pb.resetBasePositionAndOrientation(self.probe, pos, orn, physicsClientId=c)
        d = self._min_distance(self.probe, [b for b in others if b in self.world.objects])
        pos, orn = self._probe_pose_W(make_transform(np.eye(3), self.PROBE_PARK_S))
        pb.resetBasePositionAndOrientation(self.probe, pos, orn, physicsClientId=c)
        return d

    def measure(self, x_S: np.ndarray, yaw_rad: float) -> tuple[float, float, float]:
        """All three distances (d_pre, d_app, d_empty) of a trial without deciding (for choosing the cut-offs)."""
        T_pre, T_grasp = self._poses(x_S, yaw_rad)
        others = self._bodies_near(T_pre, T_grasp)
        d_pre, d_app = self._sweep(T_pre, T_grasp, others, -math.inf, -math.inf)
        return d_pre, d_app, self._empty_distance(T_grasp, others)

    def close_and_lift_at(self, x_S: np.ndarray, yaw_rad: float) -> GraspResult:
        """The fast dynamic part alone: teleport to the grasp pose, close and lift (early stop, fewer iterations)."""
        _, T_grasp = self._poses(x_S, yaw_rad)
        self.hand.teleport(T_grasp, self.hand.config.max_opening_m)
        return self._close_and_lift()

    def run(self, x_S: np.ndarray, yaw_rad: float) -> FastResult:
        """Label the trial h = (x_S, yaw) from the current world state (the caller restores its snapshot first)."""
        cfg, gcfg = self.config, self.hand.config
        T_pre, T_grasp = self._poses(x_S, yaw_rad)
        others = self._bodies_near(T_pre, T_grasp)
        d_pre, d_app = self._sweep(T_pre, T_grasp, others, cfg.contact_m, cfg.pregrasp_contact_m)
        d_empty = math.inf
        if d_pre <= cfg.pregrasp_contact_m:
            return FastResult(GraspResult(False, GraspOutcome.COLLISION_PREGRASP, -1, gcfg.max_opening_m),
                              LabelPath.PREGRASP, d_pre, d_app, d_empty)
        if d_app <= cfg.contact_m:
            return FastResult(GraspResult(False, GraspOutcome.COLLISION_APPROACH, -1, gcfg.max_opening_m),
                              LabelPath.APPROACH, d_pre, d_app, d_empty)
        if min(d_pre, d_app) <= cfg.free_m:
            return FastResult(self.hand.execute(x_S, yaw_rad, cfg.early), LabelPath.BORDERLINE, d_pre, d_app, d_empty)
        d_empty = self._empty_distance(T_grasp, others)
        if d_empty > cfg.empty_margin_m:
            return FastResult(GraspResult(False, GraspOutcome.MISSED, -1, 0.0), LabelPath.EMPTY, d_pre, d_app, d_empty)
        self.hand.teleport(T_grasp, gcfg.max_opening_m)
        return FastResult(self._close_and_lift(), LabelPath.DYNAMIC, d_pre, d_app, d_empty)

    def _close_and_lift(self) -> GraspResult:
        c = self.world.client
        default = pb.getPhysicsEngineParameters(physicsClientId=c)["numSolverIterations"]
        pb.setPhysicsEngineParameter(numSolverIterations=self.config.solver_iterations, physicsClientId=c)
        try:
            return self.hand.close_and_lift(self.config.early)
        finally:
            pb.setPhysicsEngineParameter(numSolverIterations=default, physicsClientId=c)


HAND_PARK_S = (0.15, 0.15, 1.5)
"""Where a labeller's own hand waits (S, metres): apart from the harness's hand."""


def labels_on_snapshot(world: SimWorld, h: np.ndarray, config: FastLabelConfig | None = None,
                       gripper: GripperConfig | None = None,
                       park_S: tuple[float, float, float] = HAND_PARK_S) -> Iterator[FastResult]:
    """Fast labels of grasps h (N, 4) = (x, y, z, yaw) in S (metres, radians), each from the world's current state
    (restored before every trial and after the last), with a hand and probe of its own that are removed at the end.
    Lazy: a caller may stop at the first success (wrap it in ``contextlib.closing`` to clean up at once)."""
    hand = FrankaHand(world, gripper if gripper is not None else GripperConfig(), park_S=np.array(park_S))
    fast = FastTrial(world, hand, config)
    hand.park()
    state = world.save_state()
    try:
        for row in h:
            world.restore_state(state)
            yield fast.run(row[:3], float(row[3]))
    finally:
        world.restore_state(state)
        fast.close()
        hand.close()
