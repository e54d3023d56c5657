r"""How much the approach-aware ranking gains, and at which weight: the first grasp of each lambda (issue 11).

``python -m sim_bridge.sim.approach_ranking --rounds 400 --seed 30000 --weights 10 100 1000``

On the same packed test scenes (development seeds, the benchmark's camera, noise and objects, one grasp per scene)
it executes free-hand

* the paper's ``full`` (the MAP, ranking by log posterior: :mod:`sim_bridge.sim.methods`), and
* for each lambda, the first of the ranked candidates (the MAP and the gHMC samples by
  :math:`s(h) = \log \hat p(h) - \lambda \max_{V(h)} p(o{=}1)`, :mod:`bayesgrasp_core.plan_types`): the
  ``full_occupancy`` method at that weight, and for each ``--map-only-weights`` lambda the same without posterior
  sampling (what a ``map_only`` request answers: the MAP and the prior samples ranked), and for each
  ``--sample-counts`` N the occupancy ranking (``OCCUPANCY_RANKING_WEIGHT``) with N posterior samples (a request's
  ``num_samples``; the default is 320): how few samples keep the gain,

and reports the first-grasp success with 95 % Wilson intervals, the outcomes (the failures by cause) and, paired on
the scenes, the scenes only one of the two succeeds on with the exact two-sided sign test's p-value; for ``full``'s
first grasps that collided on the approach, what the hand met (:mod:`sim_bridge.sim.approach_contacts`).
``PlanConfig.approach_weight`` (what infer_node serves) is chosen on these development seeds from this table and
from clutter removal (:mod:`sim_bridge.sim.paired_rounds`: a first grasp is not a round); the committed report
checks it on its own range.

Resumable: each run keeps its rounds under ``--runs`` (``full/``, ``lambda_<weight>/``) and resumes them; a
directory made with other settings is refused. Writes ``--out`` (JSON, with the date and the machine).
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.metrics import wilson_interval
from bayesgrasp_core.plan_types import APPROACH_WEIGHT, OCCUPANCY_RANKING_WEIGHT
from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels, PlanConfig
from sim_bridge.sim.run_records import check_run_config, run_record, weights_record
from sim_bridge.sim.gripper import GraspOutcome
from sim_bridge.sim.approach_contacts import contact_census
from sim_bridge.sim.harness import HarnessConfig, read_jsonl, run_benchmark
from sim_bridge.sim.methods import PosteriorPolicy, make_policy
from sim_bridge.sim.policies import Policy
from sim_bridge.sim.world import SceneConfig

__all__ = ["sign_test_p", "first_grasps", "outcomes", "paired", "main"]

DEFAULT_WEIGHTS = (10.0, 100.0, 1000.0)
SUCCESS = GraspOutcome.SUCCESS.value


def sign_test_p(only_a: int, only_b: int) -> float:
    """Exact two-sided sign test on the discordant pairs: P(a split at least this uneven | no difference)."""
    n, k = only_a + only_b, min(only_a, only_b)
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0 ** n
    return min(1.0, 2.0 * tail)


NO_GRASP = "no grasp"


def first_grasps(directory: Path) -> dict[int, dict | None]:
    """scene seed -> the first attempt (x_S, yaw_rad, outcome; None when there was none), from a run's rounds.jsonl."""
    return {int(r["seed"]): (r["attempts"][0] if r["attempts"] else None)
            for r in read_jsonl(directory / "rounds.jsonl")}


def outcomes(first: dict[int, dict | None]) -> dict[int, str]:
    """scene seed -> the first grasp's outcome (``NO_GRASP`` when there was none)."""
    return {seed: a["outcome"] if a is not None else NO_GRASP for seed, a in first.items()}


def paired(base: dict[int, str], other: dict[int, str]) -> dict:
    """Success of other (outcomes by scene seed) on the scenes both ran, its outcomes, the discordant scenes
    against base and the sign test."""
    seeds = sorted(set(base) & set(other))
    ok_base = {s: base[s] == SUCCESS for s in seeds}
    ok_other = {s: other[s] == SUCCESS for s in seeds}
    wins = sum(ok_other.values())
    only_other = sum(ok_other[s] and not ok_base[s] for s in seeds)
    only_base = sum(ok_base[s] and not ok_other[s] for s in seeds)
    return {"scenes": len(seeds), "success_rate": wins / len(seeds) if seeds else 0.0,
            "ci95": list(wilson_interval(wins, len(seeds))), "outcomes": dict(Counter(other[s] for s in seeds)),
            "only_this_succeeds": only_other, "only_full_succeeds": only_base,
            "sign_test_p": sign_test_p(only_other, only_base)}


def _run(name: str, policy_factory: Callable[[], Policy], cfg: HarnessConfig, rounds: int, runs: Path,
         settings: dict) -> dict[int, dict | None]:
    """One run's first grasps (resumed under runs/name, refused when made with other settings)."""
    directory = runs / name
    check_run_config(directory, {"harness": run_record(cfg), **settings})
    run_benchmark(policy_factory, cfg, rounds, directory, show_progress=True, resume=True)
    return first_grasps(directory)


def _variant(extra: dict) -> dict:
    """What sets a ranked run apart from the default request: map_only, or its posterior sample count."""
    if "num_samples" in extra:
        return {"num_samples": extra["num_samples"], "posterior_chains": extra["posterior_chains"]}
    return {"map_only": True} if extra else {}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=400, help="packed scenes, one grasp each")
    parser.add_argument("--seed", type=int, default=30000, help="scene r uses seed + r (development seeds)")
    parser.add_argument("--weights", type=float, nargs="+", default=list(DEFAULT_WEIGHTS), help="lambdas to measure")
    parser.add_argument("--map-only-weights", type=float, nargs="*", default=[100.0],
                        help="lambdas to measure without posterior sampling (a map_only request: the MAP and the "
                             "prior samples are the candidates)")
    parser.add_argument("--sample-counts", type=int, nargs="*", default=[],
                        help="posterior sample counts (a request's num_samples) to measure the served ranking at, "
                             "lambda = the serving weight: how few samples keep its gain")
    parser.add_argument("--model", type=Path, default=DEFAULT_WEIGHTS_DIR, help="the weights directory")
    parser.add_argument("--runs", type=Path, default=Path("runs/approach_ranking"))
    parser.add_argument("--out", type=Path, default=Path("docs/benchmarks/approach_ranking.json"))
    args = parser.parse_args(argv)
    if args.rounds < 1 or any(not (math.isfinite(w) and w > 0) for w in [*args.weights, *args.map_only_weights]):
        parser.error("--rounds must be >= 1 and every --weights value finite and > 0")
    if any(n < 1 for n in args.sample_counts):
        parser.error("every --sample-counts value must be >= 1")
    models = GraspModels.load(args.model)
    cfg = HarnessConfig(scene=SceneConfig(object_set="test"), seed=args.seed, max_attempts_per_round=1)
    weights = weights_record("full", models)
    first_full = _run("full", lambda: make_policy("full", models, cfg.seed), cfg, args.rounds, args.runs,
                      {"method": "full", **weights})
    full = outcomes(first_full)
    rows = {"full": paired(full, full)}
    collided = [(seed, np.array(a["x_S"]), float(a["yaw_rad"])) for seed, a in first_full.items()
                if a is not None and a["outcome"] == GraspOutcome.COLLISION_APPROACH.value]
    rows["full"]["approach_contacts"] = contact_census(cfg, collided)
    ranked = [(f"lambda_{w:g}", PlanConfig(seed=cfg.seed, approach_weight=w), {}) for w in args.weights] + \
        [(f"map_only_lambda_{w:g}", PlanConfig(seed=cfg.seed, approach_weight=w, posterior_chains=0),
          {"posterior_chains": 0}) for w in args.map_only_weights]
    for n in args.sample_counts:
        plan_cfg = PlanConfig(seed=cfg.seed, approach_weight=OCCUPANCY_RANKING_WEIGHT)
        plan_cfg.set_num_samples(n)
        ranked.append((f"samples_{n}_lambda_{OCCUPANCY_RANKING_WEIGHT:g}", plan_cfg,
                       {"num_samples": n, "posterior_chains": plan_cfg.posterior_chains}))
    for name, plan_cfg, extra in ranked:
        first = _run(name, lambda c=plan_cfg: PosteriorPolicy(models, c, pick="ranked"), cfg, args.rounds,
                     args.runs, {"method": "full_occupancy", "approach_weight": plan_cfg.approach_weight, **extra,
                                 **weights})
        rows[name] = {"approach_weight": plan_cfg.approach_weight, **_variant(extra), **paired(full, outcomes(first))}
    payload = {"date": datetime.date.today().isoformat(), "machine": machine_description(),
               "scene_seeds": [args.seed, args.seed + args.rounds - 1], "scene_type": "packed", "objects": "test",
               "weights_dir": str(args.model), "serving_approach_weight": APPROACH_WEIGHT, "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(payload, indent=2))
    for name, r in rows.items():
        print(f"{name:>14}: first grasp {100 * r['success_rate']:.1f} % [{100 * r['ci95'][0]:.1f}, "
              f"{100 * r['ci95'][1]:.1f}]  only it / only full: {r['only_this_succeeds']} / "
              f"{r['only_full_succeeds']}  p = {r['sign_test_p']:.2g}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
