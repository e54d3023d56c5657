"""sim_bridge.sim.objects_left: each grasp's outcome by the objects left, and the training sets' object counts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sim_bridge.doc_tables import objects_left
from sim_bridge.sim.objects_left import after_outcome, by_objects_left, dataset_object_counts, main


def _attempt(outcome: str) -> dict:
    return {"x_S": [0.1, 0.1, 0.07], "yaw_rad": 0.0, "success": outcome == "success", "outcome": outcome}


ROUNDS = [  # 3 objects: success, miss, success, collision, success (cleared); 2 objects: collision, collision
    {"objects_placed": 3, "attempts": [_attempt(o) for o in
                                       ("success", "missed", "success", "collision_on_approach", "success")]},
    {"objects_placed": 2, "attempts": [_attempt("collision_on_approach"), _attempt("collision_on_approach")]},
]


def test_each_grasp_counts_against_the_objects_left_before_it() -> None:
    table = by_objects_left(ROUNDS)
    assert list(table) == [3, 2, 1]
    assert (table[3]["grasps"], table[3]["successes"]) == (1, 1)
    assert (table[2]["grasps"], table[2]["successes"]) == (4, 1)  # a miss, a success, then the second round's two
    assert table[2]["outcomes"] == {"missed": 1, "success": 1, "collision_on_approach": 2}
    assert (table[1]["grasps"], table[1]["successes"]) == (2, 1) and table[1]["success_rate"] == 0.5
    low, high = table[1]["success_rate_ci95"]
    assert 0.0 < low < 0.5 < high < 1.0


def test_each_grasp_counts_by_the_attempt_before_it_repeating_a_failure_or_not() -> None:
    moved = dict(_attempt("success"), x_S=[0.1, 0.15, 0.07])  # 5 cm from the failure before it
    turned = dict(_attempt("collision_on_approach"), yaw_rad=1.5)  # the same spot, the hand turned 86 deg
    flipped = dict(_attempt("success"), yaw_rad=1.5 + 3.1)  # that one turned by about pi: the same grasp again
    rounds = ROUNDS + [{"objects_placed": 1, "attempts": [_attempt("missed"), moved]},
                       {"objects_placed": 1, "attempts": [_attempt("missed"), turned, flipped]}]
    table = after_outcome(rounds)
    assert (table["after_success"]["grasps"], table["after_success"]["successes"]) == (2, 0)
    # the first round's miss -> success and collision -> success, the second round's collision -> collision, and
    # the pi-flipped grasp repeating the turned one
    assert (table["repeating_a_failure"]["grasps"], table["repeating_a_failure"]["successes"]) == (4, 3)
    assert (table["after_other_failure"]["grasps"], table["after_other_failure"]["successes"]) == (2, 1)
    assert sum(v["grasps"] for v in table.values()) == sum(len(r["attempts"]) - 1 for r in rounds)


def test_the_command_writes_the_json_the_docs_render(tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "rounds.jsonl").write_text("\n".join(json.dumps(r) for r in ROUNDS) + "\n")
    data = tmp_path / "data"
    data.mkdir()
    np.savez(data / "shard_00000.npz", num_objects=np.array([5, 4, 5], np.int32))
    np.savez(data / "shard_00001.npz", num_objects=np.array([1], np.int32))
    assert dataset_object_counts(data) == {1: 1, 4: 1, 5: 2}
    out = tmp_path / "objects_left.json"
    assert main(["--run", "full", str(run), "--dataset", str(data), "--what", "two rounds", "--out", str(out)]) == 0
    text = "\n".join(objects_left(json.loads(out.read_text())))
    assert "two rounds" in text and "| run | 3 left | 2 left | 1 left |" in text
    assert "| full (2 rounds) | 100 (1) | 25 (4) | 50 (2) |" in text
    assert f"| `{data}` | 1 | 0 | 0 | 1 | 2 |" in text
    assert f"(`{out}`)" in text and "| run | after a success | repeating the failure before it |" in text
    row = next(line for line in text.splitlines() if line.startswith("| full | "))
    assert row.startswith("| full | 0.0 [") and "66.7 [" in row and row.endswith("(3) | - |")


def test_a_row_joins_the_seed_ranges_of_one_method_run_apart(tmp_path: Path) -> None:
    halves = []
    for k, rounds in enumerate((ROUNDS[:1], ROUNDS[1:])):
        (tmp_path / f"half{k}").mkdir()
        (tmp_path / f"half{k}" / "rounds.jsonl").write_text("\n".join(json.dumps(r) for r in rounds) + "\n")
        halves.append(str(tmp_path / f"half{k}"))
    out = tmp_path / "joined.json"
    assert main(["--run", "full", ",".join(halves), "--what", "two halves", "--out", str(out)]) == 0
    joined = json.loads(out.read_text())["runs"]["full"]
    assert joined["rounds"] == len(ROUNDS)
    assert joined["by_objects_left"] == json.loads(json.dumps(by_objects_left(ROUNDS)))
    with pytest.raises(SystemExit):  # every part must be a run
        main(["--run", "full", f"{halves[0]},{tmp_path / 'missing'}", "--what", "x", "--out", str(out)])


def test_what_is_not_a_run_or_a_data_set_is_refused(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        main(["--run", "full", str(tmp_path / "missing"), "--what", "x", "--out", str(tmp_path / "o.json")])
    with pytest.raises(FileNotFoundError, match="no shard"):
        dataset_object_counts(tmp_path)
    assert not (tmp_path / "o.json").exists()


def test_rows_and_training_sets_of_an_earlier_table_are_kept_with_where_they_were_measured(tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "rounds.jsonl").write_text("\n".join(json.dumps(r) for r in ROUNDS) + "\n")
    earlier = tmp_path / "earlier.json"
    earlier.write_text(json.dumps({"date": "2026-01-02", "machine": "the old box", "what": "old", "datasets":
                                   {"data/a": {"5": 3}}, "runs": {"full": {"dir": "gone", "rounds": 9,
                                                                           "by_objects_left": {"1": {
                                                                               "grasps": 4, "successes": 1,
                                                                               "success_rate": 0.25}}}}}))
    out = tmp_path / "objects_left.json"
    assert main(["--run", "full, new", str(run), "--keep", "full", "full, old", "--keep-from", str(earlier),
                 "--keep-datasets", "--what", "both", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert list(result["runs"]) == ["full, new", "full, old"]
    assert result["runs"]["full, old"]["measured"] == {"date": "2026-01-02", "machine": "the old box"}
    assert result["datasets"] == {"data/a": {"5": 3}}
    text = "\n".join(objects_left(result))
    assert "| full, old (9 rounds; measured 2026-01-02 on the old box) | - | - | 25 (4) |" in text
    # kept again, the mark stays the first measurement's
    again = tmp_path / "again.json"
    assert main(["--run", "full, newer", str(run), "--keep", "full, old", "full, oldest", "--keep-from", str(out),
                 "--what", "again", "--out", str(again)]) == 0
    assert json.loads(again.read_text())["runs"]["full, oldest"]["measured"]["date"] == "2026-01-02"
    for bad in (["--keep", "nothing", "x", "--keep-from", str(earlier)],       # no such row
                ["--keep", "full", "full, new", "--keep-from", str(earlier)],  # label taken
                ["--keep", "full", "x", "--keep-from", str(tmp_path / "missing.json")]):
        with pytest.raises(SystemExit):
            main(["--run", "full, new", str(run), *bad, "--what", "x", "--out", str(tmp_path / "o.json")])
    assert not (tmp_path / "o.json").exists()
