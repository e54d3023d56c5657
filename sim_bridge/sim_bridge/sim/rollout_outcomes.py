"""The proposing model's MAP on rolled-out data: its success by how far the scene was played (issue 11).

``python -m sim_bridge.sim.rollout_outcomes --data data/rollout_packed data/rollout_pile
--what "onpolicy13_soup's MAP on the states its own clutter removal leaves" --out docs/benchmarks/rollout_data.json``

A data set made with ``--rollout-grasps K --posterior-pick top`` (:mod:`sim_bridge.sim.rollout`) labels, in each
scene, the proposing weights' MAP first among the posterior proposal's trials, on the state that k grasps of the same
MAP left. Grouped by the objects in the workspace when the frame was taken and by whether the scene was played at all
(``rollout_grasps`` > 0), the MAP's success rate (Wilson 95 % interval) says where the model's own decisions fail:
fresh scenes, as every earlier round labelled, against the states only clutter removal reaches. Training objects,
the data engine's views; the benchmark's rounds (test objects, one fixed view) are the measure of a change.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from pathlib import Path

import numpy as np

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.metrics import wilson_interval
from bayesgrasp_core.train.common import SOURCE_KEY, load_scenes, proposal_indices, save_json

__all__ = ["map_outcomes", "render", "main"]

KEYS = ["grasp_success", "grasp_proposal", "num_objects", "rollout_grasps"]
"""The shard keys read (``rollout_grasps``: data sets made since the option exists)."""


def _rate(success: np.ndarray) -> dict:
    n, k = int(success.size), int(success.sum())
    return {"scenes": n, "successes": k, "success_rate": k / n if n else None,
            "success_rate_ci95": list(wilson_interval(k, n))}


def map_outcomes(scenes: dict[str, np.ndarray], posterior_index: np.ndarray) -> dict:
    """{"all", "fresh", "played", "by_objects": {n: {"fresh", "played"}}} of the MAP's success; scenes as
    :func:`load_scenes` returns them with :data:`KEYS`, posterior_index (D,) each source directory's index of the
    posterior proposal. A scene whose posterior proposal fell back (no object seen) has no MAP and is left out."""
    is_posterior = scenes["grasp_proposal"] == posterior_index[scenes[SOURCE_KEY]][:, None]
    has_map = is_posterior.any(axis=1)
    first = np.argmax(is_posterior, axis=1)
    success = scenes["grasp_success"][np.arange(len(first)), first][has_map]
    played = scenes["rollout_grasps"][has_map] > 0
    objects = scenes["num_objects"][has_map]
    by_objects = {int(n): {"fresh": _rate(success[(objects == n) & ~played]),
                           "played": _rate(success[(objects == n) & played])} for n in sorted(set(objects.tolist()))}
    return {"all": _rate(success), "fresh": _rate(success[~played]), "played": _rate(success[played]),
            "by_objects": by_objects, "without_map": int((~has_map).sum())}


def _cell(rate: dict) -> str:
    if not rate["scenes"]:
        return "-"
    lo, hi = rate["success_rate_ci95"]
    return f"{100 * rate['success_rate']:.1f} [{100 * lo:.1f}, {100 * hi:.1f}] ({rate['scenes']})"


def render(result: dict) -> list[str]:
    """The table of a written JSON (``python -m sim_bridge.doc_tables``): per data set, the MAP's success on fresh
    and on played scenes, by the objects left."""
    counts = sorted({int(n) for table in result["data"].values() for n in table["by_objects"]}, reverse=True)
    lines = [f"Measured {result['date']} on {result['machine']}: {result['what']}; the MAP's success % (95 % Wilson "
             "interval, scenes), the first of each scene's posterior trials (`sim_bridge.sim.rollout_outcomes`).", "",
             "| data | scenes | all | fresh | played | " + " | ".join(f"{n} left, played" for n in counts) + " |",
             "|---" * (5 + len(counts)) + "|"]
    for name, table in result["data"].items():
        cells = [_cell(table["by_objects"][str(n)]["played"]) if str(n) in table["by_objects"] else "-" for n in counts]
        lines.append(f"| `{name}` | {table['all']['scenes']} | {_cell(table['all'])} | {_cell(table['fresh'])} | "
                     f"{_cell(table['played'])} | " + " | ".join(cells) + " |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, nargs="+", required=True,
                        help="data-engine directories made with --rollout-grasps and --posterior-pick top")
    parser.add_argument("--what", required=True, help="whose MAP on which data, printed above the table")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    try:
        posterior_index = proposal_indices(args.data, ["posterior"])[:, 0]
        tables = {str(d): map_outcomes(load_scenes([d], KEYS), posterior_index[i:i + 1])
                  for i, d in enumerate(args.data)}
    except (FileNotFoundError, KeyError, ValueError) as err:
        parser.error(f"{err} (a data set made with --rollout-grasps and the posterior proposal?)")
    save_json(args.out, {"date": datetime.date.today().isoformat(), "machine": machine_description(),
                         "what": args.what, "data": tables})
    for name, table in tables.items():
        cells = ", ".join(f"{n} objects: fresh {_pct(v['fresh'])}, played {_pct(v['played'])}"
                          for n, v in table["by_objects"].items())
        print(f"{name}: MAP {_pct(table['all'])} (fresh {_pct(table['fresh'])}, played {_pct(table['played'])}); "
              f"{cells}")
    print("\n".join(render(json.loads(args.out.read_text()))))
    print(f"wrote {args.out}")
    return 0


def _pct(rate: dict) -> str:
    return f"{100 * rate['success_rate']:.1f} % of {rate['scenes']}" if rate["scenes"] else "none"


if __name__ == "__main__":
    sys.exit(main())
