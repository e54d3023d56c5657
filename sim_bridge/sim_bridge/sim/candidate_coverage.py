"""Does the posterior hold a good grasp, and does its ranking find it? Every candidate of a scene executed (issue 11).

``python -m sim_bridge.sim.candidate_coverage --scenes 100 --seed 3000 --out docs/benchmarks/candidate_coverage.json``

Per packed test scene (the benchmark's camera, noise and objects; development seeds): one plan of the full method
with posterior samples, the MAP and the ranked unique candidates (``bayesgrasp_core.candidates.ranked_rows`` with the
paper's ranking, ``approach_weight = 0``), each executed free-hand from the same snapshot of the scene
(:func:`sim_bridge.sim.planner_confusion.measure_scene` without the arm planner). Per candidate: the simulator's
verdict, its log posterior, the observed-cloud approach check and the swept volume's occupancy
(:mod:`bayesgrasp_core.approach_occupancy`).

Reported:

* **coverage**: the share of scenes where at least one of the first k ranked candidates succeeds (k = 1, 5, 10,
  all): what a perfect choice among the posterior's own candidates would reach;
* **choices**: the first-grasp success of the MAP, of the best-ranked candidate, of the first candidate whose
  approach is free in the observed cloud, of the first whose swept-volume occupancy is at most each threshold, and
  of the candidate of highest log posterior minus lambda x occupancy (the MAP wins ties: it comes first);
* **predictors**: for the candidates' collisions on the approach, P(collision | flagged) and P(collision | not
  flagged) for the cloud check and each occupancy threshold, and the AUC of the log posterior for success.

Resumable: one JSON line per scene in ``--runs``; the summary is rebuilt from the lines of the requested seeds.
``--split SEED`` adds the summaries of the seeds below SEED and from SEED on (``slices``): a choice made on the
first slice is checked on the second (``full_occupancy``'s weight: 3000-3059 / 3060-3099).
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.metrics import wilson_interval
from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels
from sim_bridge.sim.harness import HarnessConfig
from sim_bridge.sim.planner_confusion import measure_scene
from sim_bridge.sim.world import SimWorld

__all__ = ["summarize", "main"]

COVERAGE_K = (1, 5, 10)
OCCUPANCY_THRESHOLDS = (0.01, 0.02, 0.05, 0.1)
OCCUPANCY_WEIGHTS = (1.0, 3.0, 10.0)
"""lambda of the penalised choice argmax_k (log p^(h_k) - lambda * occupancy_k), nats per unit of probability."""


def _rate(wins: int, n: int) -> dict:
    return {"success_rate": wins / n if n else 0.0, "ci95": list(wilson_interval(wins, n)), "scenes": n}


def _success(candidate: dict) -> bool:
    return candidate["sim"] == "success"


def _first(cands: list[dict], ok: Callable[[dict], bool]) -> dict:
    """The first candidate passing ok, else the first."""
    return next((c for c in cands if ok(c)), cands[0])


def _auc(scores: np.ndarray, positive: np.ndarray) -> float | None:
    """ROC AUC of scores for the positives (ties count one half); None without both classes."""
    pos, neg = scores[positive], scores[~positive]
    if len(pos) == 0 or len(neg) == 0:
        return None
    greater = (pos[:, None] > neg[None, :]).sum() + 0.5 * (pos[:, None] == neg[None, :]).sum()
    return float(greater / (len(pos) * len(neg)))


def _flag_stats(flag: np.ndarray, collided: np.ndarray) -> dict:
    return {"flagged_fraction": float(flag.mean()),
            "p_collision_if_flagged": float(collided[flag].mean()) if flag.any() else None,
            "p_collision_if_not": float(collided[~flag].mean()) if (~flag).any() else None}


def summarize(scenes: list[dict]) -> dict:
    """Coverage, choices and predictors (see the module docstring) of measured scenes."""
    n = len(scenes)
    ranked = [s["candidates"] if s["candidates"] else [s["map"]] for s in scenes]
    coverage = {f"top_{k}": _rate(sum(any(_success(c) for c in r[:k]) for r in ranked), n) for k in COVERAGE_K}
    coverage["all"] = _rate(sum(any(_success(c) for c in [s["map"], *r]) for s, r in zip(scenes, ranked)), n)
    choices = {"map": _rate(sum(_success(s["map"]) for s in scenes), n),
               "best_ranked": _rate(sum(_success(r[0]) for r in ranked), n),
               "first_cloud_free": _rate(sum(_success(_first([s["map"], *r], lambda c: not c["cloud_blocked"]))
                                             for s, r in zip(scenes, ranked)), n)}
    for t in OCCUPANCY_THRESHOLDS:
        choices[f"first_occupancy_at_most_{t}"] = _rate(
            sum(_success(_first([s["map"], *r], lambda c, t=t: c["occupancy"] <= t))
                for s, r in zip(scenes, ranked)), n)
    for lam in OCCUPANCY_WEIGHTS:
        choices[f"best_log_posterior_minus_{lam:g}_occupancy"] = _rate(
            sum(_success(max([s["map"], *r], key=lambda c, lam=lam: c["log_posterior"] - lam * c["occupancy"]))
                for s, r in zip(scenes, ranked)), n)
    cands = [c for s in scenes for c in s["candidates"]]
    collided = np.array([c["sim"] == "collision" for c in cands], dtype=bool)
    occupancy = np.array([c["occupancy"] for c in cands])
    predictors = {"candidates": len(cands),
                  "collision_fraction": float(collided.mean()) if cands else None,
                  "cloud_check": _flag_stats(np.array([c["cloud_blocked"] for c in cands], dtype=bool), collided)}
    for t in OCCUPANCY_THRESHOLDS:
        predictors[f"occupancy_above_{t}"] = _flag_stats(occupancy > t, collided)
    predictors["log_posterior_auc_for_success"] = _auc(np.array([c["log_posterior"] for c in cands]),
                                                       np.array([_success(c) for c in cands], dtype=bool))
    predictors["occupancy_auc_for_collision"] = _auc(occupancy, collided)
    return {"scenes": n, "coverage": coverage, "choices": choices, "predictors": predictors}


def _measured(path: Path) -> dict[int, dict]:
    if not path.exists():
        return {}
    return {r["scene_seed"]: r for r in (json.loads(line) for line in path.read_text().splitlines() if line.strip())}


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=3000, help="first scene seed (development range)")
    parser.add_argument("--candidates", type=int, default=20, help="ranked candidates per scene (the cell's request)")
    parser.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS_DIR)
    parser.add_argument("--runs", type=Path, default=Path("runs/candidate_coverage/scenes.jsonl"))
    parser.add_argument("--out", type=Path, default=Path("docs/benchmarks/candidate_coverage.json"))
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1, as the benchmark's workers)")
    parser.add_argument("--split", type=int, default=None,
                        help="also summarise the seeds below and from this one apart (choose on one, check on the other)")
    args = parser.parse_args(argv)
    if args.scenes < 1 or args.candidates < 1 or args.threads < 1:
        parser.error("--scenes, --candidates and --threads must be >= 1")
    import torch
    from tqdm.auto import tqdm

    torch.set_num_threads(args.threads)

    seeds = range(args.seed, args.seed + args.scenes)
    done = _measured(args.runs)
    todo = [s for s in seeds if s not in done]
    if todo:
        models, cfg = GraspModels.load(args.weights), HarnessConfig()
        world = SimWorld(seed=args.seed)
        args.runs.parent.mkdir(parents=True, exist_ok=True)
        try:
            for seed in tqdm(todo, desc="scenes"):
                record = measure_scene(world, models, cfg, None, seed, args.candidates)
                with args.runs.open("a") as f:  # a scene the camera sees empty is recorded as such
                    f.write(json.dumps(record if record is not None else {"scene_seed": seed, "empty": True}) + "\n")
        finally:
            world.close()
        done = _measured(args.runs)
    scenes = [done[s] for s in seeds if s in done and not done[s].get("empty")]
    summary = summarize(scenes)
    if args.split is not None:
        parts = {f"{seeds[0]}-{args.split - 1}": [r for r in scenes if r["scene_seed"] < args.split],
                 f"{args.split}-{seeds[-1]}": [r for r in scenes if r["scene_seed"] >= args.split]}
        summary["slices"] = {name: summarize(part) for name, part in parts.items() if part}
    summary.update(date=datetime.date.today().isoformat(), machine=machine_description(), weights=str(args.weights),
                   scene_seeds=[seeds[0], seeds[-1]], candidates_per_scene=args.candidates)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"summary": summary, "scenes": scenes}, indent=1))
    for name, r in {**summary["coverage"], **summary["choices"]}.items():
        print(f"{name:32s} {100 * r['success_rate']:5.1f} % [{100 * r['ci95'][0]:.1f}, {100 * r['ci95'][1]:.1f}]")
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
