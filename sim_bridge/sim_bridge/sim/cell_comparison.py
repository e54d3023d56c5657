"""The arm cell against the free-hand benchmark on the same scenes (issue 11's bar: within 10 points).

``ros2 run bayesgrasp_ros cell --rounds 20 --summary runs/cell/summary.json`` (the main command, with the arm and
ROS) writes the cell's totals; then

``python -m sim_bridge.sim.cell_comparison --cell-summary runs/cell/summary.json --out docs/benchmarks/cell.json``

runs a benchmark method on the free hand (no arm, no ROS) on the same scene seeds, objects and scene type, and writes
both side by side with the difference in success rate and percent cleared (percentage points). ``--method``
(default: what infer_node serves, the candidates the cell executes, :data:`SERVED_METHOD`: with the serving
``choose_by`` "success_odds_sampled" and ``table_depth_scale`` true, ``full_margin_ghmc_table_scale``, the candidate
of highest success odds among the MAP ascent's end points and the gHMC samples on the cloud with its depth scale
undone; else ``full_margin``, ``full`` (the paper's MAP first, with ``approach_weight`` 0) or ``full_occupancy``)
names it; ``full`` is run too and recorded as ``free_hand_full``.
``--other-cell SUMMARY [SETTING]`` adds cell runs of another setting on the same scenes (e.g. ``cell --push-through``,
the arm without its contact stop, or a run with other infer_node parameters) as rows of their own, SETTING naming
it in the table. A summary without ``abort_on_contact`` comes from a cell that had no
contact stop (before 2026-12-16) and is recorded with ``abort_on_contact: false``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from pathlib import Path

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.plan_types import APPROACH_WEIGHT, SERVED_CHOICE, SERVED_TABLE_SCALE
from sim_bridge.sim.benchmark import add_arguments, run_simulation
from sim_bridge.sim.methods import TABLE_SCALE_SUFFIX

__all__ = ["compare", "main"]

KEYS = ("success_rate", "success_rate_ci95", "percent_cleared", "percent_cleared_ci95", "grasps")


SUMMARY_KEYS = ("rounds_requested", "first_seed", "objects", "num_objects", "scene_type", "success_rate",
                "percent_cleared", "grasps")
"""What a cell summary (``cell --summary``) must hold to be compared."""
FREE_HAND_METHODS = ("full_margin_ghmc_table_scale", "full_table_scale", "full_margin_ghmc", "full_margin",
                     "full_occupancy", "full")
"""What the cell can be compared with: the success odds among the end points and the gHMC samples, among the end
points alone, the occupancy ranking, or the paper's MAP (``_table_scale``: on clouds with the depth scale undone)."""
_ODDS_METHODS = {"success_odds_sampled": "full_margin_ghmc", "success_odds": "full_margin"}
SERVED_METHOD = (_ODDS_METHODS.get(SERVED_CHOICE, "full" if APPROACH_WEIGHT == 0.0 else "full_occupancy")
                 + (TABLE_SCALE_SUFFIX if SERVED_TABLE_SCALE else ""))
"""The free-hand method of what infer_node serves (its default ``choose_by``, ``approach_weight`` and
``table_depth_scale``)."""
APPROACH_OUTCOMES = ("collision_pregrasp", "collision_on_approach")
"""The free hand's outcomes that the cell's approach failures (its contact stop, unreachable motions) stand for."""


def _figures(free_hand: dict) -> dict:
    """What cell.json keeps of a free-hand benchmark summary."""
    return {k: free_hand[k] for k in (*KEYS, "rounds", "objects_placed", "outcomes")}


def _difference(cell: dict, free_hand: dict) -> dict:
    return {"success_rate": 100 * (cell["success_rate"] - free_hand["success_rate"]),
            "percent_cleared": cell["percent_cleared"] - free_hand["percent_cleared"]}


def compare(cell: dict, free_hand: dict, others: list[dict] | None = None) -> dict:
    """Both sets of figures, the cell's difference from the free hand (points) and, when the cell counted them, the
    share of grasps that failed in the approach on each side (%); ``others`` (cell summaries of other settings on the
    same scenes) each with their own difference."""
    out = {"cell": cell, "free_hand": _figures(free_hand),
           "difference_points": _difference(cell, free_hand)}
    if "approach_failures" in cell and cell["grasps"] and free_hand["grasps"]:
        hand = sum(free_hand["outcomes"].get(k, 0) for k in APPROACH_OUTCOMES)
        out["approach_failure_percent"] = {"cell": 100 * cell["approach_failures"] / cell["grasps"],
                                           "free_hand": 100 * hand / free_hand["grasps"]}
    if others:
        out["other_cells"] = [{"abort_on_contact": False, **o, "difference_points": _difference(o, free_hand)}
                              for o in others]
    return out


def _read_summary(parser: argparse.ArgumentParser, path: Path) -> dict:
    try:
        cell = json.loads(path.read_text())
        if not isinstance(cell, dict):
            raise TypeError(f"a JSON {type(cell).__name__}, not an object")
        missing = [k for k in SUMMARY_KEYS if k not in cell]
    except (OSError, ValueError, TypeError) as err:
        parser.error(f"{path}: not a cell summary ({err})")
    if missing:
        parser.error(f"{path}: not a cell summary (no {', '.join(missing)})")
    if not cell.get("completed", False):
        parser.error(f"{path}: the cell run did not complete; compare a complete run")
    return cell


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cell-summary", type=Path, required=True, help="the cell's --summary JSON")
    parser.add_argument("--out", type=Path, default=Path("docs/benchmarks/cell.json"))
    parser.add_argument("--runs", type=Path, default=Path("runs/cell_comparison"), help="the benchmark's run files")
    parser.add_argument("--other-cell", nargs="+", action="append", default=[], metavar=("SUMMARY", "SETTING"),
                        help="a cell summary of another setting on the same scenes, and optionally words naming the "
                             "setting for the table (repeatable)")
    parser.add_argument("--method", choices=FREE_HAND_METHODS, default=SERVED_METHOD,
                        help="the free-hand method the cell is compared with (what its infer_node serves)")
    args = parser.parse_args(argv)
    cell = _read_summary(parser, args.cell_summary)
    scenes = ("rounds_requested", "first_seed", "objects", "num_objects", "scene_type")
    if any(len(o) > 2 for o in args.other_cell):
        parser.error("--other-cell takes a summary and at most one SETTING (quote its words)")
    paths = [Path(o[0]) for o in args.other_cell]
    others = [{**_read_summary(parser, Path(o[0])), **({"setting": o[1]} if len(o) == 2 else {})}
              for o in args.other_cell]
    for path, other in zip(paths, others):
        if any(other[k] != cell[k] for k in scenes):
            parser.error(f"{path}: not the same scenes as {args.cell_summary} ({', '.join(scenes)})")
    rounds, seed = int(cell["rounds_requested"]), int(cell["first_seed"])
    objects, num_objects, scene_type = str(cell["objects"]), int(cell["num_objects"]), str(cell["scene_type"])
    bench = argparse.ArgumentParser()
    add_arguments(bench)
    methods = sorted({args.method, "full"})
    counts = ["--rounds", str(rounds), "--pile-rounds", "0"] if scene_type == "packed" else \
        ["--rounds", "0", "--pile-rounds", str(rounds), "--pile-methods", *methods]
    bench_args = bench.parse_args([*counts, "--methods", *methods, "--efficiency-scenes", "0", "--seed", str(seed),
                                   "--objects", objects, "--num-objects", str(num_objects)])
    results = run_simulation(bench_args, args.runs)
    free_hand = results["clutter"][scene_type][args.method]
    full = results["clutter"][scene_type]["full"]
    out = {**compare(cell, free_hand, others), "free_hand_method": args.method,
           "free_hand_full": _figures(full),
           "date": datetime.date.today().isoformat(), "machine": machine_description(),
           "scene_seeds": [seed, seed + rounds - 1], "scene_type": scene_type, "objects": objects}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2))
    d = out["difference_points"]
    print(f"cell {100 * cell['success_rate']:.1f} % success / {cell['percent_cleared']:.1f} % cleared; free hand "
          f"({args.method}) "
          f"{100 * free_hand['success_rate']:.1f} % / {free_hand['percent_cleared']:.1f} %; difference "
          f"{d['success_rate']:+.1f} / {d['percent_cleared']:+.1f} points; written {args.out}")
    if "approach_failure_percent" in out:
        a = out["approach_failure_percent"]
        print(f"failed in the approach: cell {a['cell']:.1f} % of grasps, free hand {a['free_hand']:.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
