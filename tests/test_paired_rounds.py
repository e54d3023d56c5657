"""sim_bridge.sim.paired_rounds: two methods' clutter-removal runs compared round by round on the same scenes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sim_bridge.sim.paired_rounds import compare, load_side, main

HARNESS = {"camera_polar_rad": 1.047, "scene": {"scene_type": "packed", "num_objects": 3}}


def _attempt(success: bool) -> dict:
    return {"x_S": [0.1, 0.1, 0.07], "yaw_rad": 0.0, "success": success,
            "outcome": "success" if success else "collision_on_approach"}


def _round(seed: int, successes: int, failures: int = 2) -> dict:
    attempts = [_attempt(True)] * successes + [_attempt(False)] * (failures if successes < 3 else 0)
    return {"round_index": seed % 100, "seed": seed, "objects_placed": 3, "attempts": attempts,
            "objects_cleared": successes, "objects_fell_out": 0,
            "end_reason": "cleared" if successes == 3 else "2 consecutive failures", "wall_s": 1.0}


def _run(path: Path, method: str, cleared: dict[int, int], weights: str = "w1", harness: dict | None = None,
         seed: int = 0) -> Path:
    path.mkdir(parents=True)
    (path / "run_config.json").write_text(json.dumps(
        {"harness": {**(harness or HARNESS), "seed": seed}, "method": method, "weights_fingerprint": weights}))
    (path / "rounds.jsonl").write_text("".join(json.dumps(_round(s, c)) + "\n" for s, c in cleared.items()))
    return path


def test_rounds_pair_on_the_seed_across_directories(tmp_path: Path) -> None:
    a = load_side("A", [_run(tmp_path / "a1", "full", {0: 3, 1: 3, 2: 1}),
                        _run(tmp_path / "a2", "full", {10: 3, 11: 2}, seed=10)])
    b = load_side("B", [_run(tmp_path / "b", "full_occupancy", {0: 3, 1: 1, 2: 2, 10: 0, 11: 2, 99: 3})])
    result = compare(a, b)
    assert result["scenes"] == 5 and result["scene_seeds"] == [0, 11]  # seed 99 ran on one side only
    p = result["paired"]
    assert (p["rounds_a_cleared_more"], p["rounds_b_cleared_more"], p["rounds_level"]) == (2, 1, 2)
    assert p["mean_cleared_difference_a_minus_b"] == pytest.approx((0 + 2 - 1 + 3 + 0) / 5)
    assert p["sign_test_p"] == pytest.approx(1.0)
    side_a = result["sides"]["A"]
    assert side_a["method"] == "full" and side_a["rounds"] == 5
    assert side_a["percent_cleared"] == pytest.approx(100 * 12 / 15)
    assert side_a["grasps"] == 3 + 3 + (1 + 2) + 3 + (2 + 2) and side_a["success_rate"] == pytest.approx(12 / 16)


def test_a_lopsided_split_is_significant_and_the_command_writes_it(tmp_path: Path) -> None:
    seeds = range(12)
    _run(tmp_path / "a", "full", {s: 3 for s in seeds})
    _run(tmp_path / "b", "full_occupancy", {s: 1 for s in seeds})
    out = tmp_path / "paired.json"
    assert main(["--a", "full", str(tmp_path / "a"), "--b", "served", str(tmp_path / "b"), "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["paired"]["rounds_a_cleared_more"] == 12 and result["paired"]["sign_test_p"] < 0.001
    assert "date" in result and "machine" in result


def test_runs_that_cannot_be_compared_are_refused(tmp_path: Path) -> None:
    a1 = _run(tmp_path / "a1", "full", {0: 3})
    with pytest.raises(ValueError, match="other weights"):
        load_side("A", [a1, _run(tmp_path / "a2", "full", {1: 3}, weights="w2")])
    with pytest.raises(ValueError, match="two of its directories"):
        load_side("A", [a1, _run(tmp_path / "a3", "full", {0: 3})])
    with pytest.raises(ValueError, match="not a benchmark run"):
        load_side("A", [tmp_path / "missing"])
    other_scenes = load_side("B", [_run(tmp_path / "b", "full", {0: 3}, harness={**HARNESS, "camera_polar_rad": 0.5})])
    with pytest.raises(ValueError, match="other scenes"):
        compare(load_side("A", [a1]), other_scenes)
    second_camera = load_side("D", [_run(tmp_path / "d", "full", {0: 2},
                                         harness={**HARNESS, "extra_view_azimuths_rad": [3.14]})])
    assert compare(load_side("A", [a1]), second_camera)["paired"]["rounds_b_cleared_more"] == 0  # same scenes
    disjoint = load_side("C", [_run(tmp_path / "c", "full", {5: 3})])
    with pytest.raises(ValueError, match="share no scene"):
        compare(load_side("A", [a1]), disjoint)
    with pytest.raises(SystemExit):
        main(["--a", "full", "--b", "x", str(a1), "--out", str(tmp_path / "o.json")])
    assert not (tmp_path / "o.json").exists()


def test_the_docs_render_both_sides_and_the_paired_test(tmp_path: Path) -> None:
    from sim_bridge.doc_tables_ranking import paired_rounds

    _run(tmp_path / "a", "full", {0: 3, 1: 3, 2: 1})
    _run(tmp_path / "b", "full_occupancy", {0: 3, 1: 1, 2: 2})
    out = tmp_path / "paired.json"
    assert main(["--a", "full", str(tmp_path / "a"), "--b", "served", str(tmp_path / "b"), "--out", str(out)]) == 0
    text = "\n".join(paired_rounds(json.loads(out.read_text())))
    assert "3 packed rounds on scene seeds 0-2" in text
    assert "| `full` | 9 | 77.8 [" in text and text.count("| 77.8 [") == 2  # 7 of 9 grasps, 7 of 9 objects
    assert "| `served` | 10 | 60.0 [" in text
    assert "Level in 1 rounds; sign test p = 1" in text and "`full` cleared +0.33 objects per round" in text
    assert "The grasps that failed: `full` 2 collision on approach; `served` 4 collision on approach." in text
    assert json.loads(out.read_text())["scene_type"] == "packed"  # from the runs' harness record
    pile = {**json.loads(out.read_text()), "scene_type": "pile"}
    assert "3 pile rounds on scene seeds 0-2" in "\n".join(paired_rounds(pile))
