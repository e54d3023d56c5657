r"""Ascent of the success odds from a plan's best candidates (beyond the paper; ``PlanConfig.choose_by =
"success_odds_ascended"``, the benchmark's ``full_margin_ascent``, a candidate method).

The paper's MAP ascends the log posterior f_1(h) + log p(o=1 | x, P), which among good grasps is nearly flat in
their success (docs/training.md, "Why the posterior's mode cannot order good grasps"); ``success_odds_sampled``
chooses by the ensemble's log odds m(h) = mean_k (f_1^k(h) - f_0^k(h)) = log p(S=1 | h, P) / p(S=0 | h, P) among the
candidates the posterior made. This module climbs the odds themselves from the ``starts`` candidates of highest
odds, by the same Riemannian gradient ascent on R^3 x S^1 (:func:`bayesgrasp_core.optim.riemannian_gradient_ascent`,
the position in units of ``PlanConfig.position_scale_m``):

.. math::  g(h) = m(h) + \log p(o = 1 \mid x, P),

the occupancy prior's term keeping the climb on the objects (it is about 0 inside them and falls steeply outside,
where the ratio never saw a trial and its odds extrapolate). The climbed points join the candidates; they are
ranked, like the others, by m alone (:mod:`bayesgrasp_core.candidates`), so the choice's odds never fall below
``success_odds_sampled``'s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import torch
from torch import Tensor

from bayesgrasp_core.optim import MAPConfig, riemannian_gradient_ascent

if TYPE_CHECKING:  # the posterior imports this module
    from bayesgrasp_core.posterior import GraspPosterior

__all__ = ["AscendedCandidates", "OddsAscentConfig", "ascend_odds", "mean_margins", "success_margins"]


@dataclass(frozen=True)
class OddsAscentConfig:
    """Settings of the odds ascent."""

    starts: int = 8
    """The candidates of highest odds the climb starts from (as many as the MAP ascent's starts)."""
    ascent: MAPConfig = field(default_factory=lambda: MAPConfig(max_iters=20, initial_step=1e-2))
    """The MAP ascent's settings (``PlanConfig.map``): 20 Armijo steps, as the MAP's latency allows."""

    def __post_init__(self) -> None:
        if self.starts < 1:
            raise ValueError(f"odds ascent starts must be >= 1, got {self.starts}")


class AscendedCandidates(NamedTuple):
    """The climbed points h (A, 5), their log posterior, log ratio f_1 and log odds m, each (A,)."""

    h: Tensor
    log_posterior: Tensor
    log_ratio: Tensor
    success_margins: Tensor


def mean_margins(member_logits: Tensor) -> Tensor:
    """m = mean_k (f_1^k - f_0^k) of every member's (f_0, f_1), member_logits (K, ..., 2); shape (...)."""
    return (member_logits[..., 1] - member_logits[..., 0]).mean(dim=0)


def success_margins(post: GraspPosterior, h: Tensor) -> Tensor:
    """m(h) = mean_k (f_1^k - f_0^k) for h (..., 5), differentiable; shape (...)."""
    return mean_margins(post.member_logits(h))


def ascend_odds(post: GraspPosterior, h: Tensor, margins: Tensor, cfg: OddsAscentConfig) -> AscendedCandidates:
    """Climb g = m + log p(o=1 | x) from the ``cfg.starts`` candidates h (N, 5) of highest odds margins (N,) (the
    non-finite ones never start); empty when none is finite."""
    finite = torch.isfinite(margins)
    order = torch.argsort(torch.where(finite, margins, torch.full_like(margins, -torch.inf)), descending=True)
    starts = h[order[: min(cfg.starts, int(finite.sum()))]]
    if len(starts) == 0:
        empty = h.new_zeros(0)
        return AscendedCandidates(h[:0], empty, empty, empty)

    def objective(h_scaled: Tensor) -> Tensor:
        h_ = post.from_scaled(h_scaled)
        return success_margins(post, h_) + post.log_prior(h_)

    res = riemannian_gradient_ascent(post.scaled_manifold, post.to_scaled(starts), objective, cfg.ascent)
    climbed = post.from_scaled(res.h).detach()
    with torch.no_grad():
        log_r, log_p = post.log_terms(climbed)
        return AscendedCandidates(climbed, log_r + log_p, log_r, success_margins(post, climbed))
