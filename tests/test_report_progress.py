"""sim_bridge.sim.report_progress: a report's re-run, its finished methods beside the committed report's."""

from __future__ import annotations

import json
import tarfile
from pathlib import Path

import pytest

from sim_bridge.sim.report_progress import archive, main, progress, render

FIGURES = {"success_rate": 0.6, "success_rate_ci95": [0.5, 0.7], "percent_cleared": 65.0,
           "percent_cleared_ci95": [60.0, 70.0], "grasps": 40}
REPORT = {"meta": {"seed": 20000, "rounds": 2, "pile_rounds": 1, "date": "2026-12-16 23:02 UTC",
                   "weights_fingerprint": "old" * 4},
          "simulation": {"clutter": {"packed": {"full": FIGURES, "full_checked": FIGURES, "heuristic": FIGURES},
                                     "pile": {"full": FIGURES}}}}


def _run(sim: Path, scene_type: str, method: str, rounds: int, finished: bool, seed: int = 20000) -> None:
    directory = sim / scene_type / method
    directory.mkdir(parents=True)
    config = {"harness": {"seed": seed, "scene": {"scene_type": scene_type}}, "method": method}
    if method != "heuristic":
        config["weights_fingerprint"] = "new" * 4
    (directory / "run_config.json").write_text(json.dumps(config))
    (directory / "rounds.jsonl").write_text("".join(json.dumps({"round_index": k}) + "\n" for k in range(rounds)))
    if finished:
        (directory / "summary.json").write_text(json.dumps({**FIGURES, "success_rate": 0.8, "rounds": rounds}))


def test_finished_methods_sit_beside_the_report_and_the_records_resume_elsewhere(tmp_path: Path) -> None:
    sim = tmp_path / "sim"
    _run(sim, "packed", "full", 2, True)
    _run(sim, "packed", "full_checked", 1, False)
    _run(sim, "packed", "heuristic", 2, True)
    result = progress(sim, REPORT)
    assert [(r["scene_type"], r["method"]) for r in result["rows"]] == [("packed", "full"), ("packed", "heuristic")]
    assert result["rows"][0]["now"]["success_rate"] == 0.8 and result["rows"][0]["report"]["success_rate"] == 0.6
    assert {(r["method"], r["rounds_done"]) for r in result["running"]} == {("full_checked", 1), ("full", 0)}
    assert result["weights_fingerprint"] == "new" * 4 and result["seeds"] == [20000, 20001]
    text = "\n".join(render(result))
    assert "| packed | full | 80.0 [50.0, 70.0] | 60.0 [50.0, 70.0] | 65.0 [60.0, 70.0] | 65.0 [60.0, 70.0] |" in text
    assert "packed full_checked (1), pile full (0)" in text
    packed = tmp_path / "progress.tar.xz"
    assert archive(sim, packed) == 8
    resumed = tmp_path / "elsewhere" / "sim"
    resumed.mkdir(parents=True)
    with tarfile.open(packed) as tar:
        tar.extractall(resumed, filter="data")
    assert progress(resumed, REPORT)["rows"] == result["rows"]


def test_runs_of_other_scenes_or_weights_are_refused(tmp_path: Path) -> None:
    sim = tmp_path / "sim"
    _run(sim, "packed", "full", 2, True, seed=30000)
    with pytest.raises(ValueError, match="not the report's scenes"):
        progress(sim, REPORT)
    other = tmp_path / "other"
    _run(other, "packed", "full", 2, True)
    _run(other, "packed", "full_checked", 2, True)
    config = other / "packed" / "full_checked" / "run_config.json"
    config.write_text(json.dumps({**json.loads(config.read_text()), "weights_fingerprint": "x"}))
    with pytest.raises(ValueError, match="different weights"):
        progress(other, REPORT)
    with pytest.raises(SystemExit):
        main(["--sim", str(tmp_path / "missing")])
