"""The planner-vs-simulator confusion measurement (issue 11, item 7): verdict mapping, the matrix and the three
first-grasp rates on hand-made records, the command end to end on one scene; and the cell-vs-free-hand comparison's
arithmetic."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sim_bridge.sim.gripper import GraspOutcome
from sim_bridge.sim.planner_confusion import planner_verdict, sim_verdict, summarize


def test_verdicts() -> None:
    assert planner_verdict(None) == "accepted"
    assert planner_verdict("IK solutions found from 3 seed(s) but all are in collision") == "refused: collision"
    assert planner_verdict("the straight approach segment is in collision") == "refused: collision"
    assert planner_verdict("IK did not converge") == "refused: other"
    assert sim_verdict(GraspOutcome.SUCCESS) == "success"
    assert sim_verdict(GraspOutcome.COLLISION_APPROACH) == sim_verdict(GraspOutcome.COLLISION_PREGRASP) == "collision"
    assert sim_verdict(GraspOutcome.MISSED) == sim_verdict(GraspOutcome.SLIPPED) == "failure"


def _c(planner: str, sim: str) -> dict:
    return {"planner": planner, "sim": sim}


def test_summary_counts_and_choices() -> None:
    scenes = [
        # the MAP fails free-hand; the planner refuses the colliding first candidate and takes the second
        {"map": {"sim": "collision"}, "candidates": [_c("refused: collision", "collision"), _c("accepted", "success")]},
        # nothing accepted
        {"map": {"sim": "success"}, "candidates": [_c("refused: collision", "success"), _c("refused: other", "failure")]},
        # the first is accepted and collides
        {"map": {"sim": "success"}, "candidates": [_c("accepted", "collision"), _c("accepted", "success")]},
    ]
    s = summarize(scenes, cell_candidates=1)
    assert s["scenes"] == 3 and s["candidates"] == 6
    assert s["confusion"]["refused: collision"] == {"success": 1, "collision": 1, "failure": 0}
    assert s["confusion"]["accepted"] == {"success": 2, "collision": 1, "failure": 0}
    assert s["planner_collision_precision"] == pytest.approx(0.5)
    assert s["planner_collision_recall"] == pytest.approx(0.5)
    assert s["first_grasp"]["map_free_hand"]["success_rate"] == pytest.approx(2 / 3)
    assert s["first_grasp"]["arm_cell_choice"]["success_rate"] == pytest.approx(1 / 3)
    assert s["first_grasp"]["arm_cell_choice"]["no_accepted_candidate"] == 1
    assert s["first_grasp"]["arm_cell_choice_first_1"]["no_accepted_candidate"] == 2


@pytest.mark.slow
def test_command_on_one_scene(tmp_path: Path) -> None:
    out = subprocess.run([sys.executable, "-m", "sim_bridge.sim.planner_confusion", "--scenes", "1", "--candidates", "3",
                          "--cell-candidates", "1", "--out", str(tmp_path / "c.json")], capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    data = json.loads((tmp_path / "c.json").read_text())
    total = sum(sum(row.values()) for row in data["summary"]["confusion"].values())
    assert total == data["summary"]["candidates"] == sum(len(s["candidates"]) for s in data["scenes"]) >= 1
    assert "rows: planner" in out.stdout


def test_cell_comparison_reports_the_difference_in_points() -> None:
    from sim_bridge.sim.cell_comparison import compare

    cell = {"success_rate": 0.5, "percent_cleared": 40.0}
    free = {"success_rate": 0.6, "success_rate_ci95": [0.5, 0.7], "percent_cleared": 50.0,
            "percent_cleared_ci95": [40.0, 60.0], "grasps": 10, "rounds": 2, "objects_placed": 10, "outcomes": {}}
    out = compare(cell, free)
    assert out["difference_points"] == pytest.approx({"success_rate": -10.0, "percent_cleared": -10.0})
    assert out["cell"] is cell and out["free_hand"]["grasps"] == 10
