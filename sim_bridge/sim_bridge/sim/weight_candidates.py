r"""Candidate weights against the shipped ones, paired on the same development scenes (issue 11: keep what helps).

``python -m sim_bridge.sim.weight_candidates --candidate "occupancy inputs" runs/s8/ar_occin runs/s8/occin/weights``
``[--candidate NAME RUNS WEIGHTS ...] [--reference runs/approach_ranking] [--reference-weights DIR]``
``[--reference-label LABEL]``

Each ``RUNS`` is an :mod:`sim_bridge.sim.approach_ranking` runs directory made with ``--model WEIGHTS`` (its
``full/`` run, the paper's MAP, and its ``lambda_<w>/`` runs, the served ranking); the reference is the one of the
shipped weights (or, with ``--reference-weights`` and ``--reference-label``, any earlier weights). For every candidate and every run name it shares with the reference it reports the first-grasp
success (95 % Wilson interval) and, paired on the scenes both ran, the scenes only the candidate / only the
reference succeeds on with the exact two-sided sign test. Beside them: the weights' test AUC and ECE
(``ratio_metrics.json``) and the occupancy network's test IoU (``occupancy_metrics.json``), so that a candidate with
a better AUC or IoU but a worse first grasp shows as such. A candidate's settings must match the reference's (the
runs' ``run_config.json`` harness records): scenes made with another camera or object set are refused.

Writes ``--out`` (JSON, with the date and the machine); ``python -m sim_bridge.doc_tables`` renders it.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from pathlib import Path

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR
from bayesgrasp_core.train.common import save_json
from sim_bridge.sim.approach_ranking import first_grasps, outcomes, paired

__all__ = ["REFERENCE_LABEL", "compare_runs", "weights_metrics", "summary_lines", "main"]

RUN_NAMES = ("full", "lambda_100")
"""The runs compared: the paper's MAP and the occupancy ranking (lambda = 100, served until 2026-12-17)."""
REFERENCE_LABEL = "shipped"
"""The reference's name in the table when none is given (the shipped weights)."""


def _harness(directory: Path) -> dict:
    path = directory / "run_config.json"
    if not path.is_file():
        raise FileNotFoundError(f"{directory} is not a harness run (no run_config.json)")
    record = json.loads(path.read_text())["harness"]
    return {k: v for k, v in record.items() if k != "seed"}  # halves of one range may start at other seeds


def compare_runs(reference: Path, candidate: Path, names: tuple[str, ...] = RUN_NAMES) -> dict:
    """Per run name both directories hold: the candidate's first grasps paired with the reference's."""
    rows = {}
    for name in names:
        ref_dir, cand_dir = reference / name, candidate / name
        if not (ref_dir / "rounds.jsonl").is_file() or not (cand_dir / "rounds.jsonl").is_file():
            continue
        if _harness(ref_dir) != _harness(cand_dir):
            raise ValueError(f"{cand_dir} was run with other scene or hand settings than {ref_dir}")
        base, other = outcomes(first_grasps(ref_dir)), outcomes(first_grasps(cand_dir))
        row = paired(base, other)
        row["reference_success_rate"] = paired(other, base)["success_rate"]  # on the scenes both ran
        rows[name] = row
    if not rows:
        raise ValueError(f"{candidate} and {reference} share none of the runs {names}")
    return rows


def weights_metrics(weights: Path) -> dict:
    """Test AUC / ECE of the ratio ensemble and test IoU of the occupancy network, as the weights record them."""
    def read(name: str) -> dict:
        path = weights / name
        return json.loads(path.read_text()) if path.is_file() else {}
    ratio, occupancy = read("ratio_metrics.json"), read("occupancy_metrics.json")
    configs = read("configs.json")
    return {"weights_dir": str(weights), "test_auc": ratio.get("ensemble", {}).get("auc"),
            "test_ece": ratio.get("ensemble", {}).get("ece"), "train_trials": ratio.get("train_trials"),
            "occupancy_iou_uniform": occupancy.get("iou_uniform_queries"),
            "occupancy_steps": occupancy.get("steps"), "occupancy_train_scenes": occupancy.get("train_scenes"),
            "occupancy_inputs": bool(configs.get("ratio", {}).get("occupancy_inputs", False))}


def summary_lines(rows: list[dict]) -> list[str]:
    """One line per candidate and run: its first-grasp success against the reference's on the shared scenes."""
    return [f"{row['candidate']:>24} {name:>11}: {100 * r['success_rate']:.1f} % against "
            f"{100 * r['reference_success_rate']:.1f} % on {r['scenes']} scenes, only it / only the reference "
            f"{r['only_this_succeeds']} / {r['only_full_succeeds']}, p = {r['sign_test_p']:.2g}"
            for row in rows for name, r in row["first_grasp"].items()]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidate", nargs=3, action="append", required=True, metavar=("NAME", "RUNS", "WEIGHTS"),
                        help="a label, its approach_ranking runs directory and its weights directory")
    parser.add_argument("--reference", type=Path, default=Path("runs/approach_ranking"),
                        help="the shipped weights' approach_ranking runs directory")
    parser.add_argument("--reference-weights", type=Path, default=DEFAULT_WEIGHTS_DIR)
    parser.add_argument("--reference-label", default=REFERENCE_LABEL, help="the reference's name in the table")
    parser.add_argument("--out", type=Path, default=Path("docs/benchmarks/weight_candidates.json"))
    args = parser.parse_args(argv)
    for _, runs, weights in args.candidate:
        for path in (Path(runs), Path(weights)):
            if not path.is_dir():
                parser.error(f"--candidate: {path} is not a directory")
    rows = []
    for label, runs, weights in args.candidate:
        rows.append({"candidate": label, "runs": runs, **weights_metrics(Path(weights)),
                     "first_grasp": compare_runs(args.reference, Path(runs))})
    seeds = sorted(first_grasps(args.reference / "full"))
    harness = _harness(args.reference / "full")
    payload = {"date": datetime.date.today().isoformat(), "machine": machine_description(),
               "scene_seeds": [seeds[0], seeds[-1]], "objects_per_scene": harness["scene"].get("num_objects"),
               "reference": {"label": args.reference_label, "runs": str(args.reference),
                                                                   **weights_metrics(args.reference_weights)},
               "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_json(args.out, payload)
    print("\n".join([*summary_lines(rows), f"wrote {args.out}"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
