r"""The ratio's two heads held to the identity they obey at the NRE optimum, where an ascent would end (issue 11).

Each member outputs f_s(h, P), s in {0, 1}; at the optimum of the within-scene NRE loss
(:func:`~bayesgrasp_core.models.ratio.nre_loss_within_scene`) f_s = log p(S = s | h, P) - log p(S = s | P), so for
every hand configuration h

.. math::  p(S=1 \mid P)\, e^{f_1(h, P)} + p(S=0 \mid P)\, e^{f_0(h, P)} = 1.                                  (C)

(C) needs no label, so it can be asked of any h: in particular of the points an ascent on the member's own log
posterior f_1 + log p(o = 1 | x, P) (the paper's MAP, Eq. 1) reaches, where f_1 overrates grasps (the optimiser's curse
of a learned score) while f_0 there is a second opinion the ascent did not climb (docs/training.md, "Both heads of the
ratio"). The penalty

.. math::  \lambda \, \mathrm{mean}_h \big[\log\big(b\, e^{f_1(h)} + (1 - b)\, e^{f_0(h)}\big)\big]^2

with b the scene's base rate (its trials' success share, Laplace-smoothed: the marginal the within-scene loss rolls
its outcomes from) is added to the NRE loss at the scene's trials and at ``ascent_points`` of them moved by
``ascent_steps`` steps of normalised gradient ascent (the position ``step_m`` along the gradient, the yaw ``step_rad``
along its sign). The occupancy network stays frozen; the ascent's points carry no gradient into the member.

(C) also holds for the uninformative ratio f_0 = f_1 = 0, so a penalty through both heads pulls the member toward it
(session 29: at lambda 5 the test AUC fell from 0.923 to 0.872 and the ECE rose from 0.041 to 0.215). With
``teacher_f0`` (the default) the gradient reaches f_1 only: f_0 is trained by the NRE loss alone and f_1 is pulled
toward log((1 - (1 - b) e^{f_0}) / b), what f_0 says of the same grasp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from bayesgrasp_core.models.convonet import ConvONet, Planes
from bayesgrasp_core.models.ratio import RatioNet

__all__ = ["ConsistencyConfig", "ascended_points", "consistency_penalty", "head_consistency", "scene_base_rates"]


@dataclass(frozen=True)
class ConsistencyConfig:
    """The heads' consistency penalty (off at weight 0: the plain NRE loss)."""

    weight: float = 0.0
    """lambda on the squared log residual of (C)"""
    ascent_points: int = 32
    """trials per scene moved by the ascent (the first of a random draw)"""
    ascent_steps: int = 3
    """normalised ascent steps on the member's f_1 + log p(o = 1 | x)"""
    step_m: float = 0.004
    """position step per ascent step, metres"""
    step_rad: float = 0.08
    """yaw step per ascent step, radians"""
    teacher_f0: bool = True
    """the penalty's gradient reaches f_1 only (f_0 detached); False: both heads (pulls toward f_0 = f_1 = 0)"""

    def __post_init__(self) -> None:
        if not (self.weight >= 0.0 and math.isfinite(self.weight)):
            raise ValueError(f"consistency weight must be finite and >= 0, got {self.weight}")
        if self.ascent_points < 0 or self.ascent_steps < 0 or self.step_m < 0 or self.step_rad < 0:
            raise ValueError("consistency ascent points, steps and step sizes must be >= 0")


def scene_base_rates(success: Tensor) -> Tensor:
    """Each scene's Laplace-smoothed success share of its trials success (B, M) in {0, 1}: (B,)."""
    s = success.to(torch.float32)
    return (s.sum(dim=1) + 1.0) / (s.shape[1] + 2.0)


def head_consistency(logits: Tensor, base_rate: Tensor, teacher_f0: bool = False) -> Tensor:
    """Mean squared log residual of (C) for logits (B, M, 2) = (f_0, f_1) and base rates (B,) in (0, 1); with
    teacher_f0 its gradient reaches f_1 only."""
    b = base_rate.to(logits.dtype)[:, None]
    f_0 = logits[..., 0].detach() if teacher_f0 else logits[..., 0]
    residual = torch.logaddexp(logits[..., 1] + torch.log(b), f_0 + torch.log1p(-b))
    return (residual * residual).mean()


def ascended_points(member: RatioNet, occupancy: ConvONet, planes: Planes, h: Tensor, cfg: ConsistencyConfig) -> Tensor:
    """Grasps h (B, M, 5) = (x, y, z, cos, sin) moved by ``cfg.ascent_steps`` normalised ascent steps on the member's
    f_1 + log p(o = 1 | x, P): (B, M, 5), detached."""
    x = h[..., :3].detach().clone()
    yaw = torch.atan2(h[..., 4], h[..., 3]).detach().clone()
    for _ in range(cfg.ascent_steps):
        x.requires_grad_(True)
        yaw.requires_grad_(True)
        hq = torch.cat([x, torch.cos(yaw)[..., None], torch.sin(yaw)[..., None]], dim=-1)
        psi = occupancy.point_features(planes, x)
        objective = member(planes, psi, hq)[..., 1] + F.logsigmoid(occupancy.decode(planes, x, psi))
        grad_x, grad_yaw = torch.autograd.grad(objective.sum(), (x, yaw))
        with torch.no_grad():
            x = x + cfg.step_m * grad_x / grad_x.norm(dim=-1, keepdim=True).clamp_min(1e-12)
            yaw = yaw + cfg.step_rad * torch.sign(grad_yaw)
    return torch.cat([x, torch.cos(yaw)[..., None], torch.sin(yaw)[..., None]], dim=-1).detach()


def consistency_penalty(member: RatioNet, occupancy: ConvONet, planes: Planes, h: Tensor, logits: Tensor,
                        success: Tensor, cfg: ConsistencyConfig, rng: np.random.Generator) -> Tensor:
    """lambda x the mean of (C)'s squared residual at the trials h (B, M, 5) (their logits (B, M, 2) already computed)
    and at ``cfg.ascent_points`` of them per scene after the ascent; success (B, M) gives the base rates."""
    base = scene_base_rates(success)
    penalty = head_consistency(logits, base, cfg.teacher_f0)
    n = min(cfg.ascent_points, h.shape[1])
    if n > 0 and cfg.ascent_steps > 0:
        pick = torch.from_numpy(rng.permutation(h.shape[1])[:n])
        moved = ascended_points(member, occupancy, planes, h[:, pick], cfg)
        with torch.no_grad():
            psi = occupancy.point_features(planes, moved[..., :3])
        penalty = 0.5 * (penalty + head_consistency(member(planes, psi, moved), base, cfg.teacher_f0))
    return cfg.weight * penalty
