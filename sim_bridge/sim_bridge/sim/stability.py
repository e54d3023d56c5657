"""How stable is the executed grasp? The MAP re-planned on the same scene under millimetre quantisation of the depth
(what a 16UC1 camera delivers) and under a fresh draw of the depth noise.

``python -m sim_bridge.sim.stability --scenes 40 --seed 3000 [--weights DIR] [--method full_robust] --out runs/stability.json``

Per packed test scene (the benchmark's camera and noise): frame A (noisy depth), frame Q = A rounded to whole
millimetres, frame B = a second noisy frame of the same scene; the grasp the method executes on each (``full``: the
MAP; ``full_robust``: the robust decision among the same posterior's candidates, bayesgrasp_core.decision; any
benchmark method), all three executed with the dynamic trial from the same snapshot. Reported: the MAP's displacement (position, m;
yaw modulo pi, rad) from A to Q and from A to B, the share of scenes where it moves more than 1 cm, and how often
the outcome (success or not) agrees between A and Q, and A and B; with the success rate of each.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import sys
from pathlib import Path

import numpy as np

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.metrics import wilson_interval
from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels
from sim_bridge.sim.geometry import camera_pose_on_sphere
from sim_bridge.sim.gripper import FrankaHand
from sim_bridge.sim.harness import HarnessConfig
from sim_bridge.sim.methods import UPPER_BOUNDS, METHODS, make_policy
from sim_bridge.sim.policies import Grasp, Observation
from sim_bridge.sim.world import SimWorld

__all__ = ["measure_scene", "summarize", "merge_row", "main"]

MOVED_M = 0.01
"""A MAP that moves more than this counts as moved."""


def measure_scene(world: SimWorld, models: GraspModels, cfg: HarnessConfig, scene_seed: int,
                  method: str = "full") -> dict | None:
    """The method's three grasps of one scene and their outcomes (None when a frame shows no object)."""
    world.new_scene(cfg.scene, seed=scene_seed)
    T_WC = camera_pose_on_sphere(world.workspace, cfg.camera_radius_m, cfg.camera_polar_rad, cfg.camera_azimuth_rad)
    a = world.render_depth(cfg.camera, T_WC, cfg.noise)
    b = world.render_depth(cfg.camera, T_WC, cfg.noise)
    frames = {"A": a.depth_m, "Q": np.round(a.depth_m * 1000.0) / 1000.0, "B": b.depth_m}
    grasps: dict[str, Grasp | None] = {}
    for k, depth in frames.items():
        policy = make_policy(method, models, seed=scene_seed)  # the same seed on every frame: only the frame differs
        grasps[k] = policy(Observation(depth, a.K, T_WC, world.workspace))
    if any(g is None for g in grasps.values()):
        return None
    hand = FrankaHand(world, cfg.gripper)
    hand.park()
    state = world.save_state()
    outcomes = {}
    for k, g in grasps.items():
        world.restore_state(state)
        outcomes[k] = hand.execute(g.x_S, g.yaw_rad).success
    hand.close()

    def yaw_gap(g1: Grasp, g2: Grasp) -> float:
        d = (g1.yaw_rad - g2.yaw_rad) % math.pi
        return float(min(d, math.pi - d))

    return {"scene_seed": scene_seed, "success": outcomes,
            "moved_m": {k: float(np.linalg.norm(grasps[k].x_S - grasps["A"].x_S)) for k in ("Q", "B")},
            "yaw_rad": {k: yaw_gap(grasps[k], grasps["A"]) for k in ("Q", "B")}}


def summarize(records: list[dict]) -> dict:
    """Displacements, moved shares, outcome agreement and success rates over the scenes."""
    n = len(records)
    out: dict = {"scenes": n}
    for k, name in (("Q", "quantised_1mm"), ("B", "fresh_noise")):
        moved = np.array([r["moved_m"][k] for r in records])
        agree = sum(r["success"][k] == r["success"]["A"] for r in records)
        out[name] = {"median_moved_m": float(np.median(moved)), "moved_over_1cm": float(np.mean(moved > MOVED_M)),
                     "median_yaw_rad": float(np.median([r["yaw_rad"][k] for r in records])),
                     "outcome_agreement": agree / n, "outcome_flips": n - agree,
                     "success_rate": float(np.mean([r["success"][k] for r in records]))}
    wins = sum(r["success"]["A"] for r in records)
    out["success_rate_A"] = wins / n
    out["success_rate_A_ci95"] = list(wilson_interval(wins, n))
    return out


def merge_row(table: Path, label: str, summary: dict) -> None:
    """Put one run's summary into the before/after table (a JSON of rows by label), with the machine it ran on (the
    table's ``machine`` is that of the rows without their own: those recorded before rows carried it)."""
    data = json.loads(table.read_text()) if table.exists() else {"rows": {}}
    data.setdefault("machine", machine_description())
    data["rows"][label] = {**summary, "machine": machine_description()}
    table.parent.mkdir(parents=True, exist_ok=True)
    table.write_text(json.dumps(data, indent=2))


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=40)
    parser.add_argument("--seed", type=int, default=3000, help="first scene seed (development range)")
    parser.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS_DIR)
    parser.add_argument("--method", default="full", choices=[m for m in METHODS if m not in UPPER_BOUNDS],
                        help="whose executed grasp is measured (full: the MAP; full_robust: the robust decision)")
    parser.add_argument("--out", type=Path, default=Path("runs/stability.json"))
    parser.add_argument("--table", type=Path, default=None,
                        help="also merge the summary into this table as row --label (docs/benchmarks/stability.json)")
    parser.add_argument("--label", default=None, help="row name in --table (default: the method)")
    args = parser.parse_args(argv)
    from tqdm.auto import tqdm

    models = GraspModels.load(args.weights)
    cfg = HarnessConfig()
    world = SimWorld(seed=args.seed)
    try:
        records = [r for s in tqdm(range(args.seed, args.seed + args.scenes), desc="scenes")
                   if (r := measure_scene(world, models, cfg, s, args.method)) is not None]
    finally:
        world.close()
    summary = summarize(records)
    summary.update(date=datetime.date.today().isoformat(), weights=str(args.weights), first_seed=args.seed,
                   method=args.method)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"summary": summary, "records": records}, indent=2))
    if args.table is not None:
        merge_row(args.table, args.label or args.method, summary)
    for name in ("quantised_1mm", "fresh_noise"):
        s = summary[name]
        print(f"{name}: MAP moved median {1000 * s['median_moved_m']:.1f} mm, > 1 cm in {100 * s['moved_over_1cm']:.0f} % "
              f"of {summary['scenes']} scenes; outcome flips {s['outcome_flips']} ({100 * (1 - s['outcome_agreement']):.0f} %)")
    print(f"first-grasp success on frame A: {100 * summary['success_rate_A']:.1f} %; written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
