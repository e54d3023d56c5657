"""What the hand meets when a grasp collides on the approach: the benchmark's failed grasp replayed, its first contact
named (which hand link, and whether the body is the table, the object the grasp aimed at, or another object).

:func:`first_contact` rebuilds the round's scene from its seed, runs the free hand's trial (pre-grasp, straight
descent with the contact stop, :class:`~sim_bridge.sim.gripper.FrankaHand`) and classifies the contacts at the stop.
The *target* is the object nearest to the grasp point x (the TCP between the fingertips). Used by
:mod:`sim_bridge.sim.approach_ranking` on the first grasps of ``full`` that collided.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pybullet as pb

from bayesgrasp_core.frames import transform_points
from sim_bridge.sim.gripper import FrankaHand, grasp_pose_S
from sim_bridge.sim.harness import HarnessConfig
from sim_bridge.sim.world import SimWorld

__all__ = ["LINKS", "first_contact", "contact_census"]

LINKS = {-1: "palm", 0: "left finger", 1: "right finger"}
"""The free hand's links by pybullet index (the hand body is the base)."""
PROBE_RADIUS_M = 0.001
"""A tiny sphere at x: the object nearest to it is the target."""
NEAREST_SEARCH_M = 1.0


def _nearest_object(world: SimWorld, x_S: np.ndarray) -> int:
    c = world.client
    shape = pb.createCollisionShape(pb.GEOM_SPHERE, radius=PROBE_RADIUS_M, physicsClientId=c)
    x_W = transform_points(world.workspace.T_WS, x_S[None])[0]
    probe = pb.createMultiBody(0, shape, -1, x_W.tolist(), physicsClientId=c)
    try:
        distance = {o: min([p[8] for p in pb.getClosestPoints(o, probe, NEAREST_SEARCH_M, physicsClientId=c)]
                           or [np.inf]) for o in world.objects}
    finally:
        pb.removeBody(probe, physicsClientId=c)
    return min(distance, key=distance.get)


def first_contact(world: SimWorld, cfg: HarnessConfig, seed: int, x_S: np.ndarray, yaw_rad: float) -> str:
    """'<link>: <table | target | other object>' ('+'-joined when several) where the approach from the pre-grasp to
    the grasp (x_S (3,) m, yaw rad) first touches, on the round's first scene; 'no contact' if it does not."""
    world.new_scene(cfg.scene, seed=seed)
    hand = FrankaHand(world, cfg.gripper)
    try:
        x = np.asarray(x_S, dtype=float)
        T_grasp = grasp_pose_S(x, yaw_rad)
        T_pre = T_grasp.copy()
        T_pre[:3, 3] -= cfg.gripper.pregrasp_offset_m * T_grasp[:3, 2]
        hand.teleport(T_pre, cfg.gripper.max_opening_m)
        pb.performCollisionDetection(physicsClientId=world.client)
        if not hand.contacts():
            hand.move_linear(T_grasp, abort_on_contact=True)
        target = _nearest_object(world, x)
        kinds = {f"{LINKS.get(link, str(link))}: "
                 f"{'table' if body == world.table_id else 'target' if body == target else 'other object'}"
                 for link, body in hand.contacts()}
    finally:
        hand.close()
    return " + ".join(sorted(kinds)) if kinds else "no contact"


def contact_census(cfg: HarnessConfig, grasps: list[tuple[int, np.ndarray, float]]) -> dict[str, int]:
    """first_contact over (scene seed, x_S, yaw) grasps: how often each kind of contact stopped them."""
    world = SimWorld(seed=0)
    try:
        return dict(Counter(first_contact(world, cfg, seed, x, yaw) for seed, x, yaw in grasps).most_common())
    finally:
        world.close()
