"""Shared checks of RequestGrasp answers (test_infer_node, test_reliability_corpus)."""

from __future__ import annotations

import pytest

from bayesgrasp_core.plan_types import ODDS_CHOICES, SERVED_CHOICE, PlanConfig


def map_log_posterior(answer) -> float:  # noqa: ANN001 - a RequestGrasp.Response
    """The MAP's log posterior as infer_node's answer message states it ("ok: MAP log posterior X, ...")."""
    return float(answer.message.split("MAP log posterior ")[1].split(",")[0])


def assert_best_is_served(answer, choose_by: str = SERVED_CHOICE) -> None:  # noqa: ANN001 - a RequestGrasp.Response
    """best is among the candidates and is what the served choice picks: by success odds (any of ODDS_CHOICES), the
    first candidate, of the highest success probability; by the posterior, the first of them with an approach_weight
    above 0, else the MAP (the paper's grasp, which a posterior sample may outrank in candidates)."""
    assert answer.best in answer.candidates
    if choose_by in ODDS_CHOICES:
        assert answer.best == answer.candidates[0]
        assert answer.best.success_probability == max(c.success_probability for c in answer.candidates)
    elif PlanConfig().approach_weight > 0.0:
        assert answer.best == answer.candidates[0]
    else:
        assert answer.best.log_posterior == pytest.approx(map_log_posterior(answer), abs=0.006)


def assert_served_order(answer, choose_by: str = SERVED_CHOICE) -> None:  # noqa: ANN001 - a RequestGrasp.Response
    """The candidates in the served order: by success odds, those the choice scored (the MAP ascent's end points, with
    success_odds_sampled the plan's samples too, with success_odds_ascended also the odds ascent's points) first by
    their success probability, then the rest by score; by the posterior, all by score."""
    if choose_by in ODDS_CHOICES:
        scored = [c.success_probability >= 0.0 for c in answer.candidates]  # -1: not computed
        assert scored == sorted(scored, reverse=True), scored  # the end points lead
        odds = [c.success_probability for c, s in zip(answer.candidates, scored) if s]
        assert odds == sorted(odds, reverse=True)
        rest = [c.score for c, s in zip(answer.candidates, scored) if not s]
    else:
        rest = [c.score for c in answer.candidates]
    assert rest == sorted(rest, reverse=True)
