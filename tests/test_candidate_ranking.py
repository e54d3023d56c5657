"""The candidates' ranking (bayesgrasp_core.candidates): by log posterior minus approach_weight x the swept volume's
occupancy (and miss_weight x how empty the region between the fingers is), the approach gate moving the candidates
whose swept volume's occupancy exceeds it behind the others; the best grasp is the first of them, or the MAP when the
weights are 0 and there is no gate (the paper's choice)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from bayesgrasp_core.candidates import ranked_rows
from bayesgrasp_core.posterior import PlanConfig, PlanResult


def _h(x: float, yaw: float) -> list[float]:
    return [x, 0.15, 0.08, math.cos(yaw), math.sin(yaw)]


def _result(weight: float) -> PlanResult:
    """The MAP (log p^ 3, approach occupied 0.9) and three samples: 2.5 / 0.0, 2.9 / 0.5, 1.0 / 0.0."""
    samples = np.array([_h(0.10, 0.0), _h(0.12, 1.0), _h(0.14, 2.0)])
    log_post = np.array([2.5, 2.9, 1.0])
    return PlanResult(h_map=np.array(_h(0.15, 0.3)), log_posterior_map=3.0, log_ratio_map=1.0, log_prior_map=2.0,
                      samples=samples, sample_log_posterior=log_post, sample_log_ratio=log_post - 1.0,
                      prior_samples=np.zeros((0, 5)), prior_log_posterior=np.zeros(0), prior_log_ratio=np.zeros(0),
                      num_object_points=100, timings_ms={}, acceptance_rate=0.5, approach_weight=weight,
                      approach_occupancy_map=0.9, sample_approach_occupancy=np.array([0.0, 0.5, 0.0]),
                      prior_approach_occupancy=np.zeros(0))


def test_the_weight_moves_an_occupied_approach_down_the_list() -> None:
    best, rows = ranked_rows(_result(10.0), 10)
    assert [round(r.h[0], 2) for r in rows] == [0.10, 0.14, 0.12, 0.15]  # scores 2.5, 1.0, -2.1, -6.0
    assert best == rows[0] and best.score == pytest.approx(2.5) and best.approach_occupancy == 0.0
    assert rows[-1].score == pytest.approx(3.0 - 10.0 * 0.9)
    best_two, rows_two = ranked_rows(_result(10.0), 2)  # the MAP and the best sample
    assert best_two == best and len(rows_two) == 2


def test_without_the_weight_the_ranking_is_the_papers() -> None:
    best, rows = ranked_rows(_result(0.0), 10)
    assert best.h[0] == pytest.approx(0.15)  # the MAP
    assert [r.log_posterior for r in rows] == [3.0, 2.9, 2.5, 1.0]
    assert all(r.score == r.log_posterior for r in rows)


def test_a_result_without_occupancies_ranks_by_log_posterior() -> None:
    result = _result(10.0)
    result.sample_approach_occupancy = np.zeros(0)  # an older PlanResult, built without the check
    _, rows = ranked_rows(result, 10)
    assert [r.log_posterior for r in rows][:2] == [2.9, 2.5]


def test_the_miss_weight_moves_a_grasp_that_closes_on_air_down_the_list() -> None:
    result = _result(10.0)
    result.miss_weight = 5.0
    result.closing_occupancy_map = 1.0
    result.sample_closing_occupancy = np.array([0.0, 1.0, 1.0])  # the first sample would close on nothing
    best, rows = ranked_rows(result, 10)
    # scores: 2.5 - 5, 2.9 - 5 x 0.5 - 0, 1.0, 3.0 - 9.0
    assert [round(r.h[0], 2) for r in rows] == [0.14, 0.12, 0.10, 0.15]
    assert best == rows[0] and best.closing_occupancy == 1.0
    assert rows[2].score == pytest.approx(2.5 - 5.0) and rows[2].closing_occupancy == 0.0
    result.approach_weight = 0.0  # the miss term alone also ranks (the MAP is then not the best grasp)
    best, rows = ranked_rows(result, 10)
    assert best == rows[0] and best.h[0] == pytest.approx(0.15)  # 3.0 - 0: the MAP closes on the object


def test_the_gate_moves_the_blocked_candidates_behind_the_free_ones_in_the_papers_order() -> None:
    result = _result(0.0)
    result.approach_gate = 0.4  # occupancies: the MAP 0.9, the samples 0.0, 0.5, 0.0
    best, rows = ranked_rows(result, 10)
    assert [r.log_posterior for r in rows] == [2.5, 1.0, 3.0, 2.9]  # free by log p^, then blocked by log p^
    assert best == rows[0] and best.approach_occupancy == 0.0
    best_two, rows_two = ranked_rows(result, 2)  # it looks no further than the list: the MAP and the best sample
    assert [r.log_posterior for r in rows_two] == [3.0, 2.9] and best_two == rows_two[0]  # none free: the first
    result.approach_gate = 0.95  # every candidate free: the paper's order and the MAP
    best, rows = ranked_rows(result, 10)
    assert [r.log_posterior for r in rows] == [3.0, 2.9, 2.5, 1.0] and best.h[0] == pytest.approx(0.15)


def test_full_gated_executes_the_first_free_of_the_ranked_candidates() -> None:
    from sim_bridge.sim.methods import GATE_CANDIDATES, PosteriorPolicy

    result = _result(0.0)
    result.approach_gate = 0.4
    assert GATE_CANDIDATES >= 4 and np.allclose(PosteriorPolicy._top_ranked(result), _h(0.10, 0.0))
    result.approach_gate = None  # the paper's ranking: the MAP
    assert np.allclose(PosteriorPolicy._top_ranked(result), result.h_map)


@pytest.mark.parametrize("gate", [0.0, 1.0, -0.1, math.nan])
def test_a_gate_outside_zero_one_is_refused_with_a_reason(gate: float) -> None:
    with pytest.raises(ValueError, match="approach_gate"):
        PlanConfig(approach_gate=gate)
    assert PlanConfig(approach_gate=0.1).checks_approach and not PlanConfig().checks_approach


@pytest.mark.parametrize("weight", [-1.0, math.inf, math.nan])
def test_a_bad_weight_is_refused_with_a_reason(weight: float) -> None:
    with pytest.raises(ValueError, match="approach_weight"):
        PlanConfig(approach_weight=weight)
    with pytest.raises(ValueError, match="miss_weight"):
        PlanConfig(miss_weight=weight)


@pytest.mark.parametrize("num_samples,chains", [(0, 0), (1, 1), (10, 1), (11, 2), (320, 32)])
def test_num_samples_become_enough_chains(num_samples: int, chains: int) -> None:
    cfg = PlanConfig()
    cfg.set_num_samples(num_samples)
    assert cfg.posterior_chains == chains
    assert cfg.posterior_chains * cfg.samples_per_chain() >= num_samples


def test_a_negative_sample_count_is_refused() -> None:
    with pytest.raises(ValueError, match="num_samples"):
        PlanConfig().set_num_samples(-1)



def test_the_likeliest_candidate_is_the_one_of_highest_log_ratio_the_map_winning_ties() -> None:
    from sim_bridge.sim.methods import PosteriorPolicy

    result = _result(0.0)  # log r: the MAP 1.0, the samples 1.5, 1.9, 0.0
    assert np.allclose(PosteriorPolicy._likeliest(result), _h(0.12, 1.0))
    tied = replace(result, sample_log_ratio=np.array([1.0, 0.5, 1.0]))
    assert np.allclose(PosteriorPolicy._likeliest(tied), result.h_map)
    none = replace(result, samples=np.zeros((0, 5)), sample_log_ratio=np.zeros(0))
    assert np.allclose(PosteriorPolicy._likeliest(none), result.h_map)


def test_full_hidden_passes_over_a_grasp_whose_far_finger_lands_behind_the_seen_face() -> None:
    """full_hidden: the first candidate free of the object cloud continued away from the camera (the seen face of an
    object at x = 0.15 with the camera far along -x); full_checked's frame cloud holds only the face."""
    from bayesgrasp_core.frames import make_transform
    from sim_bridge.sim.geometry import WorkspaceConfig
    from sim_bridge.sim.methods import PosteriorPolicy
    from sim_bridge.sim.policies import Observation

    ws = WorkspaceConfig()
    T_WC = ws.T_WS @ make_transform(np.eye(3), np.array([-1.0, 0.15, 0.6]))  # only its optical centre is read
    y, z = np.meshgrid(np.linspace(0.145, 0.155, 6), np.linspace(0.06, 0.09, 6))
    face_S = np.column_stack([np.full(y.size, 0.15), y.ravel(), z.ravel()])
    along, across = [0.13, 0.15, 0.08, 0.0, 1.0], [0.13, 0.15, 0.08, 1.0, 0.0]  # yaw pi/2 closes along x
    candidates = np.array([along, across])
    policy = PosteriorPolicy(models=None, config=PlanConfig(), pick="hidden")  # type: ignore[arg-type]
    policy._object_cloud_S = lambda observation: face_S  # what the segmenter would give
    observation = Observation(np.zeros((4, 4)), np.eye(3), T_WC, ws)
    assert np.allclose(policy._first_free(observation, candidates, behind=True), across)
    assert np.allclose(policy._first_free(observation, candidates[:1], behind=True), along)  # none free: the first


def _unseen_side_result(points_S: np.ndarray) -> PlanResult:
    """Yaw-0 candidates 5 cm apart along x (the palm is 6.5 cm wide across them): the MAP at x 0.15 (log p^ 3.0),
    samples at 0.10 / 0.20 / 0.25 (2.5 / 2.9 / 1.0), the MAP ascent's other end point at 0.05 (2.8), and an
    unseen-side check on points_S (table at z 0)."""
    from bayesgrasp_core.approach import HandGeometry, UnseenSideCheck

    samples = np.array([_h(0.10, 0.0), _h(0.20, 0.0), _h(0.25, 0.0)])
    log_post = np.array([2.5, 2.9, 1.0])
    map_modes = np.array([_h(0.15, 0.0), _h(0.05, 0.0)])
    return PlanResult(h_map=map_modes[0].copy(), log_posterior_map=3.0, log_ratio_map=1.0, log_prior_map=2.0,
                      samples=samples, sample_log_posterior=log_post, sample_log_ratio=log_post - 1.0,
                      prior_samples=np.zeros((0, 5)), prior_log_posterior=np.zeros(0), prior_log_ratio=np.zeros(0),
                      num_object_points=100, timings_ms={}, acceptance_rate=0.5, map_modes=map_modes,
                      map_mode_log_posterior=np.array([3.0, 2.8]), map_mode_log_ratio=np.array([1.0, 1.2]),
                      hidden_check=UnseenSideCheck(points_S, 0.0, HandGeometry()))


def test_the_unseen_side_check_adds_the_ascents_end_points_and_puts_the_blocked_last() -> None:
    above_map = np.array([[0.15, 0.15, 0.18 + 0.002 * k] for k in range(5)])  # in the MAP's palm, nobody else's
    result = _unseen_side_result(above_map)
    best, rows = ranked_rows(result, 10)
    assert [round(r.h[0], 2) for r in rows] == [0.20, 0.05, 0.10, 0.25, 0.15]  # free by log p^, the MAP last
    assert [r.hidden_blocked for r in rows] == [False, False, False, False, True]
    assert best is rows[0] and best.log_ratio == pytest.approx(1.9)
    assert rows[1].log_prior == pytest.approx(2.8 - 1.2)  # the end point's terms
    best_two, rows_two = ranked_rows(result, 2)  # the ascent's end points fill the list before the samples
    assert [round(r.h[0], 2) for r in rows_two] == [0.05, 0.15] and best_two is rows_two[0]
    result.hidden_check = None  # no check: the paper's list, without the other end points, and the MAP
    best, rows = ranked_rows(result, 10)
    assert [round(r.h[0], 2) for r in rows] == [0.15, 0.20, 0.10, 0.25] and best.h[0] == pytest.approx(0.15)


def test_when_the_unseen_side_blocks_every_candidate_the_first_is_the_map() -> None:
    wall = np.array([[x, 0.15, 0.18] for x in np.arange(0.0, 0.30, 0.005)])  # above every candidate's palm
    best, rows = ranked_rows(_unseen_side_result(wall), 10)
    assert all(r.hidden_blocked for r in rows) and best is rows[0] and best.h[0] == pytest.approx(0.15)


def test_the_unseen_side_check_needs_a_finite_camera_centre() -> None:
    from bayesgrasp_core.approach import HiddenSide, UnseenSideCheck

    cloud = np.array([[0.1, 0.1, 0.1]])
    with pytest.raises(ValueError, match="finite camera centre"):
        UnseenSideCheck.of_cloud(cloud, np.array([np.nan, 0.0, 0.5]), 0.05, HiddenSide())
    check = UnseenSideCheck.of_cloud(cloud, np.array([0.1, -0.5, 0.5]), 0.05, HiddenSide(depth_m=0.03, step_m=0.01))
    np.testing.assert_allclose(check.points_S[-1], [0.1, 0.13, 0.1])  # continued 3 cm away from the camera
    assert check.blocked(np.zeros((0, 5))).shape == (0,)


def test_the_gate_and_the_unseen_side_together_put_the_candidates_free_of_both_first() -> None:
    """full_gated_hidden's ranking (infer_node's approach_gate and hidden_side_m together)."""
    from sim_bridge.sim.methods import PosteriorPolicy

    result = _unseen_side_result(np.array([[0.15, 0.15, 0.18 + 0.002 * k] for k in range(5)]))  # blocks the MAP
    result.approach_gate = 0.4
    result.approach_occupancy_map = 0.9
    result.sample_approach_occupancy = np.array([0.0, 0.5, 0.0])  # x 0.10, 0.20, 0.25
    result.map_mode_approach_occupancy = np.array([0.9, 0.0])  # the MAP, x 0.05
    best, rows = ranked_rows(result, 10)
    assert [round(r.h[0], 2) for r in rows] == [0.05, 0.10, 0.25, 0.20, 0.15]
    assert [r.hidden_blocked for r in rows] == [False, False, False, False, True]
    assert best is rows[0] and np.allclose(PosteriorPolicy._top_ranked(result), _h(0.05, 0.0))


def test_full_memory_passes_over_the_grasps_that_failed_earlier_in_its_round() -> None:
    from sim_bridge.sim.methods import MEMORY_RADIUS_M, PosteriorPolicy
    from sim_bridge.sim.policies import Grasp

    modes = np.array([_h(0.15, 0.3), _h(0.155, 0.3 + math.pi), _h(0.15, 0.3 + math.pi / 2)])
    result = replace(_result(0.0), map_modes=modes, map_mode_log_posterior=np.array([3.0, 2.8, 2.0]),
                     prior_samples=np.array([_h(0.05, 0.0), _h(0.20, 0.0)]), prior_log_posterior=np.array([0.5, 1.5]))
    policy = PosteriorPolicy.__new__(PosteriorPolicy)
    policy.start_round()
    assert np.allclose(policy._not_failed(result), modes[0])  # nothing failed yet: the MAP, as full
    policy.record_outcome(Grasp(np.array(modes[0][:3]), 0.3), success=True)
    assert np.allclose(policy._not_failed(result), modes[0])  # a success is no reason to move
    policy.record_outcome(Grasp(np.array(modes[0][:3]), 0.3), success=False)
    # the second end point is the same grasp turned by pi (a symmetric hand), 5 mm off: the third, turned 90 deg
    assert MEMORY_RADIUS_M > 0.005 and np.allclose(policy._not_failed(result), modes[2])
    policy.record_outcome(Grasp(np.array(modes[2][:3]), 0.3 + math.pi / 2), success=False)
    assert np.allclose(policy._not_failed(result), _h(0.20, 0.0))  # then the prior samples, best first
    policy.record_outcome(Grasp(np.array(_h(0.20, 0.0)[:3]), 0.0), success=False)
    policy.record_outcome(Grasp(np.array(_h(0.05, 0.0)[:3]), 0.0), success=False)
    assert np.allclose(policy._not_failed(result), modes[0])  # every candidate failed before: the MAP
    policy.start_round()
    assert policy.failed == []


def test_choosing_by_success_odds_takes_the_ascents_end_point_of_highest_odds() -> None:
    from bayesgrasp_core.candidates import success_odds_choice
    from sim_bridge.sim.methods import PosteriorPolicy, map_scores

    modes = np.array([_h(0.15, 0.3), _h(0.10, 0.0), _h(0.20, 1.0), _h(0.10, 0.0)])
    # members (K = 2) x end points (M = 4) x (f_0, f_1): the MAP has the highest f_1, the second the best f_1 - f_0
    # among the finite ones (the third's density is not finite; the fourth is the second again, a bit worse)
    logits = np.array([[[-0.2, 0.6], [-2.0, 0.4], [-3.0, 0.1], [-1.0, 0.4]],
                       [[-0.4, 0.6], [-2.2, 0.4], [-3.0, 0.1], [-1.0, 0.4]]])
    result = replace(_result(0.0), map_modes=modes, map_mode_log_posterior=np.array([3.0, 2.8, -np.inf, 2.7]),
                     map_mode_log_ratio=np.array([0.6, 0.4, 0.1, 0.4]), map_mode_member_logits=logits,
                     choose_by="success_odds")
    assert np.allclose(result.map_mode_success_margins(), [0.9, 2.5, 3.1, 1.4])
    assert success_odds_choice(result) == 1
    best, rows = ranked_rows(result, 4)
    assert np.allclose(best.h, modes[1]) and best.success_probability == pytest.approx(1 / (1 + math.exp(-2.5)))
    # the end points by odds (the duplicate and the non-finite one left out), then the samples by score
    assert [round(r.h[0], 2) for r in rows] == [0.10, 0.15, 0.12, 0.14] and rows[2].success_probability is None
    assert np.allclose(PosteriorPolicy._top_ranked(result), modes[1])  # full_margin executes it
    assert np.allclose(ranked_rows(replace(result, choose_by="posterior"), 4)[0].h, result.h_map)  # the paper's
    scores = map_scores(result)
    assert scores["map_p_success"] == pytest.approx(1.0 / (1.0 + math.exp(-0.9)))
    assert scores["map_log_ratio_failure"] == pytest.approx(-0.3) and 0.0 <= scores["map_p_absolute"] <= 1.0
    no_ratio = replace(result, map_mode_member_logits=np.zeros((0, 4, 2)))
    assert success_odds_choice(no_ratio) is None and np.allclose(ranked_rows(no_ratio, 4)[0].h, result.h_map)
    assert math.isnan(map_scores(no_ratio)["map_p_success"])


def test_choosing_by_success_odds_among_the_samples_too_takes_a_sample_that_beats_every_end_point() -> None:
    from sim_bridge.sim.methods import PosteriorPolicy

    modes = np.array([_h(0.15, 0.3), _h(0.10, 0.5)])
    logits = np.array([[[-0.5, 0.6], [-1.0, 0.4]]])  # one member: end point odds 1.1 and 1.4
    result = replace(_result(0.0), map_modes=modes, map_mode_log_posterior=np.array([3.0, 2.8]),
                     map_mode_log_ratio=np.array([0.6, 0.4]), map_mode_member_logits=logits,
                     choose_by="success_odds_sampled", sampled_success_margins=np.array([0.2, 2.0, 1.2]))
    best, rows = ranked_rows(result, 10)
    # the second sample (x 0.12, odds 2.0) leads, then the end point of odds 1.4, the third sample (1.2), the MAP
    # (1.1), the first sample (0.2); every row carries its probability
    assert [round(r.h[0], 2) for r in rows] == [0.12, 0.10, 0.14, 0.15, 0.10]
    assert best.success_probability == pytest.approx(1 / (1 + math.exp(-2.0))) and best.score == pytest.approx(2.9)
    assert all(r.success_probability is not None for r in rows)
    assert np.allclose(PosteriorPolicy._top_ranked(result), _h(0.12, 1.0))
    # without posterior samples the prior samples are the sampled candidates
    prior = replace(result, samples=np.zeros((0, 5)), sample_log_posterior=np.zeros(0), sample_log_ratio=np.zeros(0),
                    sample_approach_occupancy=np.zeros(0), prior_samples=np.array([_h(0.05, 0.0)]),
                    prior_log_posterior=np.array([0.5]), prior_log_ratio=np.array([0.1]),
                    sampled_success_margins=np.array([1.2]))
    assert [round(r.h[0], 2) for r in ranked_rows(prior, 10)[1]] == [0.10, 0.05, 0.15]
    # "success_odds" leaves the samples' odds out: the end points lead by theirs
    assert np.allclose(ranked_rows(replace(result, choose_by="success_odds"), 10)[0].h, modes[1])


def test_choosing_by_success_odds_refuses_what_it_cannot_rank_with() -> None:
    assert PlanConfig(choose_by="success_odds").choose_by == "success_odds"
    for bad in ({"choose_by": "best"}, {"choose_by": "success_odds", "approach_weight": 1.0},
                {"choose_by": "success_odds", "approach_gate": 0.3}, {"choose_by": "success_odds", "use_ratio": False},
                {"choose_by": "success_odds_sampled", "miss_weight": 1.0},
                {"choose_by": "success_odds_sampled", "use_ratio": False}):
        with pytest.raises(ValueError, match="choose_by"):
            PlanConfig(**bad)
