r"""The hand-configuration convention shared by the core, the simulator and the ROS nodes.

A 4-DoF grasp is :math:`h = (x, q) \in \mathbb{R}^3 \times \mathbb{S}^1` (the seed paper, Sec. II-A): ``x`` is the
tool-centre-point (TCP, between the fingertips) position in the workspace frame S, metres, and
:math:`q = (\cos\theta, \sin\theta)` the yaw about S's z axis. The approach is straight down (-z of S), so the
TCP orientation is

.. math::  R_{SE}(q) = R_z(\theta)\, R_x(\pi), \qquad
           \mathrm{quat}_{xyzw}(R_{SE}) = (\cos\tfrac{\theta}{2}, \sin\tfrac{\theta}{2}, 0, 0).

:math:`\theta` and :math:`\theta + \pi` are the same physical grasp for a symmetric parallel jaw, so grasp
posteriors are naturally bimodal in :math:`\theta`; nothing here folds the circle.
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["split_grasp", "tcp_rotation_S", "tcp_quaternion_xyzw", "yaw_from_tcp_quaternion_xyzw"]


def split_grasp(h: Tensor) -> tuple[Tensor, Tensor]:
    """h (*, 5) = (x, y, z, cos theta, sin theta) -> (x_S (*, 3) metres, q (*, 2))."""
    if h.shape[-1] != 5:
        raise ValueError(f"a grasp h has 5 coordinates (x, y, z, cos, sin), got shape {tuple(h.shape)}")
    return h[..., :3], h[..., 3:]


def tcp_rotation_S(q: Tensor) -> Tensor:
    """R_SE(q) = Rz(theta) Rx(pi) for unit q (*, 2); shape (*, 3, 3)."""
    c, s = q[..., 0], q[..., 1]
    zero = torch.zeros_like(c)
    one = torch.ones_like(c)
    rows = [
        torch.stack([c, s, zero], dim=-1),
        torch.stack([s, -c, zero], dim=-1),
        torch.stack([zero, zero, -one], dim=-1),
    ]
    return torch.stack(rows, dim=-2)


def tcp_quaternion_xyzw(theta_rad: Tensor) -> Tensor:
    """The TCP orientation in S as a unit quaternion (x, y, z, w) for yaws theta (*,) radians; shape (*, 4)."""
    half = 0.5 * theta_rad
    zero = torch.zeros_like(half)
    return torch.stack([torch.cos(half), torch.sin(half), zero, zero], dim=-1)


def yaw_from_tcp_quaternion_xyzw(quat_xyzw: Tensor, atol: float = 1e-3) -> Tensor:
    """Inverse of :func:`tcp_quaternion_xyzw`: yaw (*,) radians in (-pi, pi].

    Raises:
        ValueError: if a quaternion is not a top-down grasp (its approach axis is not -z of S within atol).
    """
    q = quat_xyzw / torch.linalg.vector_norm(quat_xyzw, dim=-1, keepdim=True)
    if bool((q[..., 2:].abs() > atol).any()):
        raise ValueError("orientation is not a top-down grasp (expected the form (cos t/2, sin t/2, 0, 0))")
    theta = 2.0 * torch.atan2(q[..., 1], q[..., 0])
    return torch.atan2(torch.sin(theta), torch.cos(theta))
