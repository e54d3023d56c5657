"""The stability measurement of the executed grasp (quantised and re-noised depth) runs on the shipped weights, for the
MAP and for the robust decision, and reports consistently."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest


@pytest.mark.slow
@pytest.mark.parametrize("method,scenes", [("full", 2), ("full_robust", 1)])
def test_stability_command_reports_displacements_and_flips(tmp_path: Path, method: str, scenes: int) -> None:
    out = subprocess.run([sys.executable, "-m", "sim_bridge.sim.stability", "--scenes", str(scenes), "--seed", "3000",
                          "--method", method, "--out", str(tmp_path / "s.json")], capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    data = json.loads((tmp_path / "s.json").read_text())
    summary, records = data["summary"], data["records"]
    assert summary["scenes"] == len(records) >= 1
    assert summary["method"] == method
    for name, key in (("quantised_1mm", "Q"), ("fresh_noise", "B")):
        flips = sum(r["success"][key] != r["success"]["A"] for r in records)
        assert summary[name]["outcome_flips"] == flips
        assert summary[name]["median_moved_m"] >= 0.0
    assert "MAP moved median" in out.stdout
