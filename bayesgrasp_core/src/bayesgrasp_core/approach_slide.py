r"""A grasp slid away from the camera along its closing axis, as far as the seen front allows (issue 11).

Seven in ten of the benchmark's collisions are the far finger of a hand that closes along the camera's line of sight
coming down on the unseen back of the object it grasps (docs/training.md, "What collides";
``sim_bridge.sim.collision_sides``). What the view did see bounds how far the hand may slide back. With the grasp
h = (x, theta), the closing axis a (the TCP's y axis, :math:`R_{ST} = R_z(\theta) R_x(\pi)`, its sign chosen away
from the camera: :math:`a \cdot v \ge 0`, v the horizontal unit vector from the camera's centre to x) and every
seen point p above the table inside the corridor the fingers close over (:math:`|x_T| \le w_f / 2`, heights from
the fingertips to the pre-grasp, :math:`|u| \le o / 2` with :math:`u = (p - x) \cdot a`), the near finger's inner
face lies at u = -o/2. Sliding the grasp to x + s a keeps it at least the margin m in front of every such point while

.. math:: s \le \min_p u_p + o / 2 - m,

so the slide is :math:`s = \mathrm{clip}(\min_p u_p + o/2 - m,\ 0,\ s_{max})`, applied only when the hand closes
within ``max_view_angle_rad`` of the view (:math:`|a \cdot v| \ge \cos\phi`: there the back is the part no pixel saw;
across the view both sides of the object are its silhouette). With no seen point in the corridor the grasp stays.
The ``full_slid`` candidate method (sim_bridge.sim.methods) slides the MAP.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bayesgrasp_core.approach import HandGeometry

__all__ = ["ViewSlide", "closing_axis_S", "slide_from_view"]


@dataclass
class ViewSlide:
    """How far a grasp may slide away from the camera (metres, radians; see the module docstring)."""

    margin_m: float = 0.01
    """m: the least gap kept between the near finger's inner face and the seen front."""
    max_slide_m: float = 0.02
    """s_max: the longest slide."""
    max_view_angle_rad: float = math.pi / 4
    """phi: grasps closing within this angle of the horizontal view slide; the others stay."""

    def __post_init__(self) -> None:
        if not (self.margin_m >= 0.0 and self.max_slide_m >= 0.0 and 0.0 <= self.max_view_angle_rad <= math.pi / 2):
            raise ValueError("ViewSlide needs margin_m >= 0, max_slide_m >= 0 and max_view_angle_rad in [0, pi/2], "
                             f"got {self.margin_m}, {self.max_slide_m}, {self.max_view_angle_rad}")


def closing_axis_S(yaw_rad: float) -> np.ndarray:
    """The TCP's y axis in S (3,) for a grasp of yaw theta, the axis the fingers close along (up to its sign)."""
    return np.array([math.sin(yaw_rad), -math.cos(yaw_rad), 0.0])


def slide_from_view(points_S: np.ndarray, x_S: np.ndarray, yaw_rad: float, camera_S: np.ndarray, table_z_S_m: float,
                    slide: ViewSlide | None = None, geometry: HandGeometry | None = None) -> np.ndarray:
    """The grasp point slid away from the camera (3,), metres in S; ``x_S`` itself when it does not slide.

    Args:
        points_S: (N, 3) seen scene points in S (metres).
        x_S: (3,) the TCP position; yaw_rad: its yaw.
        camera_S: (3,) the camera's optical centre in S.
        table_z_S_m: the table's height in S (points within ``geometry.table_clearance_m`` of it are the table).
    """
    cfg = slide if slide is not None else ViewSlide()
    g = geometry if geometry is not None else HandGeometry()
    x = np.asarray(x_S, dtype=np.float64)
    view_xy = x[:2] - np.asarray(camera_S, dtype=np.float64)[:2]
    norm = float(np.linalg.norm(view_xy))
    axis = closing_axis_S(float(yaw_rad))
    along_view = float(np.dot(axis[:2], view_xy)) / norm if norm > 0.0 else 0.0
    if abs(along_view) < math.cos(cfg.max_view_angle_rad) or norm == 0.0:
        return x.copy()
    axis = axis if along_view >= 0.0 else -axis  # away from the camera
    d = np.asarray(points_S, dtype=np.float64) - x
    d = d[points_S[:, 2] > table_z_S_m + g.table_clearance_m]
    width_axis = np.array([-axis[1], axis[0], 0.0])  # the TCP's x axis, up to its sign
    u = d @ axis
    height_m = d[:, 2]  # the fingers reach from the tip (the TCP, tip margin below) up to the pre-grasp
    corridor = ((np.abs(d @ width_axis) <= g.finger_width_m / 2) & (np.abs(u) <= g.opening_m / 2)
                & (height_m >= -g.tip_margin_m) & (height_m <= g.finger_length_m + g.pregrasp_offset_m))
    if not np.any(corridor):
        return x.copy()
    s = float(np.clip(u[corridor].min() + g.opening_m / 2 - cfg.margin_m, 0.0, cfg.max_slide_m))
    return x + s * axis
