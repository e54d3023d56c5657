r"""Two methods' clutter-removal runs on the same scenes, compared round by round (issue 11: choosing what is served).

``python -m sim_bridge.sim.paired_rounds --a full runs/dev_a/packed/full runs/dev_c/packed/full
--b full_occupancy runs/dev_a/packed/full_occupancy runs/dev_c/packed/full_occupancy --out docs/benchmarks/X.json``

Each side is one or more run directories of one method (a run's ``rounds.jsonl`` and ``run_config.json``, e.g. two
seed ranges run apart); they are joined on the scene seed. On the scenes both sides ran, per side: success per grasp
and percent cleared with 95 % Wilson intervals (:func:`sim_bridge.sim.harness.summarize`). Paired, per scene: the
objects each side cleared, the rounds one side cleared more of, and the exact two-sided sign test on those rounds
(:func:`sim_bridge.sim.approach_ranking.sign_test_p`); the mean per-round difference of cleared objects. Grasps per
round differ between methods, so success per grasp is not paired, only reported.

Refused: a directory that is not a run, runs of one side made with other weights or another method, and two sides
whose scenes differ (the harness records less the seed and the extra cameras: camera, noise, objects, scene type).
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from dataclasses import dataclass
from pathlib import Path

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.train.common import save_json
from sim_bridge.sim.approach_ranking import sign_test_p
from sim_bridge.sim.harness import RoundLog, read_jsonl, summarize

__all__ = ["Side", "load_side", "compare", "main"]

SUMMARY_KEYS = ("rounds", "grasps", "success_rate", "success_rate_ci95", "percent_cleared", "percent_cleared_ci95",
                "outcomes")
"""The figures of each side's summary the comparison keeps."""


@dataclass(frozen=True)
class Side:
    """One method's rounds by scene seed, with what made them (method, weights, scenes)."""

    label: str
    rounds: dict[int, dict]
    method: str
    weights: str | None
    scenes: dict
    dirs: list[str]


NOT_OF_THE_SCENES = ("seed", "extra_view_azimuths_rad")
"""Harness record entries two sides may differ in: the seed (joined on per round) and the extra cameras, which
observe the same scenes (a run with a second camera paired with its one-camera run)."""


def _scenes(harness: dict) -> dict:
    """The harness record less NOT_OF_THE_SCENES: what two runs must share to be of the same scenes."""
    return {k: v for k, v in harness.items() if k not in NOT_OF_THE_SCENES}


def load_side(label: str, dirs: list[Path]) -> Side:
    """A side from its run directories. ValueError when they disagree on method, weights or scenes, or when two
    of them ran the same seed."""
    rounds: dict[int, dict] = {}
    first: dict | None = None
    for directory in dirs:
        config_path, rounds_path = directory / "run_config.json", directory / "rounds.jsonl"
        if not (config_path.is_file() and rounds_path.is_file()):
            raise ValueError(f"{directory} is not a benchmark run (run_config.json and rounds.jsonl)")
        config = json.loads(config_path.read_text())
        if first is None:
            first = config
        for key, what in (("method", "method"), ("weights_fingerprint", "weights")):
            if config.get(key) != first.get(key):
                raise ValueError(f"{label}: {directory} has another {what} ({config.get(key)}) than {dirs[0]} "
                                 f"({first.get(key)})")
        if _scenes(config["harness"]) != _scenes(first["harness"]):
            raise ValueError(f"{label}: {directory} ran other scenes than {dirs[0]}")
        for r in read_jsonl(rounds_path):
            seed = int(r["seed"])
            if seed in rounds:
                raise ValueError(f"{label}: scene seed {seed} is in two of its directories")
            rounds[seed] = r
    assert first is not None, "argparse gives every side a directory"
    return Side(label, rounds, first.get("method", "?"), first.get("weights_fingerprint"),
                _scenes(first["harness"]), [str(d) for d in dirs])


def _summary(side: Side, seeds: list[int]) -> dict:
    logs = [RoundLog(**side.rounds[s]) for s in seeds]
    return {k: summarize(logs)[k] for k in SUMMARY_KEYS}


def compare(a: Side, b: Side) -> dict:
    """Both sides on the scenes both ran: their summaries and the paired per-round comparison of cleared objects.
    ValueError when the sides ran other scenes or share none."""
    if a.scenes != b.scenes:
        raise ValueError(f"{a.label} and {b.label} ran other scenes (their harness records differ)")
    seeds = sorted(set(a.rounds) & set(b.rounds))
    if not seeds:
        raise ValueError(f"{a.label} and {b.label} share no scene seed")
    diff = [a.rounds[s]["objects_cleared"] - b.rounds[s]["objects_cleared"] for s in seeds]
    a_more, b_more = sum(d > 0 for d in diff), sum(d < 0 for d in diff)
    return {
        "scene_seeds": [seeds[0], seeds[-1]], "scenes": len(seeds),
        "scene_type": a.scenes.get("scene", {}).get("scene_type", "packed"),
        "sides": {side.label: {"method": side.method, "weights_fingerprint": side.weights, "dirs": side.dirs,
                               **_summary(side, seeds)} for side in (a, b)},
        "paired": {"a": a.label, "b": b.label, "rounds_a_cleared_more": a_more, "rounds_b_cleared_more": b_more,
                   "rounds_level": len(seeds) - a_more - b_more, "sign_test_p": sign_test_p(a_more, b_more),
                   "mean_cleared_difference_a_minus_b": sum(diff) / len(diff)},
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--a", nargs="+", required=True, metavar=("LABEL", "DIR"), help="a label and its run dirs")
    parser.add_argument("--b", nargs="+", required=True, metavar=("LABEL", "DIR"), help="a label and its run dirs")
    parser.add_argument("--out", type=Path, required=True, help="the JSON to write")
    args = parser.parse_args(argv)
    try:
        for name in ("a", "b"):
            if len(getattr(args, name)) < 2:
                raise ValueError(f"--{name} needs a label and at least one run directory")
        a, b = (load_side(v[0], [Path(d) for d in v[1:]]) for v in (args.a, args.b))
        result = compare(a, b)
    except (ValueError, KeyError, json.JSONDecodeError) as err:
        parser.error(str(err))
    save_json(args.out, {"date": datetime.date.today().isoformat(), "machine": machine_description(), **result})
    for label, s in result["sides"].items():
        print(f"{label}: {100 * s['success_rate']:.1f} % success of {s['grasps']} grasps, "
              f"{s['percent_cleared']:.1f} % cleared over {s['rounds']} rounds")
    p = result["paired"]
    print(f"{p['a']} cleared more in {p['rounds_a_cleared_more']} rounds, {p['b']} in {p['rounds_b_cleared_more']} "
          f"(sign test p {p['sign_test_p']:.3g}); mean difference {p['mean_cleared_difference_a_minus_b']:+.2f} "
          f"objects per round; wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
