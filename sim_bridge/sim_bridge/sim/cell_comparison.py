"""The arm cell against the free-hand benchmark on the same scenes (issue 11's bar: within 10 points).

``ros2 run bayesgrasp_ros cell --rounds 20 --summary runs/cell/summary.json`` (the main command, with the arm and
ROS) writes the cell's totals; then

``python -m sim_bridge.sim.cell_comparison --cell-summary runs/cell/summary.json --out docs/benchmarks/cell.json``

runs the benchmark's ``full`` method (the free hand, no arm, no ROS) on the same scene seeds, objects and scene type,
and writes both side by side with the difference in success rate and percent cleared (percentage points).
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from pathlib import Path

from bayesgrasp_core.benchmarks.machine import machine_description
from sim_bridge.sim.benchmark import add_arguments, run_simulation

__all__ = ["compare", "main"]

KEYS = ("success_rate", "success_rate_ci95", "percent_cleared", "percent_cleared_ci95", "grasps")


def compare(cell: dict, free_hand: dict) -> dict:
    """Both sets of figures and the cell's difference from the free hand (points)."""
    return {"cell": cell, "free_hand": {k: free_hand[k] for k in (*KEYS, "rounds", "objects_placed", "outcomes")},
            "difference_points": {"success_rate": 100 * (cell["success_rate"] - free_hand["success_rate"]),
                                  "percent_cleared": cell["percent_cleared"] - free_hand["percent_cleared"]}}


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cell-summary", type=Path, required=True, help="the cell's --summary JSON")
    parser.add_argument("--out", type=Path, default=Path("docs/benchmarks/cell.json"))
    parser.add_argument("--runs", type=Path, default=Path("runs/cell_comparison"), help="the benchmark's run files")
    args = parser.parse_args(argv)
    try:
        cell = json.loads(args.cell_summary.read_text())
        rounds, seed = int(cell["rounds_requested"]), int(cell["first_seed"])
        objects, num_objects, scene_type = str(cell["objects"]), int(cell["num_objects"]), str(cell["scene_type"])
    except (OSError, ValueError, KeyError, TypeError) as err:
        parser.error(f"{args.cell_summary}: not a cell summary ({err})")
    if not cell.get("completed", False):
        parser.error(f"{args.cell_summary}: the cell run did not complete; compare a complete run")
    bench = argparse.ArgumentParser()
    add_arguments(bench)
    counts = ["--rounds", str(rounds), "--pile-rounds", "0"] if scene_type == "packed" else \
        ["--rounds", "0", "--pile-rounds", str(rounds), "--pile-methods", "full"]
    bench_args = bench.parse_args([*counts, "--methods", "full", "--efficiency-scenes", "0", "--seed", str(seed),
                                   "--objects", objects, "--num-objects", str(num_objects)])
    results = run_simulation(bench_args, args.runs)
    free_hand = results["clutter"][scene_type]["full"]
    out = {**compare(cell, free_hand), "date": datetime.date.today().isoformat(), "machine": machine_description(),
           "scene_seeds": [seed, seed + rounds - 1], "scene_type": scene_type, "objects": objects}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2))
    d = out["difference_points"]
    print(f"cell {100 * cell['success_rate']:.1f} % success / {cell['percent_cleared']:.1f} % cleared; free hand "
          f"{100 * free_hand['success_rate']:.1f} % / {free_hand['percent_cleared']:.1f} %; difference "
          f"{d['success_rate']:+.1f} / {d['percent_cleared']:+.1f} points; written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
