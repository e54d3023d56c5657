"""The ascent of the success odds (bayesgrasp_core.odds_ascent, ``choose_by = "success_odds_ascended"``): it climbs
m + log p(o=1 | x) from the candidates of highest odds, and the choice among the climbed points and the others never
has lower odds than the choice among the others alone."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels, GraspPosterior, PlanConfig, camera_centre_S

FIXTURE = Path(__file__).parent / "fixtures" / "scene_test_seed0.npz"


def _frame() -> tuple[dict, np.ndarray]:
    frame = dict(np.load(FIXTURE))
    return frame, frame["depth_mm"].astype(np.float32) / 1000.0


def test_the_climb_never_lowers_its_objective_and_stays_on_the_manifold() -> None:
    from bayesgrasp_core.odds_ascent import OddsAscentConfig, ascend_odds, success_margins
    from bayesgrasp_core.perception import depth_to_cloud_S

    frame, depth = _frame()
    models = GraspModels.load(DEFAULT_WEIGHTS_DIR)
    points_S, _ = depth_to_cloud_S(depth, frame["mask"], frame["K"], frame["T_WC"], frame["T_WS"])
    post = GraspPosterior(models, points_S[:2048], PlanConfig(), camera_centre_S(frame["T_WC"], frame["T_WS"]))
    g = torch.Generator().manual_seed(0)
    h = post.sample_prior(16, g)
    with torch.no_grad():
        margins = success_margins(post, h)
    margins[3] = float("nan")  # a candidate the heads could not score never starts
    climbed = ascend_odds(post, h, margins, OddsAscentConfig(starts=4))
    assert climbed.h.shape == (4, 5)
    starts = h[torch.argsort(torch.nan_to_num(margins, nan=-math.inf), descending=True)[:4]]
    with torch.no_grad():
        before = success_margins(post, starts) + post.log_prior(starts)
        after = climbed.success_margins + (climbed.log_posterior - climbed.log_ratio)
    assert torch.all(after >= before - 1e-5), (before, after)  # Armijo: a step is only taken uphill
    assert torch.allclose(climbed.h[:, 3:].norm(dim=-1), torch.ones(4), atol=1e-5)  # q on S^1
    assert torch.all(climbed.h[:, :3] >= post.lower - 1e-6) and torch.all(climbed.h[:, :3] <= post.upper + 1e-6)
    none = ascend_odds(post, h[:2], torch.full((2,), float("nan")), OddsAscentConfig())
    assert none.h.shape == (0, 5) and none.success_margins.shape == (0,)
    with pytest.raises(ValueError, match="starts"):
        OddsAscentConfig(starts=0)


def test_choosing_among_the_climbed_points_too_never_lowers_the_chosen_odds() -> None:
    from bayesgrasp_core.candidates import ranked_rows
    from bayesgrasp_core.posterior import plan

    frame, depth = _frame()
    models = GraspModels.load(DEFAULT_WEIGHTS_DIR)
    results = {choice: plan(depth, frame["K"], frame["T_WC"], frame["T_WS"], models,
                            PlanConfig(seed=3, posterior_chains=4, choose_by=choice))
               for choice in ("success_odds_sampled", "success_odds_ascended")}
    climbed, sampled = results["success_odds_ascended"], results["success_odds_sampled"]
    assert np.allclose(climbed.map_modes, sampled.map_modes)  # the same plan until the climb
    assert np.allclose(climbed.sampled_success_margins, sampled.sampled_success_margins)
    assert climbed.ascended.shape == (PlanConfig().odds_ascent.starts, 5)
    assert climbed.ascended_success_margins.shape == climbed.ascended_log_posterior.shape == (len(climbed.ascended),)
    assert len(sampled.ascended) == 0 and "odds_ascent" in climbed.timings_ms
    best, rows = ranked_rows(climbed, 1000)
    before, _ = ranked_rows(sampled, 1000)
    assert best.success_probability >= before.success_probability - 1e-9
    top = max(climbed.ascended_success_margins.max(), climbed.sampled_success_margins.max(),
              climbed.map_mode_success_margins().max())
    assert best.success_probability == pytest.approx(1.0 / (1.0 + math.exp(-top)), abs=1e-6)
    assert [r.success_probability for r in rows] == sorted((r.success_probability for r in rows), reverse=True)
