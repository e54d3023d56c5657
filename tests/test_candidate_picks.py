"""The offline candidate-pick summary (sim_bridge.sim.candidate_picks): which labelled candidate each scorer picks,
paired with the MAP, and the AUCs, on hand-made scores."""

from __future__ import annotations

import numpy as np
import pytest

from sim_bridge.sim.candidate_picks import Scores, score_resolution, summarize_picks


def test_picks_pair_with_the_map_and_rank_within_scenes() -> None:
    # 4 scenes x 3 candidates (the MAP first); scene 3 has no success, scene 2 only successes
    success = np.array([[False, True, False], [True, False, False], [True, True, True], [False, False, False]])
    good = np.where(success, 1.0, -1.0)  # a perfect ranker's log r
    zero = np.zeros_like(good)
    prior = np.array([[0.0, -5.0, 0.0]] * 4)  # a prior that pulls the choice off candidate 1
    out = summarize_picks(success, {"perfect": Scores(good, zero, -good, zero),
                                        "pulled": Scores(good, prior, -good, zero)})
    assert out["first"]["success_rate"] == 0.5 and out["any"]["success_rate"] == 0.75
    perfect = out["weights"]["perfect"]
    assert perfect["max_log_ratio"]["success_rate"] == 0.75
    assert (perfect["max_log_ratio"]["only_it"], perfect["max_log_ratio"]["only_first"]) == (1, 0)
    assert perfect["auc_pooled"] == 1.0 and perfect["auc_within_scene"] == 1.0
    assert perfect["scenes_with_both_outcomes"] == 2
    # log r + log p: scene 0's success (candidate 1) loses to candidate 0 or 2, both failures
    pulled = out["weights"]["pulled"]["max_log_posterior"]
    assert pulled["success_rate"] == 0.5 and (pulled["only_it"], pulled["only_first"]) == (0, 0)
    lo, hi = perfect["max_log_ratio"]["success_rate_ci95"]
    assert lo < 0.75 < hi
    # f_0 = -f_1 here: the log odds order as f_1 does, and nothing of the prior reaches them
    assert out["weights"]["pulled"]["max_success_odds"]["success_rate"] == 0.75
    assert out["weights"]["pulled"]["auc_within_scene_by"] == {
        "log_ratio": 1.0, "log_posterior": 0.5, "success_odds": 1.0, "minus_log_ratio_failure": 1.0,
        "success_odds_robust": 1.0}  # the members agree (std 0): the robust odds are the odds


def test_the_log_odds_pick_what_f0_knows_and_f1_does_not() -> None:
    # two scenes; f_1 ties every candidate (saturated near certain success), f_0 tells them apart
    success = np.array([[False, True, False], [True, False, True]])
    flat = np.zeros((2, 3))
    f0 = np.where(success, -3.0, -1.0)
    row = summarize_picks(success, {"w": Scores(flat, flat, f0, flat)})["weights"]["w"]
    assert row["max_success_odds"]["success_rate"] == 1.0 and row["max_log_ratio"]["success_rate"] == 0.5
    assert row["auc_within_scene_by"]["log_ratio"] == 0.5 and row["auc_within_scene_by"]["success_odds"] == 1.0
    assert row["resolution"]["log_ratio"] is None and row["within_scene_std"]["log_ratio"] == 0.0  # no spread
    assert score_resolution(-f0, success) == pytest.approx(np.mean([2.0 / np.std([1, 3, 1]), 2.0 / np.std([3, 1, 3])]))


def test_the_robust_odds_pass_over_a_candidate_the_members_disagree_on() -> None:
    # one scene: candidate 0 (a failure) has the highest mean odds but its members disagree by 2 nats; candidate 1
    # (a success) is 0.5 lower with agreeing members
    success = np.array([[False, True, False]])
    flat = np.zeros((1, 3))
    f0 = -np.array([[2.0, 1.5, 0.0]])  # the odds f_1 - f_0 = 2.0, 1.5, 0.0
    std = np.array([[2.0, 0.1, 0.1]])
    row = summarize_picks(success, {"w": Scores(flat, flat, f0, std)})["weights"]["w"]
    assert row["max_success_odds"]["success_rate"] == 0.0
    assert row["max_success_odds_robust"]["success_rate"] == 1.0
    assert row["max_success_odds_robust"]["only_it"] == 1


def test_a_reversed_ranker_scores_below_chance_within_scenes() -> None:
    success = np.array([[True, False, False], [False, True, True]])
    bad = np.where(success, -1.0, 1.0)
    row = summarize_picks(success, {"bad": Scores(bad, *[np.zeros_like(bad)] * 3)})["weights"]["bad"]
    assert row["auc_within_scene"] == 0.0 and row["max_log_ratio"]["success_rate"] == 0.0
    assert row["max_log_ratio"]["only_first"] == 1 and row["max_log_ratio"]["sign_test_p"] == pytest.approx(1.0)


def test_the_command_refuses_missing_data_and_bad_weights_arguments(tmp_path, capsys) -> None:
    from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR
    from sim_bridge.sim.candidate_picks import main

    with pytest.raises(SystemExit) as stop:
        main(["--data", str(tmp_path), "--weights", f"shipped={DEFAULT_WEIGHTS_DIR}", "--out", str(tmp_path / "o.json")])
    assert stop.value.code == 2 and "no shard_*.npz" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:
        main(["--data", str(tmp_path), "--weights", "no-equals-sign", "--out", str(tmp_path / "o.json")])
    assert stop.value.code == 2 and "expected NAME=DIR" in capsys.readouterr().err
