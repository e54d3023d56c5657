r"""Is a top-down approach free in the *completed* scene? The hand's swept volume against the occupancy network.

:mod:`bayesgrasp_core.approach` checks the hand's swept volume against the observed points; a single side view does
not show the far side of the objects, and most approaches it calls free that still collide meet geometry the camera
never saw. Here the same three boxes (two fingers and the palm, from the pre-grasp down to the grasp, with
:class:`~bayesgrasp_core.approach.HandGeometry`'s sizes) are sampled on a regular grid in the TCP frame and mapped
to S by

.. math::  p_S = x + R_{ST}\, p_T, \qquad R_{ST} = R_z(\theta) R_x(\pi) =
           \begin{pmatrix} c & s & 0 \\ s & -c & 0 \\ 0 & 0 & -1 \end{pmatrix},

and the occupancy network's :math:`p(o = 1 \mid p_S, P)` (the occupancy likelihood of the paper's position prior,
section "Priors", on the same feature planes P as the posterior) is read at every point inside the workspace and
above the table. The approach's occupancy is the maximum over its points; ``threshold`` turns it into a verdict.

The region between the fingers at the grasp (:math:`|x_T| \le w_f / 2`, :math:`|y_T| \le f\,o/2`,
:math:`-l_f \le z_T \le 0`, a fraction f of the opening so that its points stay off the fingers) is where the object
must be: its maximum occupancy (:func:`closing_occupancy`) is low for a grasp that would close on air.
Beyond the paper: a check over the implicit representation that the paper uses only as a prior (a benchmark method
built on it is a row of its own, never the paper's ``full``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from bayesgrasp_core.approach import HandGeometry

__all__ = ["OccupancyCheckConfig", "approach_occupancy", "closing_occupancy", "closing_points_T", "swept_points_T",
           "candidate_occupancies"]


@dataclass(frozen=True)
class OccupancyCheckConfig:
    """Grid of the swept volume (points per axis of the TCP frame) and the verdict's threshold."""

    finger_points: tuple[int, int, int] = (3, 2, 8)
    """Per finger: across its width (x_T), through its thickness (y_T), from the pre-grasp tip to the TCP (z_T)."""
    palm_points: tuple[int, int, int] = (3, 7, 3)
    threshold: float = 0.5
    """An approach whose maximum occupancy probability exceeds this is blocked."""
    closing_points: tuple[int, int, int] = (3, 5, 4)
    """Between the fingers at the grasp: across the finger width (x_T), across the opening (y_T), along the fingers
    (z_T)."""
    closing_fraction: float = 0.8
    """The share of the opening the closing region spans (its points stay off the fingers' inner faces)."""

    def __post_init__(self) -> None:
        if min(self.finger_points + self.palm_points + self.closing_points) < 1:
            raise ValueError("every grid axis needs >= 1 point")
        if not 0.0 < self.threshold < 1.0:
            raise ValueError(f"threshold must lie in (0, 1), got {self.threshold}")
        if not 0.0 < self.closing_fraction <= 1.0:
            raise ValueError(f"closing_fraction must lie in (0, 1], got {self.closing_fraction}")


def _box(lo: tuple[float, float, float], hi: tuple[float, float, float], n: tuple[int, int, int]) -> np.ndarray:
    """(n0 n1 n2, 3) points of a regular grid spanning the box [lo, hi] (cell centres when an axis has 1 point)."""
    axes = [np.linspace(a, b, k) if k > 1 else np.array([0.5 * (a + b)]) for a, b, k in zip(lo, hi, n)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def swept_points_T(geometry: HandGeometry | None = None, config: OccupancyCheckConfig | None = None) -> np.ndarray:
    """(P, 3) points in the TCP frame (metres) filling the two fingers' and the palm's swept volumes."""
    g = geometry if geometry is not None else HandGeometry()
    cfg = config if config is not None else OccupancyCheckConfig()
    z_tip, z_top = -(g.finger_length_m + g.pregrasp_offset_m), g.tip_margin_m
    inner, outer = g.opening_m / 2, g.opening_m / 2 + g.finger_thickness_m
    half_w = g.finger_width_m / 2
    fingers = [_box((-half_w, lo, z_tip), (half_w, hi, z_top), cfg.finger_points)
               for lo, hi in ((inner, outer), (-outer, -inner))]
    palm = _box((-g.palm_width_m / 2, -g.palm_breadth_m / 2, -(g.finger_length_m + g.palm_height_m
                                                                 + g.pregrasp_offset_m)),
                (g.palm_width_m / 2, g.palm_breadth_m / 2, -g.finger_length_m), cfg.palm_points)
    return np.vstack([*fingers, palm])


def closing_points_T(geometry: HandGeometry | None = None, config: OccupancyCheckConfig | None = None) -> np.ndarray:
    """(P, 3) points in the TCP frame (metres) filling the region between the open fingers at the grasp."""
    g = geometry if geometry is not None else HandGeometry()
    cfg = config if config is not None else OccupancyCheckConfig()
    half_w, half_o = g.finger_width_m / 2, cfg.closing_fraction * g.opening_m / 2
    return _box((-half_w, -half_o, -g.finger_length_m), (half_w, half_o, 0.0), cfg.closing_points)


def _max_occupancy(occupancy: torch.nn.Module, planes: object, x_S: np.ndarray, yaw_rad: np.ndarray,
                   table_z_S_m: float, p_T: np.ndarray, geometry: HandGeometry) -> np.ndarray:
    """(G,) maximum occupancy probability over the points p_T (P, 3) placed at each grasp (x_S (G, 3), yaw (G,));
    points outside the workspace or at the table are not read (0 when none is left)."""
    x = np.atleast_2d(np.asarray(x_S, dtype=np.float64))
    yaw = np.atleast_1d(np.asarray(yaw_rad, dtype=np.float64))
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    p_S = np.stack([x[:, None, 0] + c * p_T[:, 0] + s * p_T[:, 1],
                    x[:, None, 1] + s * p_T[:, 0] - c * p_T[:, 1],
                    x[:, None, 2] - p_T[:, 2]], axis=-1)  # (G, P, 3)
    size = occupancy.config.workspace_size_m
    inside = (np.all((p_S >= 0.0) & (p_S <= size), axis=-1)
              & (p_S[..., 2] > table_z_S_m + geometry.table_clearance_m))
    dtype = next(occupancy.parameters()).dtype
    with torch.no_grad():
        logits = occupancy.decode(planes, torch.as_tensor(p_S.reshape(1, -1, 3), dtype=dtype))
    prob = torch.sigmoid(logits).reshape(p_S.shape[:2]).numpy()
    return np.where(inside, prob, 0.0).max(axis=1)


def approach_occupancy(occupancy: torch.nn.Module, planes: object, x_S: np.ndarray, yaw_rad: np.ndarray,
                       table_z_S_m: float, geometry: HandGeometry | None = None,
                       config: OccupancyCheckConfig | None = None) -> np.ndarray:
    """Maximum occupancy probability in each grasp's swept volume.

    Args:
        occupancy: the occupancy network (``decode(planes, (1, M, 3)) -> (1, M)`` logits).
        planes: its feature planes of the scene (``occupancy.encode``).
        x_S: (G, 3) TCP positions in S (metres); yaw_rad: (G,) yaws.
        table_z_S_m: the table's height in S (points at or below it are not read).

    Returns:
        (G,) in [0, 1]; 0 for a grasp none of whose points lie in the workspace above the table.
    """
    g = geometry if geometry is not None else HandGeometry()
    return _max_occupancy(occupancy, planes, x_S, yaw_rad, table_z_S_m, swept_points_T(g, config), g)


def closing_occupancy(occupancy: torch.nn.Module, planes: object, x_S: np.ndarray, yaw_rad: np.ndarray,
                      table_z_S_m: float, geometry: HandGeometry | None = None,
                      config: OccupancyCheckConfig | None = None) -> np.ndarray:
    """Maximum occupancy probability between each grasp's fingers (G,) in [0, 1]: low when it would close on air
    (arguments as :func:`approach_occupancy`)."""
    g = geometry if geometry is not None else HandGeometry()
    return _max_occupancy(occupancy, planes, x_S, yaw_rad, table_z_S_m, closing_points_T(g, config), g)


def candidate_occupancies(occupancy: torch.nn.Module, planes: object, h: np.ndarray, table_z_S_m: float,
                          config: OccupancyCheckConfig, approach: bool, closing: bool) -> tuple[np.ndarray, np.ndarray]:
    """The swept volume's and the closing region's maximum occupancy of grasps h (G, 5) = (x, y, z, cos, sin) in S:
    two (G,) arrays, each zeros when not asked for (``approach`` / ``closing`` False)."""
    x, yaw = h[:, :3], np.arctan2(h[:, 4], h[:, 3])
    swept = (approach_occupancy(occupancy, planes, x, yaw, table_z_S_m, config=config) if approach
             else np.zeros(len(h)))
    between = (closing_occupancy(occupancy, planes, x, yaw, table_z_S_m, config=config) if closing
               else np.zeros(len(h)))
    return swept, between
