r"""Likelihood-free geodesic Hamiltonian Monte Carlo (the seed paper's Algorithm 1) and HMC in a box.

Target: a density on a manifold :math:`\mathcal{M}` embedded in :math:`\mathbb{R}^D`,

.. math::  \log \hat p(h) = \log r(h) + \log p(h),

where :math:`r` is a (learned) likelihood-to-evidence ratio and :math:`p` the prior. One transition of Algorithm 1
(Marlier et al., Appendix A; Byrne & Girolami 2013):

1. :math:`v \sim \mathcal{N}(0, I_D)`, :math:`v \leftarrow \pi_h(v)`.
2. :math:`L` times, with step :math:`\epsilon`:
   :math:`v \leftarrow \pi_h(v + \tfrac{\epsilon}{2}\nabla_h \log r(h))`;
   :math:`(h, v) \leftarrow (\gamma(\epsilon), \dot\gamma(\epsilon))` along the geodesic with
   :math:`\gamma(0) = h, \dot\gamma(0) = v`;
   :math:`v \leftarrow \pi_h(v + \tfrac{\epsilon}{2}\nabla_h \log r(h))`.
3. :math:`\lambda = \log r(h) + \log p(h) - \tfrac12 v^\top v` at the end and at the start; accept the end point
   with probability :math:`\min(1, e^{\lambda_L - \lambda_0})`.

The kicks use :math:`\nabla \log r` only, as Algorithm 1 writes them; the prior enters through the Metropolis test.
Any kick field that is a gradient keeps the integrator reversible and volume preserving, so the chain targets
:math:`r \cdot p` either way; ``prior_in_kicks=True`` also kicks with :math:`\nabla \log p` (better acceptance for
an informative prior). Gradients are ambient (Euclidean) gradients, from autograd or from the density itself
(:class:`DensityWithGradient`), made Riemannian by :math:`\pi_h`. A proposal whose target is not finite (NaN,
-inf) is rejected.

Many chains run as one batched tensor ``(C, D)``; the target must map ``(C, D) -> (C,)`` with chains independent.
HMC on :math:`\mathbb{R}^n` with a box support is the same kernel on :class:`~bayesgrasp_core.manifolds.Euclidean`
with bounds (straight-line flow reflected on the walls), with the whole log density in the kicks.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch
from torch import Tensor
from tqdm.auto import tqdm

from bayesgrasp_core.manifolds import Euclidean, Manifold

__all__ = ["LogDensity", "DensityWithGradient", "GHMCConfig", "ChainResult", "geodesic_hmc", "hmc_box", "integrate",
           "value_and_grad"]

LogDensity = Callable[[Tensor], Tensor]
"""A log density: points (C, D) -> log values (C,). Chains must be independent (row c depends on h[c] only)."""


@dataclass(frozen=True)
class DensityWithGradient:
    """A log density that brings its own gradient: called, it is ``log_density``; :func:`value_and_grad` takes
    ``value_and_grad`` (points (C, D) -> values (C,), ambient gradients (C, D)) instead of autograd (e.g.
    :mod:`bayesgrasp_core.density_grad`'s hand-written reverse mode)."""

    log_density: LogDensity
    value_and_grad: Callable[[Tensor], tuple[Tensor, Tensor]]

    def __call__(self, h: Tensor) -> Tensor:
        return self.log_density(h)


@dataclass
class GHMCConfig:
    """Settings of (geodesic) HMC. Defaults are the paper's toy-problem values."""

    step_size: float = 0.01
    """epsilon, the integration step."""
    num_steps: int = 20
    """L, leapfrog steps per transition."""
    num_transitions: int = 2000
    """T, transitions per chain, burn-in included."""
    burn_in: int = 1000
    """Transitions discarded at the start of each chain."""
    thin: int = 1
    """Keep every thin-th transition after burn-in."""
    prior_in_kicks: bool = False
    """Also kick with the prior's gradient (Algorithm 1 kicks with grad log r only; both are exact)."""
    show_progress: bool = False
    """Show a tqdm bar over transitions."""

    def __post_init__(self) -> None:
        if not self.step_size > 0.0:
            raise ValueError(f"step_size must be > 0, got {self.step_size}")
        if self.num_steps < 1:
            raise ValueError(f"num_steps must be >= 1, got {self.num_steps}")
        if not 0 <= self.burn_in < self.num_transitions:
            raise ValueError(f"need 0 <= burn_in < num_transitions, got {self.burn_in}, {self.num_transitions}")
        if self.thin < 1:
            raise ValueError(f"thin must be >= 1, got {self.thin}")


@dataclass
class ChainResult:
    """What a run of chains returns.

    Attributes:
        samples: kept states, shape (S, C, D): S = ceil((T - burn_in) / thin) per chain, C chains.
        log_target: log r + log p at the kept states, shape (S, C).
        acceptance_rate: fraction of accepted proposals per chain over all T transitions, shape (C,).
        final: last state of each chain, shape (C, D) (to continue a run).
    """

    samples: Tensor
    log_target: Tensor
    acceptance_rate: Tensor
    final: Tensor

    def flat(self) -> Tensor:
        """All kept samples as one (S * C, D) tensor."""
        return self.samples.reshape(-1, self.samples.shape[-1])


def value_and_grad(fn: LogDensity, h: Tensor) -> tuple[Tensor, Tensor]:
    """fn(h) (C,) and its ambient gradient (C, D), non-finite gradient entries set to 0.

    Works inside ``torch.no_grad()``; the returned tensors are detached. A :class:`DensityWithGradient` gives its
    own gradient.
    """
    def check(value: Tensor) -> None:
        if value.shape != h.shape[:-1]:
            raise ValueError(f"log density must map {tuple(h.shape)} to {tuple(h.shape[:-1])}, got "
                             f"{tuple(value.shape)}")

    if isinstance(fn, DensityWithGradient):
        value, grad = fn.value_and_grad(h.detach())
        check(value)
    else:
        with torch.enable_grad():
            x = h.detach().requires_grad_(True)
            value = fn(x)
            check(value)
            (grad,) = torch.autograd.grad(value.sum(), x, allow_unused=True, materialize_grads=True)
    grad = torch.where(torch.isfinite(grad), grad, torch.zeros_like(grad))
    return value.detach(), grad.detach()


def _zero_log_density(h: Tensor) -> Tensor:
    return torch.zeros(h.shape[:-1], dtype=h.dtype, device=h.device)


def geodesic_hmc(
    manifold: Manifold,
    h0: Tensor,
    log_ratio: LogDensity,
    log_prior: LogDensity | None = None,
    config: GHMCConfig | None = None,
    generator: torch.Generator | None = None,
) -> ChainResult:
    """Run C chains of likelihood-free geodesic HMC (Algorithm 1) from h0.

    Args:
        manifold: the space; h0 must lie on it.
        h0: initial states, shape (C, D).
        log_ratio: log r(S | h, ...), (C, D) -> (C,); its gradient drives the kicks.
        log_prior: log p(h | ...), (C, D) -> (C,); None means uniform (a constant).
        config: integration and run settings.
        generator: the torch generator for momenta and Metropolis draws (seed it for reproducible chains).

    Returns:
        The kept samples, their log targets and per-chain acceptance rates.
    """
    cfg = config if config is not None else GHMCConfig()
    if h0.ndim != 2:
        raise ValueError(f"h0 must have shape (C, D), got {tuple(h0.shape)}")
    prior = log_prior if log_prior is not None else _zero_log_density
    if not bool(manifold.contains(h0).all()):
        raise ValueError("some initial states are not on the manifold (or outside its box)")

    if cfg.prior_in_kicks and log_prior is not None:

        def kick_fn(x: Tensor) -> Tensor:
            return log_ratio(x) + prior(x)

    else:  # without a prior, log r + 0 is log r: the kicks keep its own gradient (a DensityWithGradient's)
        kick_fn = log_ratio

    eps = cfg.step_size
    h = manifold.project_point(h0.detach())
    kick_value, grad = value_and_grad(kick_fn, h)
    log_target = _log_target(h, kick_value, cfg.prior_in_kicks, prior)

    kept_states: list[Tensor] = []
    kept_log_target: list[Tensor] = []
    accepted = torch.zeros(h.shape[0], dtype=torch.long, device=h.device)
    steps: Sequence[int] | tqdm = range(cfg.num_transitions)
    if cfg.show_progress:
        steps = tqdm(steps, desc="gHMC", unit="transition")
    with torch.no_grad():
        for t in steps:
            v0 = manifold.proj(h, torch.randn(h.shape, generator=generator, dtype=h.dtype, device=h.device))
            hk, vk, kick_value_k, gk = integrate(manifold, h, v0, grad, kick_fn, eps, cfg.num_steps)
            log_target_k = _log_target(hk, kick_value_k, cfg.prior_in_kicks, prior)
            lam_k = log_target_k - 0.5 * vk.square().sum(dim=-1)
            lam_0 = log_target - 0.5 * v0.square().sum(dim=-1)
            log_u = torch.log(torch.rand(h.shape[0], generator=generator, dtype=h.dtype, device=h.device))
            accept = (log_u < lam_k - lam_0) & torch.isfinite(lam_k)
            h = torch.where(accept[:, None], hk, h)
            grad = torch.where(accept[:, None], gk, grad)
            log_target = torch.where(accept, log_target_k, log_target)
            accepted += accept.long()
            if t >= cfg.burn_in and (t - cfg.burn_in) % cfg.thin == 0:
                kept_states.append(h.clone())
                kept_log_target.append(log_target.clone())

    return ChainResult(
        samples=torch.stack(kept_states),
        log_target=torch.stack(kept_log_target),
        acceptance_rate=accepted.to(h.dtype) / cfg.num_transitions,
        final=h,
    )


def integrate(
    manifold: Manifold,
    h: Tensor,
    v: Tensor,
    grad: Tensor,
    kick_fn: LogDensity,
    step_size: float,
    num_steps: int,
) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """The geodesic leapfrog of Algorithm 1 (inner loop): num_steps x (half kick, project, geodesic flow, half kick,
    project).

    Args:
        manifold: the space.
        h: start points (C, D) on the manifold.
        v: start velocities (C, D), tangent at h.
        grad: ambient gradient of kick_fn at h (C, D).
        kick_fn: the log density whose gradient drives the kicks, (C, D) -> (C,).
        step_size: epsilon.
        num_steps: L >= 1.

    Returns:
        End points (C, D), end velocities (C, D), kick_fn at the end (C,) and its gradient there (C, D).
    """
    if num_steps < 1:
        raise ValueError(f"num_steps must be >= 1, got {num_steps}")
    value = torch.full(h.shape[:-1], torch.nan, dtype=h.dtype, device=h.device)
    for _ in range(num_steps):
        v = manifold.proj(h, v + 0.5 * step_size * grad)
        h, v = manifold.flow(h, v, step_size)
        h = manifold.project_point(h)
        value, grad = value_and_grad(kick_fn, h)
        v = manifold.proj(h, v + 0.5 * step_size * grad)
    return h, v, value, grad


def _log_target(h: Tensor, kick_value: Tensor, prior_in_kicks: bool, prior: LogDensity) -> Tensor:
    """log r + log p from the kick function's value (which already holds log p when prior_in_kicks)."""
    if prior_in_kicks:
        return kick_value
    with torch.no_grad():
        return kick_value + prior(h)


def hmc_box(
    h0: Tensor,
    log_density: LogDensity,
    lower: Sequence[float] | Tensor,
    upper: Sequence[float] | Tensor,
    config: GHMCConfig | None = None,
    generator: torch.Generator | None = None,
) -> ChainResult:
    """HMC on R^n restricted to the box [lower, upper] (reflective leapfrog), C chains batched.

    Args:
        h0: initial states inside the box, shape (C, n).
        log_density: the unnormalised log target on the box, (C, n) -> (C,).
        lower: the box's lower corner, shape (n,).
        upper: the box's upper corner, shape (n,).
        config: integration and run settings (prior_in_kicks is irrelevant here).
        generator: torch generator for reproducible chains.
    """
    box = Euclidean(h0.shape[-1], lower, upper)
    return geodesic_hmc(box, h0, log_density, None, config, generator)
