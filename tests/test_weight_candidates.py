"""sim_bridge.sim.weight_candidates: candidate weights paired with the shipped ones on the same scenes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sim_bridge.doc_tables_ranking import weight_candidates
from sim_bridge.sim.weight_candidates import compare_runs, main

HARNESS = {"scene": {"object_set": "test"}, "max_attempts_per_round": 1}


def _run(directory: Path, outcomes: dict[int, str], seed: int, **harness: object) -> None:
    directory.mkdir(parents=True)
    (directory / "run_config.json").write_text(json.dumps({"harness": {**HARNESS, "seed": seed, **harness}}))
    rows = [{"round_index": i, "seed": s, "attempts": [] if o is None else [{"x_S": [0, 0, 0], "yaw_rad": 0.0,
                                                                              "success": o == "success",
                                                                              "outcome": o}]}
            for i, (s, o) in enumerate(outcomes.items())]
    (directory / "rounds.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))


def _weights(directory: Path, auc: float, iou: float) -> None:
    directory.mkdir(parents=True)
    (directory / "ratio_metrics.json").write_text(json.dumps({"ensemble": {"auc": auc, "ece": 0.05}}))
    (directory / "occupancy_metrics.json").write_text(json.dumps({"iou_uniform_queries": iou, "steps": 10}))
    (directory / "configs.json").write_text(json.dumps({"ratio": {"occupancy_inputs": True}}))


def test_candidates_are_paired_with_the_reference_on_shared_scenes(tmp_path: Path) -> None:
    ref, cand = tmp_path / "ref", tmp_path / "cand"
    _run(ref / "full", {1: "success", 2: "collision_on_approach", 3: "success", 4: "slipped"}, seed=1)
    _run(cand / "full", {1: "success", 2: "success", 3: "collision_on_approach", 4: "success", 9: "success"}, seed=1)
    _run(ref / "lambda_100", {1: "success", 2: "success"}, seed=1)  # the candidate has no ranked run: left out
    rows = compare_runs(ref, cand)
    assert set(rows) == {"full"}
    r = rows["full"]
    assert r["scenes"] == 4 and r["success_rate"] == 0.75 and r["reference_success_rate"] == 0.5
    assert (r["only_this_succeeds"], r["only_full_succeeds"]) == (2, 1)
    _run(tmp_path / "other" / "full", {1: "success"}, seed=1, scene={"object_set": "train"})
    with pytest.raises(ValueError, match="other scene"):
        compare_runs(ref, tmp_path / "other")
    with pytest.raises(ValueError, match="share none"):
        compare_runs(ref, tmp_path / "nothing")


def test_the_command_writes_the_table_the_docs_render(tmp_path: Path) -> None:
    ref, cand = tmp_path / "ref", tmp_path / "cand"
    _run(ref / "full", {30000: "success", 30001: "slipped"}, seed=30000)
    _run(cand / "full", {30000: "success"}, seed=30000)
    _run(cand / "full_b", {}, seed=30000)
    _weights(tmp_path / "w_ref", 0.9, 0.4)
    _weights(tmp_path / "w_cand", 0.91, 0.5)
    out = tmp_path / "wc.json"
    assert main(["--candidate", "fine-tuned", str(cand), str(tmp_path / "w_cand"), "--reference", str(ref),
                 "--reference-weights", str(tmp_path / "w_ref"), "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["scene_seeds"] == [30000, 30001] and result["reference"]["test_auc"] == 0.9
    row = result["rows"][0]
    assert row["candidate"] == "fine-tuned" and row["occupancy_iou_uniform"] == 0.5 and row["occupancy_inputs"]
    assert row["first_grasp"]["full"]["scenes"] == 1
    text = "\n".join(weight_candidates(result))
    assert "| shipped | 0.900 | 0.400 | 100.0 |" in text and "| fine-tuned | 0.910 | 0.500 | 100.0" in text
    assert main(["--candidate", "fine-tuned", str(cand), str(tmp_path / "w_cand"), "--reference", str(ref),
                 "--reference-weights", str(tmp_path / "w_ref"), "--reference-label", "session 5", "--out",
                 str(out)]) == 0
    text = "\n".join(weight_candidates(json.loads(out.read_text())))
    assert "| session 5 | 0.900 | 0.400 | 100.0 |" in text and "the reference (session 5)" in text
    assert "development scenes (seeds 30000-30001)" in text  # 5 objects or unrecorded: the benchmark's scenes
    lone = tmp_path / "lone"
    _run(lone / "full", {34000: "success"}, seed=34000, scene={"object_set": "test", "num_objects": 1})
    _run(tmp_path / "lone_cand" / "full", {34000: "slipped"}, seed=34000, scene={"object_set": "test", "num_objects": 1})
    assert main(["--candidate", "c", str(tmp_path / "lone_cand"), str(tmp_path / "w_cand"), "--reference", str(lone),
                 "--reference-weights", str(tmp_path / "w_ref"), "--out", str(out)]) == 0
    assert json.loads(out.read_text())["objects_per_scene"] == 1
    assert "development scenes of 1 object (seeds 34000-34000)" in "\n".join(weight_candidates(json.loads(out.read_text())))
    with pytest.raises(SystemExit):
        main(["--candidate", "x", str(tmp_path / "missing"), str(tmp_path / "w_cand")])
