"""The candidates of a RequestGrasp answer: ``candidates`` the MAP and the best samples ranked by their score, without
duplicates (with an approach gate, those whose approach it blocks behind the others), and ``best`` the first of them.
The score (:mod:`bayesgrasp_core.plan_types`) is s(h) = log p^(h) - lambda x (the occupancy of the hand's swept
volume) with the lambda the plan was made with; with lambda = 0 it is the log posterior and ``best`` is the MAP
(Riemannian gradient ascent's optimum, the paper's grasp; a posterior sample can then score higher than the MAP and
rank above it: the ascent is local). Duplicates: two grasps whose positions agree within ``dedup_position_m`` per axis
and yaws within ``dedup_yaw_rad`` are one (the MAP ascent starts from the best samples, and a sample already at an
optimum comes back as the MAP)."""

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
    """One candidate: h = (x, y, z, cos, sin), its posterior terms, the occupancy of its approach and between its
    fingers, and its ranking score log_posterior - approach_weight x approach_occupancy - miss_weight x (1 -
    closing_occupancy) (:mod:`bayesgrasp_core.plan_types`)."""

    h: tuple[float, ...]
    log_posterior: float
    log_ratio: float
    log_prior: float
    approach_occupancy: float = 0.0
    score: float = 0.0
    closing_occupancy: float = 0.0

    @property
    def yaw(self) -> float:
        return math.atan2(self.h[4], self.h[3])


def _same(a: Row, b: Row, cfg: CandidateConfig) -> bool:
    dyaw = abs(math.remainder(a.yaw - b.yaw, 2 * math.pi))
    return max(abs(u - v) for u, v in zip(a.h[:3], b.h[:3])) <= cfg.dedup_position_m and dyaw <= cfg.dedup_yaw_rad


def ranked_rows(result: PlanResult, max_candidates: int, cfg: CandidateConfig = CandidateConfig()) -> tuple[Row, list[Row]]:
    """(the best grasp, the ranked unique candidates with the MAP among them, at most max_candidates >= 1): the
    samples of highest score fill the list; with the plan's approach gate those whose swept volume's occupancy
    exceeds it then go behind the others; best is its first row, or the MAP when the plan has no weight and no gate."""
    weight, miss = float(result.approach_weight), float(result.miss_weight)

    def scores(log_post, swept, closing):  # noqa: ANN001, ANN202 - floats or (N,) arrays alike
        return log_post - weight * swept - miss * (1.0 - closing)

    map_score = float(scores(float(result.log_posterior_map), float(result.approach_occupancy_map),
                             float(result.closing_occupancy_map)))
    best = Row(tuple(float(v) for v in result.h_map), float(result.log_posterior_map), float(result.log_ratio_map),
               float(result.log_prior_map), float(result.approach_occupancy_map), map_score,
               float(result.closing_occupancy_map))
    if len(result.samples):  # the posterior samples
        h, lp, lr = result.samples, result.sample_log_posterior, result.sample_log_ratio
        occ, closing = result.sample_approach_occupancy, result.sample_closing_occupancy
    else:  # no posterior sampling: the prior samples
        h, lp, lr = result.prior_samples, result.prior_log_posterior, result.prior_log_ratio
        occ, closing = result.prior_approach_occupancy, result.prior_closing_occupancy
    lp = np.asarray(lp, dtype=float)
    occ = np.asarray(occ, dtype=float) if len(occ) == len(lp) else np.zeros(len(lp))
    closing = np.asarray(closing, dtype=float) if len(closing) == len(lp) else np.zeros(len(lp))
    score = scores(lp, occ, closing)
    order = np.argsort(-score, kind="stable")
    kept = [best]
    for i in order:
        if len(kept) >= max(1, max_candidates):
            break
        row = Row(tuple(float(v) for v in h[i]), float(lp[i]), float(lr[i]), float(lp[i] - lr[i]), float(occ[i]),
                  float(score[i]), float(closing[i]))
        if not all(math.isfinite(v) for v in (*row.h, row.log_posterior, row.score)):
            continue
        if not any(_same(row, k, cfg) for k in kept):
            kept.append(row)
    ranked = sorted(kept, key=lambda r: r.score, reverse=True)
    gate = result.approach_gate
    if gate is not None:  # the free candidates first, each group in the score's order (sorted() is stable)
        ranked = sorted(ranked, key=lambda r: r.approach_occupancy > gate)
    return (ranked[0] if weight > 0.0 or miss > 0.0 or gate is not None else best), ranked
