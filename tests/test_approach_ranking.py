"""sim_bridge.sim.approach_ranking: the paired comparison and its sign test, and the command end to end on two scenes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from sim_bridge.sim.approach_ranking import NO_GRASP, SUCCESS, main, paired, sign_test_p


def test_sign_test_matches_the_binomial_tails() -> None:
    assert sign_test_p(0, 0) == 1.0
    assert sign_test_p(5, 5) == 1.0
    assert sign_test_p(6, 0) == pytest.approx(2 * 0.5 ** 6)
    assert sign_test_p(1, 9) == pytest.approx(2 * (1 + 10) / 2 ** 10)
    assert sign_test_p(48, 19) == sign_test_p(19, 48) < 0.001


def test_paired_counts_the_scenes_only_one_succeeds_on() -> None:
    base = {1: SUCCESS, 2: "collision_on_approach", 3: SUCCESS, 4: NO_GRASP}
    other = {1: SUCCESS, 2: SUCCESS, 3: "slipped", 4: SUCCESS, 5: SUCCESS}  # scene 5: base did not run it
    r = paired(base, other)
    assert r["scenes"] == 4 and r["success_rate"] == 0.75
    assert (r["only_this_succeeds"], r["only_full_succeeds"]) == (2, 1)
    assert r["outcomes"] == {SUCCESS: 3, "slipped": 1}
    assert r["ci95"][0] < 0.75 < r["ci95"][1] and math.isclose(r["sign_test_p"], 1.0)


@pytest.mark.slow
def test_the_command_measures_and_resumes(tmp_path: Path) -> None:
    pytest.importorskip("pybullet")
    args = ["--rounds", "2", "--seed", "30000", "--weights", "100", "--map-only-weights", "--sample-counts", "20",
            "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out.json")]
    assert main(args) == 0
    result = json.loads((tmp_path / "out.json").read_text())
    assert set(result["rows"]) == {"full", "lambda_100", "samples_20_lambda_100"}
    assert result["scene_seeds"] == [30000, 30001]
    assert (result["rows"]["samples_20_lambda_100"]["num_samples"],
            result["rows"]["samples_20_lambda_100"]["posterior_chains"]) == (20, 2)
    assert result["rows"]["lambda_100"]["scenes"] == 2 and result["rows"]["lambda_100"]["approach_weight"] == 100.0
    collided = result["rows"]["full"]["outcomes"].get("collision_on_approach", 0)
    assert sum(result["rows"]["full"]["approach_contacts"].values()) == collided
    first = (tmp_path / "runs" / "lambda_100" / "rounds.jsonl").read_text()
    assert main(args) == 0  # resumed: nothing run again
    assert (tmp_path / "runs" / "lambda_100" / "rounds.jsonl").read_text() == first
    with pytest.raises(SystemExit):
        main([*args[:4], "--weights", "-1"])
    with pytest.raises(SystemExit):
        main([*args[:4], "--sample-counts", "0"])
