"""sim_bridge.sim.ratio_calibration: the posterior's own candidates against privileged ones, and the lazy labeller."""

from __future__ import annotations

import json
from contextlib import closing
from pathlib import Path

import numpy as np
import pytest

from sim_bridge.doc_tables import ratio_calibration
from sim_bridge.sim.fastlabel import labels_on_snapshot
from sim_bridge.sim.ratio_calibration import _keep_complete_lines, _read, summarize


def _record(seed: int, rows: list[tuple[str, str, float, float]], centre=(0.15, 0.15, 0.06)) -> dict:
    """A scene record of candidates (source, outcome, log r, log p); the camera at +x of the object."""
    n = len(rows)
    return {"seed": seed, "h": [[0.16, 0.15, 0.07, 0.0]] * n, "source": [r[0] for r in rows],
            "outcome": [r[1] for r in rows], "log_ratio": [r[2] for r in rows], "log_ratio_sd": [0.1] * n,
            "log_prior": [r[3] for r in rows], "object_centre_S": [list(centre)] * n, "camera_S": [0.45, 0.15, 0.4]}


RECORDS = [
    # the MAP has the highest log r and fails; an informed grasp at a lower log r succeeds; the prior prefers the MAP
    _record(0, [("map", "collision_on_approach", 0.5, 0.0), ("sample", "success", 0.4, -0.5),
                ("informed", "success", 0.3, -2.0), ("uniform", "missed", -3.0, -5.0)]),
    _record(1, [("map", "success", 0.45, -0.1), ("sample", "slipped", 0.3, -0.2),
                ("informed", "collision_on_approach", 0.35, -1.0), ("informed", "success", 0.2, -0.5),
                ("map_back_5mm", "success", 0.9, 0.0), ("map_back_10mm", "missed", 0.9, 0.0)]),
]


def test_the_choices_take_the_top_candidate_of_each_pool() -> None:
    choices = summarize(RECORDS)["choices"]
    assert choices["map"] == 0.5
    assert choices["map_and_samples"]["top_log_ratio"] == 0.5  # scene 0: the MAP fails; scene 1: the MAP works
    assert choices["mix"]["top_log_ratio"] == 0.5  # scene 0: the informed success; scene 1: the informed collision
    assert choices["all"]["top_log_ratio"] == 0.5
    # log r + log p: scene 0's MAP (0.5) beats the sample (-0.1); scene 1's MAP (0.35) its sample (0.1)
    assert choices["all"]["top_log_posterior"] == 0.5
    # within-scene AUC of log r: scene 0 ranks its failures (0.5 MAP, -3 uniform) against its successes (0.4, 0.3)
    assert choices["all"]["auc_log_ratio"] == 0.5  # and scene 1: 2 of its 4 pairs


def test_calibration_bins_each_source_group_by_log_ratio() -> None:
    calibration = summarize(RECORDS)["calibration"]
    own = calibration["map_and_samples"]
    assert own["candidates"] == 4 and own["success_rate"] == 0.5
    top = own["bins"][-2]  # [0.25, 0.5): the MAP of scene 1 (0.45), the sample of scene 0 (0.4), of scene 1 (0.3)
    assert top["log_ratio"] == [0.25, 0.5] and top["candidates"] == 3 and top["success_rate"] == pytest.approx(2 / 3)
    assert own["bins"][-1]["candidates"] == 1 and own["bins"][-1]["success_rate"] == 0.0  # scene 0's MAP, 0.5
    assert calibration["informed"]["candidates"] == 3 and "posterior" not in calibration
    assert calibration["uniform"]["bins"][0]["log_ratio"] == [None, -1.0]


def test_the_moved_back_maps_count_apart_from_every_pool() -> None:
    summary = summarize(RECORDS)
    back = summary["map_moved_back_mm"]
    assert back["0"] == {"scenes": 2, "success_rate": 0.5}
    assert back["5"]["success_rate"] == 1.0 and back["5"]["scenes"] == 1  # scene 1 only
    assert (back["10"]["only_this_succeeds"], back["10"]["only_full_succeeds"]) == (0, 1)  # scene 1's MAP works
    assert summary["choices"]["all"]["top_log_ratio"] == 0.5  # their log r of 0.9 would win a pool they were in
    assert "map_back_5mm" not in summary["calibration"]


def test_offsets_split_into_towards_the_camera_and_across() -> None:
    offsets = summarize(RECORDS)["offsets"]
    assert offsets["map"]["toward_camera_m"] == pytest.approx(0.01)  # 1 cm in +x, the camera at +x
    assert offsets["map"]["across_m"] == pytest.approx(0.0)
    assert offsets["sample"]["candidates"] == 2


def test_resume_reads_the_wanted_seeds_and_drops_a_half_written_line(tmp_path: Path) -> None:
    lines = tmp_path / "scenes.jsonl"
    lines.write_text(json.dumps(RECORDS[0]) + "\n" + json.dumps(RECORDS[1]) + "\n" + '{"seed": 2, "h"')
    assert [r["seed"] for r in _read(lines, range(0, 3))] == [0, 1]
    assert [r["seed"] for r in _read(lines, range(1, 2))] == [1]
    _keep_complete_lines(lines)  # what a resumed run does before it appends
    with lines.open("a") as f:
        f.write(json.dumps({**RECORDS[0], "seed": 2}) + "\n")
    assert [r["seed"] for r in _read(lines, range(0, 3))] == [0, 1, 2]
    assert _read(tmp_path / "absent.jsonl", range(3)) == []


def test_the_docs_render_the_summary() -> None:
    summary = {"date": "2026-12-17", "machine": "test machine", "seeds": [0, 1], "num_objects": 1, "samples": 1,
               "mix_grasps": 2, **summarize(RECORDS)}
    text = "\n".join(ratio_calibration(summary))
    assert "test machine" in text and "| MAP and gHMC samples |" in text
    assert "The MAP succeeds on 50 %" in text
    assert "| the MAP moved away from the camera by | 0 mm | 5 mm | 10 mm |" in text
    assert "| only moved / only the MAP succeeds (sign test p) | - | 0 / 0 (1) | 0 / 1 (1) |" in text


@pytest.mark.slow
def test_the_lazy_labeller_restores_the_scene_and_removes_its_bodies() -> None:
    from sim_bridge.sim.scene_building import SceneConfig
    from sim_bridge.sim.world import SimWorld

    with SimWorld(seed=0) as world:
        world.new_scene(SceneConfig(num_objects=1, object_set="procedural"), seed=3)
        (body,) = world.objects
        import pybullet as pb

        before = pb.getBasePositionAndOrientation(body, physicsClientId=world.client)
        bodies = pb.getNumBodies(physicsClientId=world.client)
        h = np.array([[0.15, 0.15, 0.3, 0.0], [0.02, 0.02, 0.06, 1.0]])  # far above everything; far from the object
        with closing(labels_on_snapshot(world, h)) as labels:
            first = next(labels)
        assert first.result.outcome.name == "MISSED"
        assert pb.getNumBodies(physicsClientId=world.client) == bodies
        after = pb.getBasePositionAndOrientation(body, physicsClientId=world.client)
        assert np.allclose(before[0], after[0]) and np.allclose(before[1], after[1])
        outcomes = [label.result.outcome.name for label in labels_on_snapshot(world, h)]
        assert outcomes == ["MISSED", "MISSED"]
