"""The benchmark report end to end at CI size (``ros2 run sim_bridge report --quick``): it runs its own
simulation rounds and ROS nodes and writes a well-formed report (markdown sections, JSON fields, PNGs). The numbers
are not checked here (a few rounds say nothing); the report command's full size is what the README quotes."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

REPORT_TIMEOUT_S = 900
"""The quick report's budget, for its subprocess and for the test (pytest.ini's 600 s cut it on a loaded machine)."""
pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(REPORT_TIMEOUT_S + 30)]

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_quick_report_is_written_and_well_formed(tmp_path: Path, ros_env: dict[str, str]) -> None:
    out = tmp_path / "report"
    reliability = Path(__file__).resolve().parents[1] / "docs" / "benchmarks" / "reliability.json"
    proc = subprocess.run(["ros2", "run", "sim_bridge", "report", "--quick", "--out", str(out), "--reliability",
                           str(reliability), "--heldout", str(reliability.parent / "heldout.json")], env=ros_env,
                          capture_output=True, text=True, timeout=REPORT_TIMEOUT_S)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    report = json.loads((out / "report.json").read_text())
    from bayesgrasp_core.posterior import GraspModels

    assert report["meta"]["weights_fingerprint"] == GraspModels.load().fingerprint()  # what the rows were run on
    packed = report["simulation"]["clutter"]["packed"]
    from sim_bridge.sim.methods import CANDIDATE_METHODS, DEFAULT_METHODS

    assert set(packed) == set(DEFAULT_METHODS) and {"full", "full_checked", "full_robust", "oracle"} <= set(packed)
    assert not set(CANDIDATE_METHODS) & set(packed)  # runnable by name, not in the report until measured there
    for summary in packed.values():
        assert summary["rounds"] == 3 and summary["objects_placed"] > 0
        assert 0.0 <= summary["success_rate"] <= 1.0
        lo, hi = summary["success_rate_ci95"]
        assert 0.0 <= lo <= summary["success_rate"] <= hi <= 1.0
    assert set(report["simulation"]["clutter"]["pile"]) == {"full", "full_margin_ghmc", "full_margin", "full_checked",
                                                            "full_robust", "full_occupancy", "full_table_scale",
                                                            "full_margin_ghmc_table_scale", "random", "heuristic",
                                                            "oracle"}
    assert set(report["simulation"]["sample_efficiency"]["first_success"]) == {"uniform", "prior", "posterior"}
    ros = report["ros"]
    for key in ("service_map_only", "service_default"):
        assert ros[key]["requests"] == 5 and ros[key]["succeeded"] >= 1
        assert "plan_total" in ros[key]["stages_ms"] and "wait_for_frame" in ros[key]["stages_ms"]
    for run in ("soak", "concurrent"):
        d = ros[run]
        assert d["lost"] == 0 and d["late_or_repeated"] == 0 and d["duplicated"] == 0, (run, d)
        assert d["succeeded"] == d["requests"], (run, d)  # 3 concurrent clients stay under max_pending_requests
    assert ros["soak"]["requests"] == 20 and ros["concurrent"]["requests"] == 9
    assert ros["topic_frame_to_grasp_ms"]["n"] >= 1
    assert ros["exited_early"] == []
    text = (out / "report.md").read_text()
    for heading in ("## 1. Clutter removal", "### Pile scenes", "### Published numbers", "## 2. Sample efficiency",
                    "## 3. Latency and cost through ROS 2", "## 4. Load and soak", "## 5. Reliability",
                    "## 6. Held-out shapes"):
        assert heading in text
    for png in ("clutter_packed.png", "clutter_pile.png", "sample_efficiency.png", "latency.png"):
        assert (out / png).read_bytes()[:8] == PNG_MAGIC, png


def test_included_sections_replace_their_marked_part_and_leave_the_rest(tmp_path: Path) -> None:
    from sim_bridge.report import add_included

    docs = Path(__file__).resolve().parents[1] / "docs" / "benchmarks"
    reliability = json.loads((docs / "reliability.json").read_text())
    heldout = json.loads((docs / "heldout.json").read_text())
    (tmp_path / "report.json").write_text(json.dumps({"meta": {"seed": 1}}))
    (tmp_path / "report.md").write_text("# report\n\nmeasured text\n")
    add_included(tmp_path, {"reliability": reliability})
    add_included(tmp_path, {"heldout": heldout, "reliability": reliability})  # replaces, appends the new one
    text = (tmp_path / "report.md").read_text()
    assert text.startswith("# report\n\nmeasured text\n")
    assert text.count("## 5. Reliability") == 1 and text.count("## 6. Held-out shapes") == 1
    assert f"| full | {100 * heldout['rows']['full']['success_rate']:.1f} [" in text
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["meta"] == {"seed": 1} and report["heldout"] == heldout and report["reliability"] == reliability
