"""Evidence that the learned posterior works as the seed paper claims, measured in simulation on test scenes.

``python -m sim_bridge.sim.evidence [--scenes 20] [--grasps 16] [--out runs/evidence]``

On packed scenes of test objects seen from the single noisy side view, with the shipped weights:

1. **The prior concentrates on objects**: the fraction of prior position samples x ~ p(x | o=1, P) within 1 cm of
   an object surface (distance to a dense sample of the true collision surfaces), against uniform x in the box.
2. **Grasp success** of h drawn from: uniform (x in the box above the table, yaw uniform), the prior
   p(h | o, P), the posterior (gHMC), and the MAP; each grasp executed from the same settled state.
3. **Where the posterior puts its mass**: the fraction of samples whose TCP lies inside an object, and the fraction
   of executed samples that collide (with the table or objects) on the way, prior vs posterior.
4. **Orientation**: the axial concentration R2 = |mean exp(2 i theta)| of the posterior's yaw samples (theta and
   theta + pi are one grasp): on single-object scenes against cluttered ones (near the prior's ~0).

Writes ``evidence.json``, ``position_posterior_corner.png`` (the posterior's x, y, z pairwise over one scene, with
the object cloud) and ``orientation_histograms.png``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree

from bayesgrasp_core.perception import PerceptionError, depth_to_cloud_S
from bayesgrasp_core.posterior import (DEFAULT_WEIGHTS_DIR, GraspModels, GraspPosterior, PlanConfig,
                                       camera_centre_S, chain_starts)
from sim_bridge.sim.geometry import CameraIntrinsics, camera_pose_on_sphere
from sim_bridge.sim.gripper import FrankaHand, GraspOutcome
from bayesgrasp_core.metrics import wilson_interval
from sim_bridge.sim.world import NoiseConfig, SceneConfig, SimWorld

__all__ = ["EvidenceConfig", "run_evidence", "main"]

SOURCES = ("uniform", "prior", "posterior", "map")
COLLISIONS = (GraspOutcome.COLLISION_PREGRASP.value, GraspOutcome.COLLISION_APPROACH.value)


@dataclass
class EvidenceConfig:
    scenes: int = 20
    single_object_scenes: int = 10
    grasps_per_source: int = 16
    surface_samples: int = 20000
    near_surface_m: float = 0.01
    seed: int = 1000
    camera_polar_rad: float = math.pi / 3


def _axial_concentration(q: np.ndarray) -> float:
    theta = np.arctan2(q[:, 1], q[:, 0])
    return float(np.abs(np.exp(2j * theta).mean()))


def _execute(world: SimWorld, hand: FrankaHand, state: int, h: np.ndarray) -> list[str]:
    outcomes = []
    for row in h:
        world.restore_state(state)
        outcomes.append(hand.execute(row[:3], float(math.atan2(row[4], row[3]))).outcome.value)
    return outcomes


def _scene(world: SimWorld, models: GraspModels, cfg: EvidenceConfig, scene: SceneConfig, seed: int,
           execute: bool) -> dict | None:
    world.new_scene(scene, seed=seed)
    if not world.objects:
        return None
    intr = CameraIntrinsics()
    T_WC = camera_pose_on_sphere(world.workspace, 0.6, cfg.camera_polar_rad, 0.0)
    world.rng = np.random.default_rng(seed)
    frame = world.render_depth(intr, T_WC, NoiseConfig())
    mask = models.segmenter.mask(frame.depth_m)
    plan_cfg = PlanConfig(seed=seed)
    try:
        points, _ = depth_to_cloud_S(frame.depth_m, mask, frame.K, T_WC, world.workspace.T_WS, plan_cfg.cloud)
    except PerceptionError:
        return None
    post = GraspPosterior(models, points, plan_cfg, camera_centre_S(T_WC, world.workspace.T_WS))
    g = torch.Generator().manual_seed(seed)
    n = cfg.grasps_per_source
    prior = post.sample_prior(max(n, plan_cfg.prior_chains), g)
    samples, log_post, _ = post.sample_posterior(chain_starts(prior, plan_cfg.posterior_chains), g)
    h_map, _ = post.map_estimate(samples[torch.argsort(log_post, descending=True)[: plan_cfg.map_starts]])
    rng = np.random.default_rng(seed)
    lo = post.lower.numpy()
    theta_u = rng.uniform(0, 2 * math.pi, n)
    uniform = np.column_stack([rng.uniform(lo, post.upper.numpy(), size=(n, 3)), np.cos(theta_u), np.sin(theta_u)])
    picks = {"uniform": uniform, "prior": prior[:n].numpy(),
             "posterior": samples[torch.from_numpy(rng.choice(len(samples), n, replace=False))].numpy(),
             "map": h_map[None].numpy()}
    surface = cKDTree(world.sample_surface_S(cfg.surface_samples))
    near = {k: float((surface.query(v[:, :3])[0] < cfg.near_surface_m).mean()) for k, v in
            (("uniform", uniform), ("prior", prior.numpy()))}
    inside = {k: float(world.occupancy_S(v[:, :3]).mean()) for k, v in
              (("prior", prior.numpy()), ("posterior", samples.numpy()))}
    record = {"seed": seed, "objects": len(world.objects), "near_surface": near, "inside_object": inside,
              "yaw_R2": {"prior": _axial_concentration(prior.numpy()[:, 3:]),
                         "posterior": _axial_concentration(samples.numpy()[:, 3:])},
              "_samples": samples.numpy(), "_points": points}
    if execute:
        hand = FrankaHand(world)
        state = world.save_state()
        record["outcomes"] = {k: _execute(world, hand, state, v) for k, v in picks.items()}
        hand.close()
    return record


def _plots(clutter: dict, single: list[dict], cluttered: list[dict], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s, p = clutter["_samples"], clutter["_points"]
    labels = ["x (m)", "y (m)", "z (m)"]
    fig, axes = plt.subplots(3, 3, figsize=(8, 8))
    for i in range(3):
        for j in range(3):
            ax = axes[i][j]
            if j > i:
                ax.axis("off")
            elif i == j:
                ax.hist(s[:, i], bins=40, range=(0, 0.3), color="tab:blue", alpha=0.8)
            else:
                ax.scatter(p[:, j], p[:, i], s=1, color="0.7", label="object cloud P")
                ax.hist2d(s[:, j], s[:, i], bins=40, range=[[0, 0.3], [0, 0.3]], cmap="Blues", cmin=1, alpha=0.9)
            if i == 2:
                ax.set_xlabel(labels[j])
            if j == 0 and i > 0:
                ax.set_ylabel(labels[i])
    fig.suptitle(f"position posterior over a test scene (seed {clutter['seed']}), grey: the object cloud")
    fig.tight_layout()
    fig.savefig(out / "position_posterior_corner.png", dpi=100)
    plt.close(fig)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.2), subplot_kw={"projection": "polar"})
    for ax, recs, title in ((a1, single, "single object"), (a2, cluttered, "cluttered (5 objects)")):
        rec = recs[0]
        theta = np.arctan2(rec["_samples"][:, 4], rec["_samples"][:, 3])
        ax.hist(theta, bins=36, color="tab:blue", alpha=0.8)
        ax.set_title(f"{title}: yaw posterior, R2 = {rec['yaw_R2']['posterior']:.2f}", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "orientation_histograms.png", dpi=100)
    plt.close(fig)


def run_evidence(models: GraspModels, cfg: EvidenceConfig, out: Path) -> dict:
    from tqdm.auto import tqdm

    out.mkdir(parents=True, exist_ok=True)
    world = SimWorld(seed=cfg.seed)
    clutter, single = [], []
    try:
        for k in tqdm(range(cfg.scenes), desc="cluttered scenes"):
            rec = _scene(world, models, cfg, SceneConfig(object_set="test"), cfg.seed + k, execute=True)
            if rec is not None:
                clutter.append(rec)
        for k in tqdm(range(cfg.single_object_scenes), desc="single-object scenes"):
            rec = _scene(world, models, cfg, SceneConfig(object_set="test", num_objects=1), cfg.seed + 500 + k,
                         execute=False)
            if rec is not None:
                single.append(rec)
    finally:
        world.close()
    success = {}
    for src in SOURCES:
        outs = [o for r in clutter for o in r["outcomes"][src]]
        k = sum(o == GraspOutcome.SUCCESS.value for o in outs)
        lo, hi = wilson_interval(k, len(outs))
        success[src] = {"grasps": len(outs), "success_rate": k / max(len(outs), 1), "ci95": [lo, hi],
                        "collision_rate": sum(o in COLLISIONS for o in outs) / max(len(outs), 1)}
    summary = {
        "scenes": len(clutter), "single_object_scenes": len(single),
        "prior_near_surface_1cm": float(np.mean([r["near_surface"]["prior"] for r in clutter])),
        "uniform_near_surface_1cm": float(np.mean([r["near_surface"]["uniform"] for r in clutter])),
        "grasp_success": success,
        "inside_object": {k: float(np.mean([r["inside_object"][k] for r in clutter])) for k in ("prior", "posterior")},
        "yaw_R2_posterior": {"single_object": float(np.mean([r["yaw_R2"]["posterior"] for r in single])),
                             "cluttered": float(np.mean([r["yaw_R2"]["posterior"] for r in clutter]))},
        "yaw_R2_prior_cluttered": float(np.mean([r["yaw_R2"]["prior"] for r in clutter])),
        "config": cfg.__dict__,
    }
    if clutter and single:
        _plots(clutter[0], single, clutter, out)
    (out / "evidence.json").write_text(json.dumps(summary, indent=2))
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=20)
    parser.add_argument("--single-object-scenes", type=int, default=10)
    parser.add_argument("--grasps", type=int, default=16)
    parser.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS_DIR)
    parser.add_argument("--out", type=Path, default=Path("runs/evidence"))
    args = parser.parse_args(argv)
    cfg = EvidenceConfig(scenes=args.scenes, single_object_scenes=args.single_object_scenes, grasps_per_source=args.grasps)
    s = run_evidence(GraspModels.load(args.weights), cfg, args.out)
    print(f"1. prior samples within 1 cm of a surface: {100 * s['prior_near_surface_1cm']:.1f} % "
          f"(uniform: {100 * s['uniform_near_surface_1cm']:.1f} %) over {s['scenes']} scenes")
    print("2. grasp success in simulation:")
    for src, v in s["grasp_success"].items():
        print(f"   {src:<10} {100 * v['success_rate']:5.1f} % [{100 * v['ci95'][0]:.1f}, {100 * v['ci95'][1]:.1f}] "
              f"of {v['grasps']}  (collisions {100 * v['collision_rate']:.0f} %)")
    print(f"3. TCP inside an object: prior {100 * s['inside_object']['prior']:.1f} %, posterior "
          f"{100 * s['inside_object']['posterior']:.1f} %; collisions prior {100 * s['grasp_success']['prior']['collision_rate']:.0f} %, "
          f"posterior {100 * s['grasp_success']['posterior']['collision_rate']:.0f} %")
    print(f"4. yaw concentration R2: single object {s['yaw_R2_posterior']['single_object']:.2f}, cluttered "
          f"{s['yaw_R2_posterior']['cluttered']:.2f}, prior {s['yaw_R2_prior_cluttered']:.2f}")
    print(f"figures and evidence.json in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
