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


def test_merge_row_stamps_the_row_with_its_machine_and_keeps_the_tables(tmp_path: Path) -> None:
    from bayesgrasp_core.benchmarks.machine import machine_description
    from sim_bridge.sim.stability import merge_row

    table = tmp_path / "stability.json"
    table.write_text(json.dumps({"machine": "an older machine", "rows": {"old": {"scenes": 1}}}))
    merge_row(table, "new", {"scenes": 2})
    data = json.loads(table.read_text())
    assert data["machine"] == "an older machine"  # the rows without their own keep theirs
    assert data["rows"]["old"] == {"scenes": 1}
    assert data["rows"]["new"] == {"scenes": 2, "machine": machine_description()}
