"""Resuming benchmark runs: kept rounds are reused, an incomplete last line (a killed run) is dropped, and a
directory made with other settings is refused."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import pytest

from sim_bridge.sim.benchmark import _check_run_config
from sim_bridge.sim.harness import HarnessConfig, RoundLog, run_benchmark


def _never() -> None:
    raise AssertionError("no round should run: all are on disk")


def test_resume_reuses_rounds_and_drops_an_incomplete_line(tmp_path: Path) -> None:
    logs = [RoundLog(round_index=r, seed=r, objects_placed=5, objects_cleared=r,
                     attempts=[{"success": True, "outcome": "success"}] * r) for r in range(2)]
    path = tmp_path / "rounds.jsonl"
    path.write_text("".join(json.dumps(asdict(log)) + "\n" for log in logs) + '{"round_index": 2, "se')
    summary = run_benchmark(_never, HarnessConfig(), rounds=2, out=tmp_path, show_progress=False, resume=True)
    assert summary["rounds"] == 2 and summary["grasps"] == 1 and summary["objects_cleared"] == 1
    assert len(path.read_text().splitlines()) == 2  # the incomplete line is gone


def test_a_directory_made_with_other_settings_is_refused(tmp_path: Path) -> None:
    _check_run_config(tmp_path, {"rounds": 1, "objects": "test"})
    _check_run_config(tmp_path, {"rounds": 1, "objects": "test"})  # the same: fine
    with pytest.raises(ValueError, match="other settings"):
        _check_run_config(tmp_path, {"rounds": 1, "objects": "train"})
