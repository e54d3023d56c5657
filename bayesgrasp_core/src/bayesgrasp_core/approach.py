r"""Is a top-down approach free? The hand's swept volume against the observed points (a geometric check, no model).

A 4-DoF grasp h = (x, theta) puts the TCP at x with :math:`R_{ST} = R_z(\theta) R_x(\pi)` (TCP z pointing down,
the fingers closing along TCP y; :mod:`bayesgrasp_core.grasp`). The approach moves the open hand from the pre-grasp
(``pregrasp_offset_m`` back along -z_T) straight to x. In the TCP frame the swept volume is three boxes:

* two fingers: :math:`|x_T| \le w_f / 2`, :math:`o/2 \le |y_T| \le o/2 + t_f`, :math:`-(l_f + d) \le z_T \le
  \epsilon` (finger width w_f, thickness t_f, length l_f, opening o, pre-grasp distance d, tip margin epsilon);
* the palm: :math:`|x_T| \le w_p / 2`, :math:`|y_T| \le b_p / 2`, :math:`-(l_f + h_p + d) \le z_T \le -l_f`.

A point of the observed scene (any valid depth pixel above the table, in S) inside a box blocks the approach; the
region between the fingers is free by construction (that is where the object goes). ``min_points`` tolerates
depth noise. This is what the arm planner's collision check does with the hand against the cloud, reduced to the
free hand of the clutter-removal benchmark (the ``full_checked`` method: the best candidate that passes).

Measured against the simulator (8 packed test scenes, 512 prior and posterior samples executed with the free hand,
noisy side view): 35 % called blocked; P(collision | blocked) = 0.90, P(collision | free) = 0.36 (the rest is
occluded geometry a single view cannot show); success 0.05 when blocked, 0.36 when free. Wider fingers or margins
did not lower the misses (0.34-0.36) but rejected more good grasps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["HandGeometry", "approach_blocked"]


@dataclass
class HandGeometry:
    """The Franka hand's outline around its TCP (metres; defaults measured on pybullet_data's meshes, rounded up)."""

    opening_m: float = 0.08
    finger_width_m: float = 0.022
    finger_thickness_m: float = 0.012
    finger_length_m: float = 0.05
    palm_width_m: float = 0.065
    palm_breadth_m: float = 0.21
    palm_height_m: float = 0.06
    pregrasp_offset_m: float = 0.05
    tip_margin_m: float = 0.003
    table_clearance_m: float = 0.004
    """Points lower than this above the table are the table, not obstacles."""
    min_points: int = 3


def approach_blocked(points_S: np.ndarray, x_S: np.ndarray, yaw_rad: np.ndarray, table_z_S_m: float,
                     geometry: HandGeometry | None = None) -> np.ndarray:
    """Which grasps' approach hits the observed points.

    Args:
        points_S: (N, 3) observed scene points in S (metres).
        x_S: (G, 3) TCP positions; yaw_rad: (G,) yaws.
        table_z_S_m: the table's height in S.

    Returns:
        (G,) bool, True where at least ``min_points`` points lie in the swept volume.
    """
    g = geometry if geometry is not None else HandGeometry()
    pts = points_S[points_S[:, 2] > table_z_S_m + g.table_clearance_m]
    x_S = np.atleast_2d(np.asarray(x_S, dtype=np.float64))
    yaw = np.atleast_1d(np.asarray(yaw_rad, dtype=np.float64))
    blocked = np.zeros(len(x_S), dtype=bool)
    for k, (x, theta) in enumerate(zip(x_S, yaw)):
        d = pts - x
        c, s = np.cos(theta), np.sin(theta)
        # TCP frame: R_ST = Rz(theta) Rx(pi) -> p_T = R_ST^T d = (c dx + s dy, s dx - c dy, -dz)
        xt = c * d[:, 0] + s * d[:, 1]
        yt = s * d[:, 0] - c * d[:, 1]
        zt = -d[:, 2]
        ay = np.abs(yt)
        fingers = ((np.abs(xt) <= g.finger_width_m / 2) & (ay >= g.opening_m / 2)
                   & (ay <= g.opening_m / 2 + g.finger_thickness_m)
                   & (zt >= -(g.finger_length_m + g.pregrasp_offset_m)) & (zt <= g.tip_margin_m))
        palm = ((np.abs(xt) <= g.palm_width_m / 2) & (ay <= g.palm_breadth_m / 2)
                & (zt >= -(g.finger_length_m + g.palm_height_m + g.pregrasp_offset_m)) & (zt <= -g.finger_length_m))
        blocked[k] = int(np.count_nonzero(fingers | palm)) >= g.min_points
    return blocked
