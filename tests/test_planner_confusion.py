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
    assert "approach_failure_percent" not in out  # a cell summary from before the count

    cell = {"success_rate": 0.5, "percent_cleared": 40.0, "grasps": 8, "approach_failures": 2}
    free["outcomes"] = {"collision_on_approach": 3, "collision_pregrasp": 1, "success": 6}
    out = compare(cell, free)
    assert out["approach_failure_percent"] == pytest.approx({"cell": 25.0, "free_hand": 40.0})

    pushed = {"success_rate": 0.7, "percent_cleared": 70.0, "grasps": 9}  # a summary from before the contact stop
    out = compare(cell, free, [pushed])
    (other,) = out["other_cells"]
    assert other["abort_on_contact"] is False
    assert other["difference_points"] == pytest.approx({"success_rate": 10.0, "percent_cleared": 20.0})


def test_the_cell_table_names_each_other_cells_setting() -> None:
    from sim_bridge.doc_tables import cell as render
    from sim_bridge.sim.cell_comparison import compare

    figures = {"success_rate": 0.5, "success_rate_ci95": [0.4, 0.6], "percent_cleared": 40.0,
               "percent_cleared_ci95": [30.0, 50.0], "grasps": 8}
    main_cell = {**figures, "rounds_requested": 2, "num_samples": 320, "max_candidates": 20, "abort_on_contact": True}
    ranked = {**figures, "success_rate": 0.75, "abort_on_contact": True, "setting": "lambda = 100"}
    free = {**figures, "rounds": 2, "objects_placed": 10, "outcomes": {}}
    result = {**compare(main_cell, free, [ranked]), "free_hand_method": "full", "date": "d", "machine": "m",
              "scene_type": "packed", "objects": "test", "scene_seeds": [0, 1]}
    text = "\n".join(render(result))
    assert "| the main command's cell (arm, ROS, planner; contact stop) | 50.0 [40.0, 60.0] |" in text
    assert "| the main command's cell (arm, ROS, planner; contact stop; lambda = 100) | 75.0 [40.0, 60.0] |" in text
    assert "Contact stop; lambda = 100: +25.0 / +0.0 points." in text


def test_cell_comparison_refuses_summaries_it_cannot_compare(tmp_path, capsys) -> None:  # noqa: ANN001
    from sim_bridge.sim.cell_comparison import main

    good = {"rounds_requested": 2, "first_seed": 0, "objects": "test", "num_objects": 5, "scene_type": "packed",
            "success_rate": 0.5, "percent_cleared": 50.0, "grasps": 4, "completed": True}
    cases = {"list.json": ([1, 2], "not an object"), "partial.json": ({"grasps": 3}, "no rounds_requested"),
             "unfinished.json": ({**good, "completed": False}, "did not complete"),
             "other_scenes.json": ({**good, "first_seed": 7}, "not the same scenes")}
    (tmp_path / "good.json").write_text(json.dumps(good))
    for name, (content, reason) in cases.items():
        (tmp_path / name).write_text(json.dumps(content))
        if name == "other_scenes.json":
            argv = ["--cell-summary", str(tmp_path / "good.json"), "--other-cell", str(tmp_path / name)]
        else:
            argv = ["--cell-summary", str(tmp_path / name)]
        with pytest.raises(SystemExit) as err:
            main([*argv, "--out", str(tmp_path / "out.json"), "--runs", str(tmp_path / "runs")])
        assert err.value.code == 2 and reason in capsys.readouterr().err, name
    with pytest.raises(SystemExit):
        main(["--cell-summary", str(tmp_path / "good.json"), "--other-cell", str(tmp_path / "good.json"), "two",
              "words", "--out", str(tmp_path / "out.json"), "--runs", str(tmp_path / "runs")])
    assert "at most one SETTING" in capsys.readouterr().err
    assert not (tmp_path / "out.json").exists()


def test_candidate_coverage_counts_what_each_choice_would_have_executed() -> None:
    from sim_bridge.sim.candidate_coverage import summarize

    def cand(sim: str, occ: float, blocked: bool, lp: float) -> dict:
        return {"sim": sim, "occupancy": occ, "cloud_blocked": blocked, "log_posterior": lp}

    # scene 1: the MAP collides, the 2nd ranked candidate succeeds (free in cloud and occupancy)
    one = {"map": cand("collision", 0.3, False, 2.0),
           "candidates": [cand("collision", 0.3, False, 2.0), cand("success", 0.0, False, 1.0)]}
    # scene 2: the MAP succeeds; the other candidate is blocked in the cloud and collides
    two = {"map": cand("success", 0.0, False, 3.0),
           "candidates": [cand("success", 0.0, False, 3.0), cand("collision", 0.5, True, 0.5)]}
    s = summarize([one, two])
    assert s["scenes"] == 2
    assert s["coverage"]["top_1"]["success_rate"] == 0.5 and s["coverage"]["top_5"]["success_rate"] == 1.0
    assert s["choices"]["map"]["success_rate"] == 0.5
    assert s["choices"]["first_cloud_free"]["success_rate"] == 0.5  # scene 1's MAP passes the cloud check
    assert s["choices"]["first_occupancy_at_most_0.1"]["success_rate"] == 1.0
    # log p - 10 occ: scene 1's MAP 2.0 - 3.0 < the second's 1.0 - 0.0; scene 2 keeps its MAP
    assert s["choices"]["best_log_posterior_minus_10_occupancy"]["success_rate"] == 1.0
    assert s["choices"]["best_log_posterior_minus_1_occupancy"]["success_rate"] == 0.5  # 2.0 - 0.3 > 1.0
    p = s["predictors"]
    assert p["candidates"] == 4 and p["collision_fraction"] == 0.5
    assert p["cloud_check"] == {"flagged_fraction": 0.25, "p_collision_if_flagged": 1.0,
                                "p_collision_if_not": pytest.approx(1 / 3)}
    assert p["occupancy_auc_for_collision"] == 1.0 and p["log_posterior_auc_for_success"] == 0.75
