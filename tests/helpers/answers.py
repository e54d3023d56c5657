"""Shared checks of RequestGrasp answers (test_infer_node, test_reliability_corpus)."""

from __future__ import annotations

import pytest

from bayesgrasp_core.plan_types import PlanConfig


def map_log_posterior(answer) -> float:  # noqa: ANN001 - a RequestGrasp.Response
    """The MAP's log posterior as infer_node's answer message states it ("ok: MAP log posterior X, ...")."""
    return float(answer.message.split("MAP log posterior ")[1].split(",")[0])


def assert_best_is_served(answer) -> None:  # noqa: ANN001 - a RequestGrasp.Response
    """best is among the candidates and is what the served ranking picks: the first of them with an approach_weight
    above 0, else the MAP (the paper's grasp, which a posterior sample may outrank in candidates)."""
    assert answer.best in answer.candidates
    if PlanConfig().approach_weight > 0.0:
        assert answer.best == answer.candidates[0]
    else:
        assert answer.best.log_posterior == pytest.approx(map_log_posterior(answer), abs=0.006)
