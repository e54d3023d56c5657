"""How well the fast labels agree with the full dynamic trial, how repeatable the dynamic trial is, and which
cut-offs to choose: ``python -m sim_bridge.sim.label_agreement --trials 2400 --out docs/benchmarks/label_agreement.json``.

On training scenes (seeds from ``--seed``) with the data engine's proposal mix, every trial h is run from the same
snapshot as

* ``dynamic``: the full dynamic trial (:meth:`FrankaHand.execute`, the reference), and again (``dynamic_again``: the
  label's repeatability, a flip = another outcome from the same snapshot);
* ``fast``: :meth:`FastTrial.run` with the shipped cut-offs (the headline agreement and confusion matrix);
* the raw material to choose cut-offs offline: the three distances (:meth:`FastTrial.measure`), the fast dynamic
  part from the grasp pose where the closing volume holds an object, and the early-stopping dynamic trial where a
  distance is near contact. :func:`decide` replays the fast labeller's rule on them for any cut-offs, and the
  report sweeps ``contact_m`` x ``free_m`` (agreement, and the share of trials sent to the costly full trial).

Scenes fan out over the data engine's engines (:mod:`sim_bridge.sim.engines`).
"""

from __future__ import annotations

import argparse
import datetime
import itertools
import json
import math
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from bayesgrasp_core.benchmarks.machine import machine_description
from sim_bridge.sim.datagen import DataConfig, parse_mix
from sim_bridge.sim.engines import ENGINES, fan_out
from sim_bridge.sim.fastlabel import FastLabelConfig, FastTrial
from sim_bridge.sim.gripper import FrankaHand, GraspOutcome
from sim_bridge.sim.proposals import POSTERIOR_PICKS, PROPOSALS, draw_grasps
from sim_bridge.sim.world import SimWorld

__all__ = ["measure_scene", "decide", "summarize", "main"]

OUTCOMES = [o.value for o in GraspOutcome]
NEAR_CONTACT_M = (-0.002, 0.004)
"""Trials with a distance in this range also get the early-stopping dynamic trial (the band's label) recorded."""
PROBE_RECORD_M = 0.006
"""Trials whose closing volume is within this of an object get the fast dynamic part recorded."""


def measure_scene(cfg: DataConfig, scene_seed: int, trials: int) -> list[dict]:
    """Every measurement of the module docstring for `trials` proposals in one scene; one record per trial."""
    from sim_bridge.sim.datagen import _observe  # the engine's own observation of a scene

    rng = np.random.default_rng(scene_seed)
    world = SimWorld(seed=cfg.seed)
    records = []
    try:
        world.new_scene(cfg.scene, seed=scene_seed)
        world.settle(cfg.settle_extra_s, cfg.settle_max_speed_m_s)
        world.remove_outside_workspace()
        frame = _observe(world, cfg, rng)[0]
        h, proposal = draw_grasps(world, frame, trials, cfg.proposals, rng)
        hand = FrankaHand(world, cfg.gripper)
        fast = FastTrial(world, hand, cfg.fast_label)
        hand.park()
        state = world.save_state()
        for i in range(trials):
            x, yaw = h[i, :3], float(h[i, 3])
            rec: dict = {"scene_seed": scene_seed, "proposal": PROPOSALS[proposal[i]]}
            for key in ("dynamic", "dynamic_again"):
                world.restore_state(state)
                t0 = time.perf_counter()
                rec[key] = hand.execute(x, yaw).outcome.value
                rec[f"{key}_s"] = time.perf_counter() - t0
            world.restore_state(state)
            t0 = time.perf_counter()
            labelled = fast.run(x, yaw)
            rec.update(fast=labelled.result.outcome.value, fast_path=labelled.path.value, fast_s=time.perf_counter() - t0)
            world.restore_state(state)
            rec["d_pre"], rec["d_app"], rec["d_empty"] = fast.measure(x, yaw)
            if rec["d_empty"] <= PROBE_RECORD_M:
                world.restore_state(state)
                rec["close_lift"] = fast.close_and_lift_at(x, yaw).outcome.value
            if NEAR_CONTACT_M[0] < min(rec["d_pre"], rec["d_app"]) <= NEAR_CONTACT_M[1]:
                world.restore_state(state)
                rec["early_trial"] = hand.execute(x, yaw, cfg.fast_label.early).outcome.value
            records.append(rec)
        fast.close()
        hand.close()
    finally:
        world.close()
    return records


def decide(rec: dict, cfg: FastLabelConfig) -> str | None:
    """The fast labeller's outcome for a record under other cut-offs (None where the record lacks what it needs)."""
    if rec["d_pre"] <= cfg.pregrasp_contact_m:
        return GraspOutcome.COLLISION_PREGRASP.value
    if rec["d_app"] <= cfg.contact_m:
        return GraspOutcome.COLLISION_APPROACH.value
    if min(rec["d_pre"], rec["d_app"]) <= cfg.free_m:
        return rec.get("early_trial")
    if rec["d_empty"] > cfg.empty_margin_m:
        return GraspOutcome.MISSED.value
    return rec.get("close_lift")


def _confusion(records: list[dict], key: str) -> dict:
    matrix = {a: {b: 0 for b in OUTCOMES} for a in OUTCOMES}
    for r in records:
        matrix[r["dynamic"]][r[key]] += 1
    return matrix


def summarize(records: list[dict], cfg: FastLabelConfig) -> dict:
    """Agreement, confusion matrix, per-class and per-path figures, flip rate, cut-off sweep, timings."""
    n = len(records)
    agree = [r["fast"] == r["dynamic"] for r in records]
    success_agree = [(r["fast"] == "success") == (r["dynamic"] == "success") for r in records]
    per_class = {o: {"trials": sum(r["dynamic"] == o for r in records),
                     "agreement": float(np.mean([a for a, r in zip(agree, records) if r["dynamic"] == o]))
                     if any(r["dynamic"] == o for r in records) else None} for o in OUTCOMES}
    paths = sorted({r["fast_path"] for r in records})
    per_path = {p: {"trials": sum(r["fast_path"] == p for r in records),
                    "agreement": float(np.mean([a for a, r in zip(agree, records) if r["fast_path"] == p])),
                    "mean_ms": 1000.0 * float(np.mean([r["fast_s"] for r in records if r["fast_path"] == p]))}
                for p in paths}
    sweep = []
    for pre_m, contact_m, free_m in itertools.product((0.0005, 0.001), (-0.0005, 0.0, 0.0005),
                                                      (0.0005, 0.001, 0.0015, 0.002)):
        if free_m < contact_m:
            continue
        c = replace(cfg, pregrasp_contact_m=pre_m, contact_m=contact_m, free_m=free_m)
        decided = [decide(r, c) for r in records]
        known = [(d, r) for d, r in zip(decided, records) if d is not None]
        band = sum(r["d_pre"] > pre_m and contact_m < min(r["d_pre"], r["d_app"]) <= free_m for r in records)
        sweep.append({"pregrasp_contact_m": pre_m, "contact_m": contact_m, "free_m": free_m, "decided": len(known),
                      "agreement": float(np.mean([d == r["dynamic"] for d, r in known])) if known else None,
                      "full_trial_fraction": band / n})
    flips = [r["dynamic"] != r["dynamic_again"] for r in records]
    dynamic_s = np.array([r["dynamic_s"] for r in records])
    fast_s = np.array([r["fast_s"] for r in records])
    return {
        "trials": n,
        "scenes": len({r["scene_seed"] for r in records}),
        "fast_label_agreement": float(np.mean(agree)),
        "success_label_agreement": float(np.mean(success_agree)),
        "confusion_matrix": {"rows": "dynamic trial outcome", "columns": "fast label outcome",
                             "counts": _confusion(records, "fast")},
        "per_class": per_class,
        "per_path": per_path,
        "label_flip_rate": float(np.mean(flips)),
        "label_flips": int(np.sum(flips)),
        "success_flip_rate": float(np.mean([(r["dynamic"] == "success") != (r["dynamic_again"] == "success")
                                            for r in records])),
        "dynamic_trial_mean_ms": 1000.0 * float(dynamic_s.mean()),
        "fast_label_mean_ms": 1000.0 * float(fast_s.mean()),
        "speedup": float(dynamic_s.mean() / fast_s.mean()),
        "positive_fraction": float(np.mean([r["dynamic"] == "success" for r in records])),
        "per_proposal_success": {p: float(np.mean([r["dynamic"] == "success" for r in records if r["proposal"] == p]))
                                 for p in PROPOSALS if any(r["proposal"] == p for r in records)},
        "cutoffs": asdict(cfg),
        "cutoff_sweep": sweep,
    }


def _print(summary: dict) -> None:
    print(f"{summary['trials']} trials on {summary['scenes']} scenes: fast label agrees with the dynamic trial on "
          f"{100 * summary['fast_label_agreement']:.2f} % (success/failure: {100 * summary['success_label_agreement']:.2f} %); "
          f"{summary['fast_label_mean_ms']:.1f} ms vs {summary['dynamic_trial_mean_ms']:.1f} ms per trial "
          f"({summary['speedup']:.1f}x); dynamic re-run flips {summary['label_flips']} ({100 * summary['label_flip_rate']:.2f} %)")
    counts = summary["confusion_matrix"]["counts"]
    print("dynamic \\ fast".ljust(24) + "".join(o[:12].rjust(13) for o in OUTCOMES))
    for o in OUTCOMES:
        print(o.ljust(24) + "".join(str(counts[o][p]).rjust(13) for p in OUTCOMES))
    for p, v in summary["per_path"].items():
        print(f"  path {p:<22} {v['trials']:5d} trials, agreement {100 * v['agreement']:.1f} %, {v['mean_ms']:.1f} ms")


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description="Agreement of the fast labels with the dynamic grasp trial.")
    parser.add_argument("--trials", type=int, default=2400)
    parser.add_argument("--trials-per-scene", type=int, default=48)
    parser.add_argument("--seed", type=int, default=900000, help="first scene seed (training objects)")
    parser.add_argument("--objects", default="train")
    parser.add_argument("--engine", choices=ENGINES, default="process")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("docs/benchmarks/label_agreement.json"))
    parser.add_argument("--records", type=Path, default=None, help="also write every trial's record (JSON lines)")
    parser.add_argument("--mix", default=None, help="the trials' proposal fractions as datagen's --mix (default: "
                        "the data engine's mix), e.g. posterior=1 for a model's own candidates")
    parser.add_argument("--posterior-weights", default=None, help="weights directory of the posterior proposal")
    parser.add_argument("--posterior-pick", choices=POSTERIOR_PICKS, default="random",
                        help="the posterior proposal's grasps: random among its samples and the MAP, or the top ranked")
    args = parser.parse_args(argv)
    cfg = DataConfig()
    if args.mix is not None:
        try:
            cfg = replace(cfg, proposals=parse_mix(args.mix, args.posterior_weights, args.posterior_pick))
        except ValueError as err:
            parser.error(str(err))
    cfg.scene.object_set = args.objects
    scenes = math.ceil(args.trials / args.trials_per_scene)
    tasks = [(cfg, args.seed + k, args.trials_per_scene) for k in range(scenes)]
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    records: list[dict] = []
    for batch in tqdm(fan_out(measure_scene, tasks, args.engine, args.workers), total=len(tasks), desc="scenes"):
        records.extend(batch)
    records.sort(key=lambda r: r["scene_seed"])
    summary = summarize(records, cfg.fast_label)
    summary.update(date=datetime.date.today().isoformat(), machine=machine_description(), wall_s=time.perf_counter() - t0,
                   objects=args.objects, first_scene_seed=args.seed,
                   mix=args.mix, posterior_weights=args.posterior_weights, posterior_pick=args.posterior_pick)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=2))
    if args.records is not None:
        args.records.write_text("".join(json.dumps(r) + "\n" for r in records))
    _print(summary)
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
