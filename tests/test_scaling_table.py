"""The scaling study's table from run directories (sim_bridge.sim.scaling.collect): extra runs with labels, the
local view and the occupancy network of each row, the first grasp's outcomes; and its rendering (doc_tables)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sim_bridge.doc_tables import scaling
from sim_bridge.sim.scaling import collect


def _run(root: Path, name: str, crop_kind: str, occupancy: dict | None) -> Path:
    run = root / name
    (run / "weights").mkdir(parents=True)
    (run / "weights" / "ratio_0.safetensors").write_bytes(b"x" * 1000)
    (run / "ratio_metrics.json").write_text(json.dumps({"train_trials": 640, "train_scenes": 5, "members": [{}, {}],
                                                        "ensemble": {"auc": 0.9, "ece": 0.05}}))
    model = {"hidden_dim": 64, "crop_size_m": 0.1, "crop_cells": 8, "crop_kind": crop_kind, "gripper_cells": [9, 3, 5]}
    (run / "ratio_seed0.config.json").write_text(json.dumps({"model": model, "steps": 2000}))
    if occupancy is not None:
        (run / "occupancy_metrics.json").write_text(json.dumps(occupancy))
        (run / "occupancy.config.json").write_text(json.dumps({"model": {"resolution": 64, "feature_dim": 16}}))
    full = run / "first_grasp" / "packed" / "full"
    full.mkdir(parents=True)
    (full / "summary.json").write_text(json.dumps({"success_rate": 0.6, "success_rate_ci95": [0.5, 0.7], "rounds": 100,
                                                   "grasps": 100, "outcomes": {"success": 60,
                                                                               "collision_on_approach": 30}}))
    return run


def test_extra_rows_carry_labels_views_occupancy_and_outcomes(tmp_path: Path) -> None:
    out = tmp_path / "study"
    (out / "occupancy").mkdir(parents=True)
    (out / "occupancy" / "occupancy_metrics.json").write_text(json.dumps({"iou_uniform_queries": 0.4}))
    grid = _run(tmp_path, "g", "gripper", {"train_scenes": 1600, "steps": 12000})
    crop = _run(tmp_path, "c", "xy", None)
    args = argparse.Namespace(out=out, scenes=[], hidden=[], extra=[f"{grid}=gripper grid", str(crop)], train="t",
                              test="s", eval_seed=3000, eval_rounds=100, reference_label="before")
    table = collect(args)
    rows = {r["run"]: r for r in table["rows"]}
    assert set(rows) == {"gripper grid", "c"}
    assert rows["gripper grid"]["crop_kind"] == "gripper" and rows["gripper grid"]["occupancy_train_scenes"] == 1600
    assert rows["c"]["occupancy_train_scenes"] is None and rows["c"]["members"] == 2
    assert rows["c"]["first_grasp_outcomes"]["collision_on_approach"] == 30
    text = "\n".join(scaling(table))
    assert rows["gripper grid"]["occupancy_resolution"] == 64 and rows["c"]["occupancy_resolution"] is None
    assert "| gripper grid | 640 | 64 | gripper grid 9 x 3 x 5 | R 64, C 16; 1,600 / 12,000 | 2 | 2000 |" in text
    assert "| c | 640 | 64 | xy crop 0.10 m / 8 | R 32, C 16; 320 / 6,000 |" in text
    assert "| 30 of 100 |" in text
