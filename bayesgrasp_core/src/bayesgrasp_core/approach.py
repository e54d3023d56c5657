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

**The unseen side as a prior** (:func:`continue_behind`, the ``full_hidden`` method). One side view shows the near
side of every object, and the misses above are what it did not show. Continuing every observed
point p (above the table) away from the camera's optical centre c, horizontally,

.. math:: p + t\,u, \quad u = \frac{(p - c)_{xy}}{\lVert (p - c)_{xy} \rVert}, \quad t \in \{\delta, 2\delta,
   \dots, d\},

assumes each object extends at least d behind what was seen. Measured in session 21 (docs/training.md, "The unseen
side as a prior"): offline, among the posterior's top 10 candidates, the first free of the continued cloud (d = 3 cm)
beat the MAP by 3 to 5.5 points on sparse scenes and piles and was level on packed ones
(``docs/benchmarks/hidden_side_offline.json``); in the benchmark's first grasps on the test objects' piles the
``full_hidden`` method was 2.8 points ahead of ``full``, not beyond the noise (``hidden_pile_full_dev.json``).

**Served** (session 25, :class:`UnseenSideCheck`): with ``PlanConfig.hidden_side`` set, plan() continues the object
cloud it encoded behind itself from the camera's optical centre, and the answer's candidates (the MAP ascent's end
points among them) whose approach hits that cloud rank behind the others
(:func:`bayesgrasp_core.candidates.ranked_rows`); the benchmark's ``full_hidden_modes`` method is that rule without
posterior samples (docs/training.md, "The unseen side, served").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["HandGeometry", "HiddenSide", "UnseenSideCheck", "approach_blocked", "continue_behind"]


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


@dataclass
class HiddenSide:
    """How far every observed point is continued away from the camera (metres; see the module docstring)."""

    depth_m: float = 0.03
    """d: the least extent assumed behind each seen point."""
    step_m: float = 0.01
    """delta: the spacing of the copies (below the finger width, so that no finger fits between two)."""

    def __post_init__(self) -> None:
        if not (self.depth_m >= 0.0 and self.step_m > 0.0):
            raise ValueError(f"HiddenSide needs depth_m >= 0 and step_m > 0, got {self.depth_m}, {self.step_m}")


def continue_behind(points_S: np.ndarray, camera_S: np.ndarray, table_z_S_m: float, hidden: HiddenSide | None = None,
                    geometry: HandGeometry | None = None) -> np.ndarray:
    """The observed points above the table with their copies continued behind them, away from the camera.

    Args:
        points_S: (N, 3) observed scene points in S (metres).
        camera_S: (3,) the camera's optical centre in S.
        table_z_S_m: the table's height in S; points within ``geometry.table_clearance_m`` of it are left out.

    Returns:
        (M, 3) with M = N' (1 + floor(d / delta)), N' the points above the table: those points first.
    """
    h = hidden if hidden is not None else HiddenSide()
    g = geometry if geometry is not None else HandGeometry()
    pts = np.asarray(points_S, dtype=np.float64)
    pts = pts[pts[:, 2] > table_z_S_m + g.table_clearance_m]
    away = pts[:, :2] - np.asarray(camera_S, dtype=np.float64)[:2]
    away /= np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-9)
    copies = [pts]
    for k in range(1, int(np.floor(h.depth_m / h.step_m + 1e-9)) + 1):
        moved = pts.copy()
        moved[:, :2] += k * h.step_m * away
        copies.append(moved)
    return np.concatenate(copies)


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


@dataclass(frozen=True)
class UnseenSideCheck:
    """The object cloud continued behind itself (:func:`continue_behind`) and the hand it is checked with: which
    grasps' approach it blocks. Built by :meth:`of_cloud`; plan() keeps one in its result when it checks the unseen
    side."""

    points_S: np.ndarray
    """(M, 3) the continued cloud in S (metres)."""
    table_z_S_m: float
    hand: HandGeometry = field(default_factory=HandGeometry)

    @classmethod
    def of_cloud(cls, points_S: np.ndarray, camera_S: np.ndarray, table_z_S_m: float, hidden: HiddenSide,
                 hand: HandGeometry | None = None) -> "UnseenSideCheck":
        """The check on an object cloud (N, 3) in S seen from the optical centre camera_S (3,) (metres)."""
        camera_S = np.asarray(camera_S, dtype=np.float64).reshape(-1)
        if camera_S.shape != (3,) or not np.isfinite(camera_S).all():
            raise ValueError(f"the unseen-side check needs a finite camera centre (3,), got {camera_S!r}")
        hand = hand if hand is not None else HandGeometry()
        return cls(continue_behind(points_S, camera_S, table_z_S_m, hidden, hand), float(table_z_S_m), hand)

    def blocked(self, h: np.ndarray) -> np.ndarray:
        """(G,) bool: True where the approach of grasp h (G, 5) = (x, y, z, cos, sin) in S hits the continued
        cloud."""
        h = np.atleast_2d(np.asarray(h, dtype=np.float64))
        if not len(h):
            return np.zeros(0, dtype=bool)
        return approach_blocked(self.points_S, h[:, :3], np.arctan2(h[:, 4], h[:, 3]), self.table_z_S_m, self.hand)
