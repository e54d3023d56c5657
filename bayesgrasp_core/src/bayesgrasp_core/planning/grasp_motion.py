"""The grasp motion: :class:`GraspMotion`, :func:`top_down_grasp_pose` and :func:`plan_grasp_motion`.

:func:`plan_grasp_motion` chains the other modules for one grasp pose: one
:class:`~bayesgrasp_core.planning.collision.StateValidityChecker` (the cloud ignored near the grasp for the hand),
IK for pre-grasp, grasp and lift, a path current -> pre-grasp, checked straight approach and lift segments, and
Ruckig timing of the three segments. Planning failures are not raised: they come back as ``success=False`` with a
``reason``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from .collision import StateValidityChecker
from .config import _NDOF, DEFAULT_CONFIG, PlanningConfig
from .kinematics import solve_ik
from .path import _plan_path
from .timing import Trajectory, time_parametrize


@dataclass
class GraspMotion:
    """Result of :func:`plan_grasp_motion`.

    Attributes:
        success: all stages succeeded.
        reason: why not ("" on success).
        q_pregrasp / q_grasp / q_lift: (7,) IK solutions, radians (None when not reached).
        approach_path: (7,) waypoints from q_current to q_pregrasp (None when not planned).
        to_pregrasp / approach / lift: the three time-parametrized segments (None when not reached).
        timings_s: seconds per stage ("ik_pregrasp", "ik_grasp", "ik_lift", "checker", "plan_pregrasp",
            "check_approach", "check_lift", "time_parametrize", "total").
    """

    success: bool
    reason: str = ""
    q_pregrasp: Optional[np.ndarray] = None
    q_grasp: Optional[np.ndarray] = None
    q_lift: Optional[np.ndarray] = None
    approach_path: Optional[list[np.ndarray]] = None
    to_pregrasp: Optional[Trajectory] = None
    approach: Optional[Trajectory] = None
    lift: Optional[Trajectory] = None
    timings_s: dict[str, float] = field(default_factory=dict)


def top_down_grasp_pose(position_W: Sequence[float], yaw_rad: float) -> np.ndarray:
    """(4, 4) TCP pose in W with R = Rz(yaw) Rx(pi) (approach straight down) at ``position_W`` (3,) metres."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])  # Rz(yaw) @ diag(1, -1, -1)
    T[:3, 3] = position_W
    return T


def plan_grasp_motion(q_current: np.ndarray, T_W_grasp: np.ndarray, cloud_W: Optional[np.ndarray] = None,
                      config: PlanningConfig = DEFAULT_CONFIG) -> GraspMotion:
    """Pre-grasp, grasp and lift for a grasp pose: IK, a collision-free path, straight approach/lift, timing.

    The pre-grasp is the grasp moved ``pregrasp_offset_m`` back along the approach axis (TCP -z; +z_W for a
    top-down grasp); the lift is the grasp moved ``lift_m`` up along +z_W, same orientation. IK is seeded in chain
    (q_current -> pre-grasp -> grasp -> lift) and its solutions must be collision-free. current -> pre-grasp is
    :func:`plan_path`; pre-grasp -> grasp and grasp -> lift are straight joint-space lines, checked. Near the grasp
    the cloud is ignored for the hand and fingers (see the package docstring); the grasped object is not modelled
    during the lift.

    Args:
        q_current: (7,) current joints, radians.
        T_W_grasp: (4, 4) grasp TCP pose in W, metres.
        cloud_W: (N, 3) obstacle points in W (the scene, grasped object included), or None.
        config: planning settings.

    Returns:
        :class:`GraspMotion`; ``success=False`` with ``reason`` on any failure (nothing is raised for planning
        failures).
    """
    t_total = time.perf_counter()
    timings: dict[str, float] = {}
    T_grasp = np.asarray(T_W_grasp, dtype=float)
    T_pre = T_grasp.copy()
    T_pre[:3, 3] -= config.pregrasp_offset_m * T_grasp[:3, 2]
    T_lift = T_grasp.copy()
    T_lift[2, 3] += config.lift_m
    out = GraspMotion(success=False, timings_s=timings)

    def fail(reason: str) -> GraspMotion:
        out.reason = reason
        timings["total"] = time.perf_counter() - t_total
        return out

    t0 = time.perf_counter()
    checker = StateValidityChecker(config, cloud_W, ignore_center_W=T_grasp[:3, 3])
    timings["checker"] = time.perf_counter() - t0
    q_current = np.asarray(q_current, dtype=float).reshape(_NDOF)
    if not checker.is_valid(q_current):
        return fail(f"the current configuration is invalid (collisions: {checker.collisions(q_current)})")

    seed = q_current
    solutions = []
    for name, T in (("pre-grasp", T_pre), ("grasp", T_grasp), ("lift", T_lift)):
        t0 = time.perf_counter()
        ik = solve_ik(T, seed, config, is_valid=checker.is_valid)
        timings[f"ik_{name.replace('-', '')}"] = time.perf_counter() - t0
        if not ik.success:
            return fail(f"IK failed for the {name}: {ik.reason}")
        solutions.append(ik.q)
        seed = ik.q
    out.q_pregrasp, out.q_grasp, out.q_lift = solutions

    t0 = time.perf_counter()
    path, reason = _plan_path(q_current, out.q_pregrasp, checker, config)
    timings["plan_pregrasp"] = time.perf_counter() - t0
    if path is None:
        return fail(f"no path to the pre-grasp: {reason}")
    out.approach_path = path
    for key, label, a, b in (("check_approach", "pre-grasp -> grasp", out.q_pregrasp, out.q_grasp),
                             ("check_lift", "grasp -> lift", out.q_grasp, out.q_lift)):
        t0 = time.perf_counter()
        ok = checker.motion_valid(a, b)
        timings[key] = time.perf_counter() - t0
        if not ok:
            return fail(f"the straight {label} segment is in collision")

    t0 = time.perf_counter()
    out.to_pregrasp = Trajectory(*time_parametrize(np.asarray(path), config))
    out.approach = Trajectory(*time_parametrize(np.stack([out.q_pregrasp, out.q_grasp]), config))
    out.lift = Trajectory(*time_parametrize(np.stack([out.q_grasp, out.q_lift]), config))
    timings["time_parametrize"] = time.perf_counter() - t0
    out.success = True
    timings["total"] = time.perf_counter() - t_total
    return out
