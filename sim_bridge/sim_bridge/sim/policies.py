"""Grasp policies for the clutter-removal harness: one small interface and two real baselines.

A policy sees what a real cell gives (:class:`Observation`: depth in metres, K, T_WC, the workspace) and returns a
:class:`Grasp` (TCP position in S, metres; yaw, radians) or None for "no grasp".

* :class:`RandomPolicy`: h uniform over the workspace: x, y ~ U(0, size), z ~ U(table, size), yaw ~ U(0, 2 pi).
* :class:`HeuristicPolicy`: a geometric baseline. Back-project the depth to S, keep points above the table inside
  the workspace footprint, split them into segments (connected components of an occupancy grid on the xy plane,
  ``cell_m`` cells), take the tallest segment, and keep its top band (points within ``top_band_m`` of its top: a
  side view sees the top face whole but only parts of the sides, which would bias the centroid). Grasp top-down at
  the band's xy centroid with the fingers closing across its principal axis (yaw from a PCA of the band's xy
  points: the closing direction is the minor axis), at a height ``finger_grasp_depth_m`` below the top (never lower
  than ``min_height_above_table_m`` above the table).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy import ndimage

from bayesgrasp_core.multiview import CameraFrame
from sim_bridge.sim.geometry import WorkspaceConfig, back_project, invert_transform, transform_points

__all__ = ["Observation", "Grasp", "Policy", "RandomPolicy", "HeuristicPolicy", "HeuristicConfig", "observation_cloud_S"]


@dataclass
class Observation:
    """What a policy sees: depth (H, W) float32 metres (0/NaN = no reading), K (3, 3), T_WC (4, 4), workspace; and,
    privileged, the simulator's object mask (H, W) bool, which only the diagnostic method ``full_true_mask`` reads
    (None where the caller has none); other_views, the frames of further cameras where the run has them
    (HarnessConfig.extra_view_azimuths_rad; the posterior pools their clouds, bayesgrasp_core.multiview)."""

    depth_m: np.ndarray
    K: np.ndarray
    T_WC: np.ndarray
    workspace: WorkspaceConfig
    true_mask: np.ndarray | None = None
    other_views: tuple[CameraFrame, ...] = ()


@dataclass
class Grasp:
    """A 4-DoF grasp: TCP position in S (3,), metres; yaw about S's z axis, radians; ``info``, what the policy knew of
    it (named numbers, e.g. the posterior's scores at the grasp), which the harness writes into the run record."""

    x_S: np.ndarray
    yaw_rad: float
    info: dict[str, float] | None = None


class Policy(Protocol):
    """The one interface the harness needs. A policy may also have ``start_round()`` (called as each round starts)
    and ``record_outcome(grasp, success)`` (called after each executed grasp): the harness calls them when present
    (:func:`sim_bridge.sim.harness.run_round`; e.g. ``full_memory``)."""

    def __call__(self, observation: Observation) -> Grasp | None: ...


def observation_cloud_S(observation: Observation) -> np.ndarray:
    """All valid depth pixels as points in S, (N, 3)."""
    T_SC = invert_transform(observation.workspace.T_WS) @ observation.T_WC
    return transform_points(T_SC, back_project(observation.depth_m, observation.K))


class RandomPolicy:
    """Uniform h over the workspace (above the table)."""

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)

    def __call__(self, observation: Observation) -> Grasp | None:
        ws = observation.workspace
        lo = np.array([0.0, 0.0, ws.table_height_S_m])
        return Grasp(self.rng.uniform(lo, ws.upper_S), float(self.rng.uniform(0.0, 2.0 * math.pi)))


@dataclass
class HeuristicConfig:
    """Settings of the geometric heuristic."""

    min_height_above_table_m: float = 0.01
    """Points lower than this above the table are table (and the lowest TCP height)."""
    cell_m: float = 0.005
    """xy grid cell for segmentation."""
    min_segment_points: int = 50
    """Smaller segments are noise."""
    finger_grasp_depth_m: float = 0.02
    """How far below the segment's top the TCP goes."""
    top_percentile: float = 98.0
    """The segment's top is this percentile of its heights (robust to noise)."""
    top_band_m: float = 0.03
    """Points this close to the top make the band used for the centroid and the axis."""


class HeuristicPolicy:
    """Top-down at the tallest segment's centroid, closing across its principal axis."""

    def __init__(self, config: HeuristicConfig | None = None) -> None:
        self.config = config if config is not None else HeuristicConfig()

    def __call__(self, observation: Observation) -> Grasp | None:
        cfg = self.config
        ws = observation.workspace
        pts = observation_cloud_S(observation)
        table_z = ws.table_height_S_m
        keep = (pts[:, 2] > table_z + cfg.min_height_above_table_m) & (pts[:, 2] < ws.size_m)
        keep &= (pts[:, 0] >= 0) & (pts[:, 0] <= ws.size_m) & (pts[:, 1] >= 0) & (pts[:, 1] <= ws.size_m)
        pts = pts[keep]
        if len(pts) < cfg.min_segment_points:
            return None
        n_cells = int(math.ceil(ws.size_m / cfg.cell_m))
        ij = np.clip((pts[:, :2] / cfg.cell_m).astype(int), 0, n_cells - 1)
        grid = np.zeros((n_cells, n_cells), bool)
        grid[ij[:, 0], ij[:, 1]] = True
        labels, count = ndimage.label(ndimage.binary_closing(grid, iterations=1) | grid)
        point_labels = labels[ij[:, 0], ij[:, 1]]
        best, best_top = None, -np.inf
        for k in range(1, count + 1):
            seg = pts[point_labels == k]
            if len(seg) < cfg.min_segment_points:
                continue
            top = float(np.percentile(seg[:, 2], cfg.top_percentile))
            if top > best_top:
                best, best_top = seg, top
        if best is None:
            return None
        band = best[best[:, 2] >= best_top - cfg.top_band_m]
        if len(band) < 3:
            band = best
        centroid = band[:, :2].mean(axis=0)
        cov = np.cov((band[:, :2] - centroid).T)
        _, vecs = np.linalg.eigh(cov)
        minor = vecs[:, 0]  # smallest variance: the closing direction
        # The fingers close along the TCP y axis, Rz(yaw) Rx(pi) e_y = (sin yaw, -cos yaw, 0): make it +-minor.
        yaw = math.atan2(-minor[0], minor[1])
        z = max(best_top - cfg.finger_grasp_depth_m, table_z + cfg.min_height_above_table_m)
        return Grasp(np.array([centroid[0], centroid[1], z]), yaw)
