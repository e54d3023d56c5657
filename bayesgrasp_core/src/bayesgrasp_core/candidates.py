"""The candidates of a RequestGrasp answer: ``candidates`` the MAP and the best samples ranked by their score, without
duplicates (with an approach gate, those whose approach it blocks behind the others), and ``best`` the first of them.
The score (:mod:`bayesgrasp_core.plan_types`) is s(h) = log p^(h) - lambda x (the occupancy of the hand's swept
volume) with the lambda the plan was made with; with lambda = 0 it is the log posterior and ``best`` is the MAP
(Riemannian gradient ascent's optimum, the paper's grasp; a posterior sample can then score higher than the MAP and
rank above it: the ascent is local). Duplicates: two grasps whose positions agree within ``dedup_position_m`` per axis
and yaws within ``dedup_yaw_rad`` are one (the MAP ascent starts from the best samples, and a sample already at an
optimum comes back as the MAP).

With the plan's unseen-side check (``PlanConfig.hidden_side``, :class:`bayesgrasp_core.approach.UnseenSideCheck`) the
end points of the MAP ascent join the list too, and the candidates whose approach hits the object cloud continued
behind itself go behind the others (after the gate's groups): ``best`` is then the first free candidate.

With ``PlanConfig.choose_by = "success_odds"`` the end points of the MAP ascent lead the list, by their success odds
mean_k (f_1 - f_0) (the ratio's two heads, :meth:`bayesgrasp_core.plan_types.PlanResult.map_mode_success_margins`),
each with its ``success_probability`` sigma(f_1 - f_0), then the samples by score; ``best`` is the first of them
(:func:`success_odds_choice`): the ascent maximised f_1 + log p(o=1 | x, P), and f_0 is a second opinion on its end
points that it did not optimise. With ``"success_odds_sampled"`` the plan's samples (the gHMC samples, else the prior
samples) join the end points in that lead, each by its own odds (``PlanResult.sampled_success_margins``); with
``"success_odds_ascended"`` the points the odds ascent climbed to as well (``PlanResult.ascended``,
:mod:`bayesgrasp_core.odds_ascent`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from bayesgrasp_core.plan_types import ODDS_CHOICES, SAMPLED_ODDS_CHOICES
from bayesgrasp_core.posterior import PlanResult

__all__ = ["DEFAULT_MAX_CANDIDATES", "CandidateConfig", "Row", "ranked_rows", "success_odds_choice"]

DEFAULT_MAX_CANDIDATES = 10
"""How many candidates an answer holds unless asked otherwise (infer_node's ``max_candidates``)."""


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
    hidden_blocked: bool = False
    """Whether the approach hits the object cloud continued behind itself (False without the unseen-side check)."""
    success_probability: float | None = None
    """sigma(mean_k (f_1 - f_0)), the ratio's success odds against a base rate of 1/2, where the plan scored both
    heads (the MAP ascent's end points); None elsewhere (not nan: rows compare equal)."""

    @property
    def yaw(self) -> float:
        return math.atan2(self.h[4], self.h[3])


def _same(a: Row, b: Row, cfg: CandidateConfig) -> bool:
    dyaw = abs(math.remainder(a.yaw - b.yaw, 2 * math.pi))
    return max(abs(u - v) for u, v in zip(a.h[:3], b.h[:3])) <= cfg.dedup_position_m and dyaw <= cfg.dedup_yaw_rad


def success_odds_choice(result: PlanResult) -> int | None:
    """The index of the MAP ascent's end point (``result.map_modes``) of highest success odds mean_k (f_1 - f_0)
    among those of finite log posterior; None when the plan scored no heads (no ratio) or none is finite."""
    if result.map_mode_member_logits.shape[0] == 0 or len(result.map_modes) == 0:
        return None
    finite = np.isfinite(result.map_mode_log_posterior) if len(result.map_mode_log_posterior) else np.ones(
        len(result.map_modes), dtype=bool)
    margins = np.where(finite, result.map_mode_success_margins(), -np.inf)
    return int(np.argmax(margins)) if np.isfinite(margins).any() else None


def _odds_rows(result: PlanResult) -> list[Row]:
    """The candidates the plan's choice ranks by success odds, as rows by descending odds: the MAP ascent's end
    points of finite log posterior (the first is :func:`success_odds_choice`'s), and with ``"success_odds_sampled"``
    the plan's sampled candidates too (:func:`_sampled`; an end point first on a tie); none when the plan scored no
    heads."""
    h, lp, lr, odds = result.map_modes, result.map_mode_log_posterior, result.map_mode_log_ratio, _odds(result)
    if result.choose_by in SAMPLED_ODDS_CHOICES and len(result.sampled_success_margins):
        sh, slp, slr = _sampled(result)[:3]
        h, lp, lr = np.vstack([h, sh]), np.concatenate([lp, slp]), np.concatenate([lr, slr])
        odds = np.concatenate([odds, _sigmoid(np.asarray(result.sampled_success_margins))])
    if len(result.ascended):  # the odds ascent's points (choose_by "success_odds_ascended")
        h, lp = np.vstack([h, result.ascended]), np.concatenate([lp, result.ascended_log_posterior])
        lr = np.concatenate([lr, result.ascended_log_ratio])
        odds = np.concatenate([odds, _sigmoid(np.asarray(result.ascended_success_margins))])
    rows = []
    for i in np.argsort(-odds, kind="stable"):
        if math.isfinite(float(lp[i])) and math.isfinite(odds[i]):
            rows.append(Row(tuple(float(v) for v in h[i]), float(lp[i]), float(lr[i]), float(lp[i] - lr[i]),
                            score=float(lp[i]), success_probability=float(odds[i])))
    return rows


def _sampled(result: PlanResult) -> tuple[np.ndarray, ...]:
    """The plan's sampled candidates (h, log posterior, log ratio, approach and closing occupancies): the posterior
    samples, or without posterior sampling the prior samples."""
    if len(result.samples):
        return (result.samples, result.sample_log_posterior, result.sample_log_ratio, result.sample_approach_occupancy,
                result.sample_closing_occupancy)
    return (result.prior_samples, result.prior_log_posterior, result.prior_log_ratio, result.prior_approach_occupancy,
            result.prior_closing_occupancy)


def ranked_rows(result: PlanResult, max_candidates: int, cfg: CandidateConfig = CandidateConfig()) -> tuple[Row, list[Row]]:
    """(the best grasp, the ranked unique candidates with the MAP among them, at most max_candidates >= 1): the
    samples of highest score fill the list (with the unseen-side check the MAP ascent's end points first), ranked by
    score; with the plan's approach gate those whose swept volume's occupancy exceeds it then go behind the others,
    with the unseen-side check those whose approach it blocks; best is its first row, or the MAP when the plan has no
    weight, no gate and no unseen-side check. Choosing by success odds (``result.choose_by``), the MAP ascent's end
    points lead by their odds and best is the first of them (:func:`success_odds_choice`)."""
    weight, miss = float(result.approach_weight), float(result.miss_weight)

    def scores(log_post, swept, closing):  # noqa: ANN001, ANN202 - floats or (N,) arrays alike
        return log_post - weight * swept - miss * (1.0 - closing)

    map_score = float(scores(float(result.log_posterior_map), float(result.approach_occupancy_map),
                             float(result.closing_occupancy_map)))
    best = Row(tuple(float(v) for v in result.h_map), float(result.log_posterior_map), float(result.log_ratio_map),
               float(result.log_prior_map), float(result.approach_occupancy_map), map_score,
               float(result.closing_occupancy_map), success_probability=_known(result.success_probability_map))
    h, lp, lr, occ, closing = _sampled(result)
    leading = _odds_rows(result) if result.choose_by in ODDS_CHOICES else []
    groups = [_group(h, lp, lr, occ, closing, scores)]
    if leading:  # the candidates by their success odds lead (the MAP is one of them), then the samples
        kept = []
        for row in leading + groups[0]:
            if len(kept) >= max(1, max_candidates):
                break
            if not any(_same(row, k, cfg) for k in kept):
                kept.append(row)
        return kept[0], kept
    kept = [best]
    if result.hidden_check is not None and len(result.map_modes) == len(result.map_mode_log_ratio):
        groups.insert(0, _group(result.map_modes, result.map_mode_log_posterior, result.map_mode_log_ratio,
                                result.map_mode_approach_occupancy, result.map_mode_closing_occupancy, scores,
                                _odds(result)))
    for rows in groups:
        for row in rows:
            if len(kept) >= max(1, max_candidates):
                break
            if not any(_same(row, k, cfg) for k in kept):
                kept.append(row)
    ranked = sorted(kept, key=lambda r: r.score, reverse=True)
    gate = result.approach_gate
    if gate is not None:  # the free candidates first, each group in the score's order (sorted() is stable)
        ranked = sorted(ranked, key=lambda r: r.approach_occupancy > gate)
    if result.hidden_check is not None:  # then those the unseen side leaves free first
        blocked = result.hidden_check.blocked(np.array([r.h for r in ranked]))
        ranked = sorted((replace(r, hidden_blocked=bool(b)) for r, b in zip(ranked, blocked)),
                        key=lambda r: r.hidden_blocked)
    checked = weight > 0.0 or miss > 0.0 or gate is not None or result.hidden_check is not None
    return (ranked[0] if checked else best), ranked


def _known(probability: float) -> float | None:
    """probability, or None where it is nan (not computed)."""
    return probability if math.isfinite(probability) else None


def _odds(result: PlanResult) -> np.ndarray:
    """sigma(mean_k (f_1 - f_0)) at the MAP ascent's end points (M,); nan where the plan scored no heads."""
    if result.map_mode_member_logits.shape[0] == 0:
        return np.full(len(result.map_modes), math.nan)
    return _sigmoid(result.map_mode_success_margins())


def _sigmoid(margins: np.ndarray) -> np.ndarray:
    """sigma(m) = 1 / (1 + e^-m), the success probability of log odds m (any shape)."""
    return 1.0 / (1.0 + np.exp(-margins))


def _group(h, log_post, log_ratio, occupancy, closing, scores,  # noqa: ANN001 - arrays of one group
           odds=None) -> list[Row]:  # noqa: ANN001
    """The finite rows (by descending score) of candidates h (N, 5) with their terms (N,) (occupancies: zeros when
    their length is not N; odds, their success probabilities, nan when None)."""
    lp = np.asarray(log_post, dtype=float)
    occ = np.asarray(occupancy, dtype=float) if len(occupancy) == len(lp) else np.zeros(len(lp))
    closing = np.asarray(closing, dtype=float) if len(closing) == len(lp) else np.zeros(len(lp))
    score = scores(lp, occ, closing)
    rows = []
    for i in np.argsort(-score, kind="stable"):
        row = Row(tuple(float(v) for v in h[i]), float(lp[i]), float(log_ratio[i]), float(lp[i] - log_ratio[i]),
                  float(occ[i]), float(score[i]), float(closing[i]),
                  success_probability=None if odds is None else _known(float(odds[i])))
        if all(math.isfinite(v) for v in (*row.h, row.log_posterior, row.score)):
            rows.append(row)
    return rows
