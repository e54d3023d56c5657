"""sim_bridge.sim.scaling_rows: a promoted weights directory's row added to a committed scaling table."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sim_bridge.doc_tables import first_grasp_readme
from sim_bridge.sim.scaling_rows import add_rows, main, relabel, run_dir_from_weights

EARLIER = {"date": "2026-12-16", "machine": "m", "eval_seeds": [3000, 3099], "reference_label": "session 2",
           "reference_shipped_weights": {"first_grasp_success": 0.54, "first_grasp_ci95": [0.44, 0.63], "scenes": 100,
                                         "grasps": 100, "first_grasp_outcomes": {"collision_on_approach": 36}},
           "rows": [{"run": "shipped: old", "train_trials": 640, "crop_kind": "gripper", "gripper_cells": [9, 3, 5],
                     "crop_size_m": 0.1, "crop_cells": 8, "first_grasp_success": 0.7,
                     "first_grasp_ci95": [0.6, 0.8], "grasps": 100, "first_grasp_outcomes": {"collision_on_approach": 20}}]}


def _weights(directory: Path) -> Path:
    directory.mkdir(parents=True)
    (directory / "ratio_0.safetensors").write_bytes(b"x" * 2000)
    (directory / "ratio_metrics.json").write_text(json.dumps({"train_trials": 1280, "train_scenes": 10,
                                                              "members": [{}] * 6, "ensemble": {"auc": 0.93,
                                                                                                "ece": 0.05}}))
    model = {"hidden_dim": 64, "crop_size_m": 0.1, "crop_cells": 8, "crop_kind": "gripper", "gripper_cells": [9, 3, 5]}
    (directory / "train_ratio_seed0.config.json").write_text(json.dumps({"model": model, "steps": 2000}))
    (directory / "occupancy_metrics.json").write_text(json.dumps({"train_scenes": 6000, "steps": 6000}))
    (directory / "configs.json").write_text(json.dumps({"occupancy": {"resolution": 64, "feature_dim": 16}}))
    return directory


def test_a_weights_directory_becomes_a_row_of_the_table_the_readme_renders(tmp_path: Path) -> None:
    table_path = tmp_path / "scaling.json"
    table_path.write_text(json.dumps(EARLIER))
    out = tmp_path / "rows"
    full = out / "row0" / "first_grasp" / "packed" / "full"  # the first-grasp run, made already: nothing is run
    full.mkdir(parents=True)
    (full / "summary.json").write_text(json.dumps({"success_rate": 0.8, "success_rate_ci95": [0.71, 0.87],
                                                   "rounds": 100, "grasps": 100,
                                                   "outcomes": {"collision_on_approach": 12}}))
    assert main(["--table", str(table_path), "--weights", str(_weights(tmp_path / "w")), "shipped: new",
                 "--relabel", "shipped: old", "previously shipped: old", "--out", str(out)]) == 0
    table = json.loads(table_path.read_text())
    assert [r["run"] for r in table["rows"]] == ["previously shipped: old", "shipped: new"]
    new = table["rows"][1]
    assert new["occupancy_resolution"] == 64 and new["occupancy_train_scenes"] == 6000 and new["members"] == 6
    assert new["test_auc"] == 0.93 and new["weights_mb"] == pytest.approx(0.002)
    assert table["date"] == "2026-12-16" and table["machine"] == "m" and set(new["measured"]) == {"date", "machine"}
    text = "\n".join(first_grasp_readme(table))
    assert "| shipped: new (1,280 training trials, gripper grid 9 x 3 x 5) | 80.0 [71.0, 87.0] | 12 of 100 |" in text
    assert "| previously shipped: old (640 training trials" in text and "| session 2 | 54.0" in text


def test_bad_weights_and_labels_are_refused(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="configs.json missing"):
        run_dir_from_weights(tmp_path, tmp_path / "run")
    with pytest.raises(ValueError, match="no row"):
        relabel(EARLIER, [("absent", "x")])
    with pytest.raises(ValueError, match="exists already"):
        relabel({**EARLIER, "rows": [*EARLIER["rows"], {**EARLIER["rows"][0], "run": "b"}]}, [("b", "shipped: old")])
    with pytest.raises(ValueError, match="exists already"):
        add_rows(EARLIER, [{"run": "shipped: old"}])
    with pytest.raises(SystemExit):
        main(["--table", str(tmp_path / "none.json")])
