"""planner_node's checks of what arrives from outside: an ExecuteGrasp candidate (a top-down orientation, a finite
position) and the obstacle cloud (finite points in the workspace frame, at most ``max_cloud_points``). Each check
raises ValueError with the reason, which the node answers (candidates) or logs (clouds)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bayesgrasp_ros.conversions import ScoredGrasp

__all__ = ["PlannerLimits", "check_orientation", "check_candidate", "check_cloud"]


@dataclass(frozen=True)
class PlannerLimits:
    max_execute_candidates: int = 64
    """Candidates per ExecuteGrasp request (each costs an IK and a path search)."""
    max_cloud_points: int = 65_536
    """Points of an obstacle cloud (segmentation_node sends 2048)."""
    max_abs_position_m: float = 10.0
    """A candidate farther than this from the workspace origin on any axis is refused before IK."""
    cloud_frames: tuple[str, ...] = ("", "workspace")
    quaternion_norm_tolerance: float = 0.01
    """A candidate's orientation must be a unit quaternion within this."""


def check_orientation(x: float, y: float, z: float, w: float, limits: PlannerLimits) -> None:
    """Raises ValueError unless (x, y, z, w) is a finite unit quaternion (the top-down form is checked next)."""
    values = (x, y, z, w)
    norm = math.sqrt(sum(v * v for v in values)) if all(math.isfinite(v) for v in values) else math.nan
    if not abs(norm - 1.0) <= limits.quaternion_norm_tolerance:
        raise ValueError(f"orientation {values} is not a unit quaternion (norm {norm})")


def check_candidate(grasp: ScoredGrasp, limits: PlannerLimits) -> ScoredGrasp:
    if not all(math.isfinite(v) for v in (*grasp.x_S, grasp.yaw_rad)):
        raise ValueError(f"non-finite position or yaw {grasp.x_S}, {grasp.yaw_rad}")
    if max(abs(v) for v in grasp.x_S) > limits.max_abs_position_m:
        raise ValueError(f"position {grasp.x_S} is beyond {limits.max_abs_position_m} m of the workspace")
    return grasp


def check_cloud(points: np.ndarray, frame_id: str, limits: PlannerLimits) -> np.ndarray:
    if frame_id not in limits.cloud_frames:
        raise ValueError(f"frame {frame_id!r} is not the workspace frame")
    if len(points) > limits.max_cloud_points:
        raise ValueError(f"{len(points)} points, beyond max_cloud_points = {limits.max_cloud_points}")
    finite = np.isfinite(points).all(axis=1)
    if not finite.any() and len(points):
        raise ValueError("no finite point")
    return points[finite]
