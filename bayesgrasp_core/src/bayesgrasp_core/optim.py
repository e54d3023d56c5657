r"""MAP estimation by Riemannian gradient ascent, multi-start, batched (the seed paper's Eq. 1 and Sec. IV-A).

.. math::  h^* = \arg\max_h \log \hat p(h), \qquad
           h_{k+1} = R_{h_k}\big(\eta_k \, \pi_{h_k}(\nabla \log \hat p(h_k))\big),

with :math:`R` the manifold's retraction (normalisation on spheres, so q stays exactly on S^1 / S^3; clipping to
the box on a bounded Euclidean factor, where gradient components pushing out of an active wall are dropped:
projected gradient) and a per-start step :math:`\eta_k` from Armijo backtracking: a step is
taken only if :math:`f(h_{k+1}) \ge f(h_k) + c\,\eta_k \lVert g_k \rVert^2`; then :math:`\eta` grows by
``grow``, otherwise it shrinks by ``backtrack`` and the point stays. A start stops when its Riemannian gradient
norm falls below ``grad_tol``, its step below ``min_step``, or after ``max_iters``. The best start is the MAP.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from bayesgrasp_core.manifolds import Manifold
from bayesgrasp_core.samplers import LogDensity, value_and_grad

__all__ = ["MAPConfig", "MAPResult", "riemannian_gradient_ascent"]


@dataclass
class MAPConfig:
    """Settings of the Riemannian gradient ascent."""

    max_iters: int = 200
    """Iterations at most per start."""
    initial_step: float = 1e-2
    """eta_0, the first step size (in units of the Riemannian gradient)."""
    armijo_c: float = 1e-4
    """Sufficient-increase constant c of the Armijo rule."""
    backtrack: float = 0.5
    """Factor applied to eta after a rejected step."""
    grow: float = 1.5
    """Factor applied to eta after an accepted step."""
    min_step: float = 1e-9
    """A start whose eta drops below this has stalled and stops."""
    grad_tol: float = 1e-5
    """A start whose Riemannian gradient norm is below this has converged and stops."""

    def __post_init__(self) -> None:
        if self.max_iters < 1:
            raise ValueError(f"max_iters must be >= 1, got {self.max_iters}")
        if not (0.0 < self.backtrack < 1.0 and self.grow >= 1.0 and self.initial_step > 0.0):
            raise ValueError("need 0 < backtrack < 1, grow >= 1 and initial_step > 0")


@dataclass
class MAPResult:
    """Result of a multi-start ascent with C starts.

    Attributes:
        h: the final point of every start, shape (C, D).
        log_density: log p at those points, shape (C,).
        grad_norm: Riemannian gradient norm there, shape (C,).
        converged: True where the gradient tolerance was met, shape (C,).
        iterations: iterations run (the longest start), an int.
        best: the best final point (the MAP), shape (D,).
        best_log_density: its log density, a 0-d tensor.
    """

    h: Tensor
    log_density: Tensor
    grad_norm: Tensor
    converged: Tensor
    iterations: int
    best: Tensor
    best_log_density: Tensor


def riemannian_gradient_ascent(
    manifold: Manifold,
    h0: Tensor,
    log_density: LogDensity,
    config: MAPConfig | None = None,
) -> MAPResult:
    """Maximise log_density on the manifold from the C starts h0 (C, D); see the module docstring.

    Starts where log_density is not finite never move (their value stays -inf) and are never chosen as best
    unless no start is finite.
    """
    cfg = config if config is not None else MAPConfig()
    if h0.ndim != 2:
        raise ValueError(f"h0 must have shape (C, D), got {tuple(h0.shape)}")
    h = manifold.project_point(h0.detach())
    value, egrad = value_and_grad(log_density, h)
    rgrad = manifold.feasible_direction(h, manifold.egrad2rgrad(h, egrad))
    step = torch.full_like(value, cfg.initial_step)
    active = torch.isfinite(value)
    iterations = 0
    for iterations in range(1, cfg.max_iters + 1):
        grad_sq = rgrad.square().sum(dim=-1)
        active = active & (grad_sq.sqrt() > cfg.grad_tol) & (step > cfg.min_step)
        if not bool(active.any()):
            break
        candidate = manifold.retr(h, step[:, None] * rgrad)
        cand_value, cand_egrad = value_and_grad(log_density, candidate)
        improved = active & torch.isfinite(cand_value) & (cand_value >= value + cfg.armijo_c * step * grad_sq)
        h = torch.where(improved[:, None], candidate, h)
        value = torch.where(improved, cand_value, value)
        cand_rgrad = manifold.feasible_direction(candidate, manifold.egrad2rgrad(candidate, cand_egrad))
        rgrad = torch.where(improved[:, None], cand_rgrad, rgrad)
        step = torch.where(improved, step * cfg.grow, torch.where(active, step * cfg.backtrack, step))
    grad_norm = rgrad.square().sum(dim=-1).sqrt()
    finite_value = torch.where(torch.isfinite(value), value, torch.full_like(value, -torch.inf))
    best_index = int(torch.argmax(finite_value))
    return MAPResult(
        h=h,
        log_density=value,
        grad_norm=grad_norm,
        converged=grad_norm <= cfg.grad_tol,
        iterations=iterations,
        best=h[best_index],
        best_log_density=value[best_index],
    )
