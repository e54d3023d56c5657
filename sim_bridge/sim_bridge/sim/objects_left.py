"""Where a round of clutter removal loses: each grasp's outcome by the number of objects still in the scene, from
benchmark run directories; and, beside them, how many objects the training sets' scenes hold.

``python -m sim_bridge.sim.objects_left --run full runs/report/sim/packed/full --run oracle DIR[,DIR ...] ...
[--dataset data/train_v2 ...] [--keep LABEL NEW_LABEL ...] [--keep-datasets] --out docs/benchmarks/objects_left.json``

Beside it, each run's grasps by what came just before them (:func:`after_outcome`): a success, a failure the grasp
repeats (within ``full_memory``'s radius and yaw of it, :data:`sim_bridge.sim.methods.MEMORY_RADIUS_M`), or a failure
it does not repeat: a planner that sees an unchanged view gives the same grasp again.

``--keep`` carries a row of an earlier table over (``--keep-from``, by default the ``--out`` file) under a new label
(its run directory may be on another machine by now), with the date and machine it was measured on;
``--keep-datasets`` carries the earlier table's training-set counts over (the shards need not be here).

A round starts with ``objects_placed`` objects and loses one with every success, so the k-th grasp of a round is made
with ``objects_placed - (successes before it)`` objects left (an object that falls out of the workspace between
grasps is not counted, so the figure is an upper bound on the objects in view; the summaries report such falls as
``objects_fell_out``, rare on packed scenes). Per count: grasps, successes, the outcome counts and the success rate
with its Wilson 95 % interval. Later grasps meet the objects earlier ones left behind, so a falling curve mixes two
things: scenes unlike the training scenes (a lone object fills the 2048-point cloud alone) and the harder objects
that remain; the training sets' counts (``num_objects`` of every scene, read from the shards) say how far the first
reaches. ``python -m sim_bridge.doc_tables`` renders the JSON into ``docs/benchmarks.md``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.metrics import wilson_interval
from bayesgrasp_core.train.common import save_json
from sim_bridge.sim.harness import read_jsonl
from sim_bridge.sim.methods import MEMORY_RADIUS_M, MEMORY_YAW_RAD, repeats_grasp
from sim_bridge.sim.policies import Grasp

__all__ = ["after_outcome", "by_objects_left", "dataset_object_counts", "keep_runs", "main"]


def _rate(successes: int, grasps: int) -> dict:
    return {"grasps": grasps, "successes": successes, "success_rate": successes / grasps if grasps else None,
            "success_rate_ci95": list(wilson_interval(successes, grasps))}


def after_outcome(rounds: list[dict], radius_m: float = MEMORY_RADIUS_M, yaw_rad: float = MEMORY_YAW_RAD) -> dict:
    """{"after_success", "repeating_a_failure", "after_other_failure"} -> {grasps, successes, success_rate,
    success_rate_ci95}: every grasp but a round's first, by the attempt before it (a failure is repeated when the grasp
    lies within radius_m of it at a yaw within yaw_rad, modulo pi: the hand is symmetric)."""
    counts = {"after_success": [0, 0], "repeating_a_failure": [0, 0], "after_other_failure": [0, 0]}
    for r in rounds:
        for before, attempt in zip(r["attempts"], r["attempts"][1:]):
            if before["success"]:
                key = "after_success"
            else:
                failed = Grasp(np.asarray(before["x_S"], dtype=float), float(before["yaw_rad"]))
                repeat = repeats_grasp(np.asarray([attempt["x_S"]]), np.asarray([attempt["yaw_rad"]]), failed,
                                       radius_m, yaw_rad)[0]
                key = "repeating_a_failure" if repeat else "after_other_failure"
            counts[key][0] += bool(attempt["success"])
            counts[key][1] += 1
    return {key: _rate(*value) for key, value in counts.items()}


def by_objects_left(rounds: list[dict]) -> dict[int, dict]:
    """objects left -> {grasps, successes, success_rate, success_rate_ci95, outcomes} over the rounds' attempts
    (rounds as in a run's rounds.jsonl)."""
    outcomes: dict[int, Counter] = {}
    for r in rounds:
        left = int(r["objects_placed"])
        for attempt in r["attempts"]:
            outcomes.setdefault(left, Counter())[attempt["outcome"]] += 1
            left -= bool(attempt["success"])
    table = {}
    for left in sorted(outcomes, reverse=True):
        counts = outcomes[left]
        grasps, successes = sum(counts.values()), counts["success"]
        table[left] = {"grasps": grasps, "successes": successes, "success_rate": successes / grasps,
                       "success_rate_ci95": list(wilson_interval(successes, grasps)), "outcomes": dict(counts)}
    return table


def dataset_object_counts(directory: Path) -> dict[int, int]:
    """objects in the workspace after settling -> scenes, over every shard of a data set."""
    shards = sorted(directory.glob("shard_*.npz"))
    if not shards:
        raise FileNotFoundError(f"{directory} holds no shard_*.npz (not a data set)")
    counts: Counter = Counter()
    for shard in shards:
        with np.load(shard) as data:
            counts.update(int(n) for n in data["num_objects"])
    return dict(sorted(counts.items()))


def keep_runs(runs: dict, earlier: dict, keeps: list[tuple[str, str]]) -> dict:
    """``runs`` with the rows ``keeps`` names (earlier label, new label) appended from the ``earlier`` table, each
    marked with where it was measured (a row kept before keeps its own mark).

    ValueError when the earlier table lacks a label or a new label is taken already.
    """
    runs = dict(runs)
    earlier_runs = earlier.get("runs", {})
    for label, new_label in keeps:
        if label not in earlier_runs:
            raise ValueError(f"the earlier table has no row {label!r} (it has {', '.join(earlier_runs)})")
        if new_label in runs:
            raise ValueError(f"row {new_label!r} is there already")
        measured = earlier_runs[label].get("measured") or {"date": earlier.get("date"),
                                                           "machine": earlier.get("machine")}
        runs[new_label] = {**earlier_runs[label], "measured": measured}
    return runs


def _rounds(directories: str) -> list[dict]:
    """The rounds of one run directory, or of several joined by commas (one method's seed ranges run apart)."""
    rounds = []
    for directory in directories.split(","):
        path = Path(directory) / "rounds.jsonl"
        if not path.is_file():
            raise FileNotFoundError(f"{path} does not exist (not a benchmark run directory)")
        rounds += read_jsonl(path)
    return rounds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", nargs=2, action="append", required=True, metavar=("LABEL", "DIR"),
                        help="a row's label and a method's run directory (rounds.jsonl), or several joined by commas "
                             "(repeatable)")
    parser.add_argument("--dataset", type=Path, action="append", default=[], help="a training set (repeatable)")
    parser.add_argument("--keep", nargs=2, action="append", default=[], metavar=("LABEL", "NEW_LABEL"),
                        help="carry an earlier table's row over under a new label (repeatable)")
    parser.add_argument("--keep-datasets", action="store_true", help="carry the earlier table's training sets over")
    parser.add_argument("--keep-from", type=Path, default=None, help="the earlier table (default: --out)")
    parser.add_argument("--what", required=True, help="which runs these are (weights, scenes), printed above the table")
    parser.add_argument("--out", type=Path, default=Path("docs/benchmarks/objects_left.json"))
    args = parser.parse_args(argv)
    try:
        runs = {label: {"dir": d, "rounds": len(rs := _rounds(d)), "by_objects_left": by_objects_left(rs),
                        "after_outcome": after_outcome(rs)} for label, d in args.run}
        datasets = {str(d): dataset_object_counts(d) for d in args.dataset}
        if args.keep or args.keep_datasets:
            earlier_path = args.keep_from or args.out
            if not earlier_path.is_file():
                raise FileNotFoundError(f"--keep: the earlier table {earlier_path} does not exist")
            earlier = json.loads(earlier_path.read_text())
            runs = keep_runs(runs, earlier, [tuple(k) for k in args.keep])
            if args.keep_datasets:
                datasets = {**earlier.get("datasets", {}), **datasets}
    except (FileNotFoundError, KeyError, ValueError, json.JSONDecodeError) as err:
        parser.error(str(err))
    save_json(args.out, {"date": datetime.date.today().isoformat(), "machine": machine_description(),
                         "what": args.what, "out": str(args.out), "runs": runs, "datasets": datasets})
    for label, run in runs.items():
        cells = ", ".join(f"{k} left {100 * v['success_rate']:.0f} % of {v['grasps']}"
                          for k, v in run["by_objects_left"].items())
        print(f"{label}: {cells}")
        if "after_outcome" in run:  # rows kept from tables made before it existed have none
            print("  after: " + ", ".join(f"{k} {100 * v['success_rate']:.0f} % of {v['grasps']}" if v["grasps"]
                                          else f"{k}: none" for k, v in run["after_outcome"].items()))
    for name, counts in datasets.items():
        print(f"{name}: scenes by objects {counts}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
