"""The candidates of a RequestGrasp answer: ``best`` is the MAP (Riemannian gradient ascent's optimum, as the
service documents), ``candidates`` the MAP and the best samples ranked by log posterior (a posterior sample can
score higher than the MAP: the ascent is local), without duplicates: two grasps whose positions agree within
``dedup_position_m`` per axis and yaws within ``dedup_yaw_rad`` are one (the MAP ascent starts from the best samples,
and a sample already at an optimum comes back as the MAP)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bayesgrasp_core.posterior import PlanResult

__all__ = ["CandidateConfig", "Row", "ranked_rows"]


@dataclass(frozen=True)
class CandidateConfig:
    dedup_position_m: float = 1e-4
    dedup_yaw_rad: float = 1e-3


@dataclass(frozen=True)
class Row:
    """One candidate: h = (x, y, z, cos, sin) and its scores."""

    h: tuple[float, ...]
    log_posterior: float
    log_ratio: float
    log_prior: float

    @property
    def yaw(self) -> float:
        return math.atan2(self.h[4], self.h[3])


def _same(a: Row, b: Row, cfg: CandidateConfig) -> bool:
    dyaw = abs(math.remainder(a.yaw - b.yaw, 2 * math.pi))
    return max(abs(u - v) for u, v in zip(a.h[:3], b.h[:3])) <= cfg.dedup_position_m and dyaw <= cfg.dedup_yaw_rad


def ranked_rows(result: PlanResult, max_candidates: int, cfg: CandidateConfig = CandidateConfig()) -> tuple[Row, list[Row]]:
    """(the MAP, the ranked unique candidates with the MAP among them, at most max_candidates >= 1)."""
    best = Row(tuple(float(v) for v in result.h_map), float(result.log_posterior_map), float(result.log_ratio_map),
               float(result.log_prior_map))
    if len(result.samples):  # the posterior samples
        h, lp, lr = result.samples, result.sample_log_posterior, result.sample_log_ratio
    else:  # no posterior sampling: the prior samples
        h, lp, lr = result.prior_samples, result.prior_log_posterior, result.prior_log_ratio
    order = np.argsort(-np.asarray(lp, dtype=float), kind="stable")
    kept = [best]
    for i in order:
        if len(kept) >= max(1, max_candidates):
            break
        row = Row(tuple(float(v) for v in h[i]), float(lp[i]), float(lr[i]), float(lp[i] - lr[i]))
        if not all(math.isfinite(v) for v in (*row.h, row.log_posterior)):
            continue
        if not any(_same(row, k, cfg) for k in kept):
            kept.append(row)
    return best, sorted(kept, key=lambda r: r.log_posterior, reverse=True)
