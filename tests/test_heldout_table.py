"""sim_bridge.sim.heldout_table: the held-out shapes' table from run directories of the same scenes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sim_bridge.doc_tables import heldout
from sim_bridge.sim.heldout_table import heldout_table, keep_rows, main

HARNESS = {"scene": {"object_set": "heldout", "scene_type": "packed"}, "seed": 5000}


def _run(directory: Path, successes: int, grasps: int = 10, rounds: int = 2, **harness: object) -> Path:
    directory.mkdir(parents=True)
    (directory / "run_config.json").write_text(json.dumps({"harness": {**HARNESS, **harness}, "method": "full"}))
    summary = {"rounds": rounds, "grasps": grasps, "successes": successes, "objects_placed": 10,
               "objects_cleared": successes, "success_rate": successes / grasps, "success_rate_ci95": [0.1, 0.9],
               "percent_cleared": 10.0 * successes, "percent_cleared_ci95": [5.0, 95.0], "outcomes": {},
               "wall_s": 3.0}
    (directory / "summary.json").write_text(json.dumps(summary))
    return directory


def test_rows_of_the_same_scenes_make_the_table_the_docs_render(tmp_path: Path) -> None:
    full, old = _run(tmp_path / "a" / "full", 7), _run(tmp_path / "b" / "full", 4)
    table = heldout_table([("full", full), ("full, older weights", old)])
    assert table["scene_seeds"] == [5000, 5001] and table["scene_type"] == "packed"
    assert list(table["rows"]) == ["full", "full, older weights"] and "wall_s" not in table["rows"]["full"]
    out = tmp_path / "heldout.json"
    assert main(["--row", "full", str(full), "--row", "full, older weights", str(old), "--weights", "w",
                 "--command", "c", "--out", str(out)]) == 0
    text = "\n".join(heldout(json.loads(out.read_text())))
    assert "2 packed rounds per method, scene seeds 5000-5001, weights: w" in text
    assert "| full | 70.0 [10.0, 90.0] | 70.0 [5.0, 95.0] | 10 |" in text


def test_runs_of_other_scenes_or_unfinished_runs_are_refused(tmp_path: Path) -> None:
    full = _run(tmp_path / "a" / "full", 7)
    with pytest.raises(ValueError, match="same scenes"):
        heldout_table([("full", full), ("other seeds", _run(tmp_path / "s", 3, seed=6000))])
    with pytest.raises(ValueError, match="same scenes"):
        heldout_table([("full", full), ("fewer rounds", _run(tmp_path / "r", 3, rounds=1))])
    with pytest.raises(ValueError, match="first row"):
        heldout_table([("oracle", full)])
    with pytest.raises(ValueError, match="held-out shapes"):
        heldout_table([("full", _run(tmp_path / "t", 3, scene={"object_set": "test", "scene_type": "packed"}))])
    with pytest.raises(FileNotFoundError, match="not a finished run"):
        heldout_table([("full", full), ("missing", tmp_path / "missing")])
    with pytest.raises(SystemExit):
        main(["--row", "full", str(tmp_path / "missing"), "--weights", "w", "--command", "c"])


def test_rows_of_an_earlier_table_of_the_same_scenes_are_kept_under_new_labels(tmp_path: Path) -> None:
    out = tmp_path / "heldout.json"
    first = _run(tmp_path / "a" / "full", 7)
    assert main(["--row", "full", str(first), "--weights", "w", "--command", "c", "--out", str(out)]) == 0
    second = _run(tmp_path / "b" / "full", 9)
    assert main(["--row", "full", str(second), "--keep", "full", "full, older weights", "--weights", "w2",
                 "--command", "c2", "--out", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert list(rows) == ["full", "full, older weights"]
    assert rows["full"]["successes"] == 9 and rows["full, older weights"]["successes"] == 7
    table = heldout_table([("full", second)])
    with pytest.raises(ValueError, match="other scenes"):
        keep_rows(table, {**json.loads(out.read_text()), "scene_seeds": [6000, 6001]}, [("full", "old")])
    with pytest.raises(ValueError, match="no row"):
        keep_rows(table, json.loads(out.read_text()), [("oracle", "old")])
    with pytest.raises(ValueError, match="there already"):
        keep_rows(table, json.loads(out.read_text()), [("full, older weights", "full")])
    with pytest.raises(SystemExit):
        main(["--row", "full", str(second), "--keep", "full", "x", "--keep-from", str(tmp_path / "none.json"),
              "--weights", "w", "--command", "c", "--out", str(out)])
