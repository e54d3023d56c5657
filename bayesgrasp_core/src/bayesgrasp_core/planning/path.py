"""Joint-space path planning: :func:`plan_path` (the straight line if valid, else OMPL RRTConnect + simplification).

The planner works in a 7-D ``RealVectorStateSpace`` bounded by the shrunk joint limits, with a
:class:`~bayesgrasp_core.planning.collision.StateValidityChecker` as its validity checker (OMPL 2.x nanobind API).
``_OMPL_SEEDED`` records whether OMPL's global RNG was seeded in this process (OMPL accepts a seed only before
its first random number; see :attr:`PlanningConfig.ompl_rng_seed`).
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from .collision import StateValidityChecker
from .config import _NDOF, DEFAULT_CONFIG, PlanningConfig

_OMPL_SEEDED = False


def _plan_path(q_start: np.ndarray, q_goal: np.ndarray, checker: StateValidityChecker,
               config: PlanningConfig) -> tuple[Optional[list[np.ndarray]], str]:
    """(waypoints or None, reason). See :func:`plan_path`."""
    q_start = np.asarray(q_start, dtype=float).reshape(_NDOF)
    q_goal = np.asarray(q_goal, dtype=float).reshape(_NDOF)
    if not checker.is_valid(q_start):
        return None, f"the start configuration is invalid (collisions: {checker.collisions(q_start)})"
    if not checker.is_valid(q_goal):
        return None, f"the goal configuration is invalid (collisions: {checker.collisions(q_goal)})"
    if checker.motion_valid(q_start, q_goal):
        return [q_start, q_goal], ""

    import ompl.base as ob
    import ompl.geometric as og
    import ompl.util as ou

    ou.setLogLevel(ou.LogLevel.LOG_WARN)
    global _OMPL_SEEDED
    if not _OMPL_SEEDED:  # OMPL takes a global seed only before its first random number, i.e. once per process
        ou.RNG.setSeed(config.ompl_rng_seed)
        _OMPL_SEEDED = True
    space = ob.RealVectorStateSpace(_NDOF)
    bounds = ob.RealVectorBounds(_NDOF)
    for i in range(_NDOF):
        bounds.setLow(i, float(checker.lo[i]))
        bounds.setHigh(i, float(checker.hi[i]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(lambda s: checker.is_valid(np.array([s[i] for i in range(_NDOF)])))
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(config.validity_resolution_rad / space.getMaximumExtent())
    start, goal = space.allocState(), space.allocState()
    for i in range(_NDOF):
        start[i] = float(q_start[i])
        goal[i] = float(q_goal[i])
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(og.RRTConnect(si))
    status = ss.solve(config.plan_time_limit_s)
    if not (bool(status) and ss.haveExactSolutionPath()):
        return None, (f"no collision-free path found within {config.plan_time_limit_s:.1f} s "
                      f"({status.asString() if hasattr(status, 'asString') else status})")
    ss.simplifySolution(config.simplify_time_limit_s)
    path = ss.getSolutionPath()
    waypoints = [np.array([path.getState(k)[i] for i in range(_NDOF)]) for k in range(path.getStateCount())]
    waypoints[0], waypoints[-1] = q_start, q_goal
    if not checker.path_valid(waypoints):  # OMPL and we discretise alike; guard anyway
        return None, "the planner's path failed the re-check at the validity resolution"
    return waypoints, ""


def plan_path(q_start: np.ndarray, q_goal: np.ndarray, cloud_W: Optional[np.ndarray] = None,
              config: PlanningConfig = DEFAULT_CONFIG,
              checker: Optional[StateValidityChecker] = None) -> Optional[list[np.ndarray]]:
    """A collision-free joint-space path: the straight line if valid, else RRTConnect + simplification.

    Args:
        q_start: (7,) start, radians.
        q_goal: (7,) goal, radians.
        cloud_W: (N, 3) obstacle points in W (metres) or None; ignored when ``checker`` is given.
        config: planning settings.
        checker: a prebuilt :class:`StateValidityChecker` (reused across calls to save its construction).

    Returns:
        A list of (7,) waypoints from q_start to q_goal (straight segments between them are valid), or None.
    """
    checker = checker if checker is not None else StateValidityChecker(config, cloud_W)
    return _plan_path(q_start, q_goal, checker, config)[0]
