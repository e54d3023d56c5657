r"""The simulation half of the benchmark report: clutter removal against ablations and baselines, and sample efficiency.

No ROS here (``sim_bridge.report`` adds the latency through ROS and writes the report). All on the VGN/GIGA
protocol of :mod:`sim_bridge.sim.harness` (one noisy side view, the free Franka hand, a round ends when the scene is
cleared, no grasp is proposed, or 2 grasps fail in a row), every method on the same seeded scenes (round r uses scene
seed ``seed + r``; the scene seed also seeds the depth noise, so all methods see the same first frame).

Methods: :mod:`sim_bridge.sim.methods` (``full`` is the paper's; the others are its ablations, additions of
our own, baselines and the ``oracle`` ceiling).

Sample efficiency (Sec. 2 of the issue), on packed test scenes: the number of simulated trials until the first
success when drawing h i.i.d. from uniform, from the prior and from the posterior (each trial from the same settled
scene; capped at ``max_trials``, a censored count), and the success of posterior samples against the number of gHMC
transitions (chains fixed) and of chains (transitions fixed).

Every run appends to JSON lines under ``out`` and resumes where it stopped (refusing a directory made with other
settings). ``python -m sim_bridge.sim.benchmark --rounds 200 --out runs/report/sim`` runs this part alone;
``--camera FILE`` evaluates on another camera (a camera YAML, docs/camera.md); ``--extra-view-azimuths RAD ...`` adds
cameras on its sphere whose clouds the posterior pools (a setting of its own: docs/benchmarks.md, "A second camera").
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from bayesgrasp_core.metrics import wilson_interval
from bayesgrasp_core.perception import PerceptionError, depth_to_cloud_S
from bayesgrasp_core.posterior import (DEFAULT_WEIGHTS_DIR, GraspModels, GraspPosterior, PlanConfig,
                                       camera_centre_S, chain_starts)
from sim_bridge.sim.engines import fan_out
from bayesgrasp_core.camera_config import CameraConfig
from sim_bridge.sim.camera import camera_fields
from sim_bridge.sim.gripper import FrankaHand, GraspOutcome
from sim_bridge.sim.harness import (
    HarnessConfig,
    add_camera_arguments,
    camera_from_args,
    camera_pose_W,
    format_summary,
    observe,
    plot_summaries,
    read_jsonl,
    run_benchmark,
)
from sim_bridge.sim.methods import DEFAULT_METHODS, METHODS, UPPER_BOUNDS, PosteriorPolicy, make_policy
from sim_bridge.sim.policies import Policy
from sim_bridge.sim.run_records import WEIGHTS_KEY, check_run_config, run_record, weights_record
from sim_bridge.sim.world import SceneConfig, SimWorld

__all__ = ["METHODS", "UPPER_BOUNDS", "PosteriorPolicy", "make_policy", "run_clutter_removal", "SampleEfficiencyConfig",
           "run_sample_efficiency", "PUBLISHED", "FAILURE_CAUSES", "check_run_config", "run_record"]

PUBLISHED = {
    # success rate %, percent cleared %: packed scenes, single side view, as reported
    "paper (occupancy prior + NRE + gHMC/MAP)": (91.1, 77.0),
    "VGN": (91.5, 79.0),
    "GPD": (73.7, 72.8),
    "GIGA (single side view, packed)": (83.5, 84.3),
}
PUBLISHED_DIFFERENCES = (
    "The published figures are from other set-ups: VGN's object sets and its 6-DoF grasps (ours: 4-DoF h in "
    "R^3 x S^1, top-down), their simulated Franka hand and Bullet settings, models trained on GPUs on ~10^6 "
    "grasps (ours: small CPU models on 20,480 simulated trials), and full-resolution feature planes (ours: "
    "R = 32, C = 16). Only the rows measured here compare like with like."
)

FAILURE_CAUSES = {
    GraspOutcome.MISSED.value: "missed object (closed on nothing)",
    GraspOutcome.SLIPPED.value: "slip (lost during the lift)",
    GraspOutcome.COLLISION_PREGRASP.value: "collision at the pre-grasp",
    GraspOutcome.COLLISION_APPROACH.value: "collision on the approach",
}
"""Outcome label -> cause, for the failure breakdown (IK / planning failures exist only on the arm, in the ROS cell)."""


def _run_method(method: str, models: GraspModels | Path, cfg: HarnessConfig, rounds: int, out: Path,
                show_progress: bool) -> tuple[str, dict]:
    """One method's rounds (resumed) -> (method, summary); models may be a weights directory (a worker loads it)."""
    if isinstance(models, Path):
        torch.set_num_threads(1)
        models = GraspModels.load(models)
    check_run_config(out / method, {"harness": run_record(cfg), "method": method, **weights_record(method, models)})
    policies: list[Policy] = []

    def factory() -> Policy:
        policies.append(make_policy(method, models, cfg.seed))
        return policies[-1]

    summary = run_benchmark(factory, cfg, rounds, out / method, show_progress=show_progress, resume=True)
    summary["failure_causes"] = {FAILURE_CAUSES.get(k, k): v for k, v in summary["outcomes"].items()
                                 if k != GraspOutcome.SUCCESS.value}
    times = [t for p in policies for t in getattr(p, "plan_ms", [])]
    summary["plan_ms_mean_this_session"] = float(np.mean(times)) if times else None
    (out / method / "summary.json").write_text(json.dumps(summary, indent=2))
    return method, summary


def run_clutter_removal(models: GraspModels, methods: list[str], cfg: HarnessConfig, rounds: int, out: Path,
                        show_progress: bool = True, workers: int = 1, weights: Path | None = None) -> dict[str, dict]:
    """Every method on the same rounds; out/<method>/{rounds.jsonl, summary.json} (resumed). Summaries by method,
    with the failure breakdown by cause and the mean planning time of the learned methods. With workers > 1 (and
    the weights directory the models came from) the methods run in parallel processes (sim_bridge.sim.engines),
    each exactly as it runs alone."""
    if workers > 1 and weights is not None and len(methods) > 1:
        tasks = [(m, Path(weights), cfg, rounds, out, False) for m in methods]
        done = dict(fan_out(_run_method, tasks, "process", workers))
        return {m: done[m] for m in methods}
    return dict(_run_method(m, models, cfg, rounds, out, show_progress) for m in methods)


@dataclass
class SampleEfficiencyConfig:
    """Scenes and budgets of the sample-efficiency study."""

    scenes: int = 10
    seed: int = 5000
    """Scene seeds seed .. seed + scenes - 1 (apart from the clutter-removal rounds' seeds 0..N)."""
    max_trials: int = 64
    """Trials per source and scene before giving up (the count is then censored at max_trials)."""
    grasps_per_config: int = 16
    """Posterior samples executed per (transitions, chains) setting and scene."""
    transitions: tuple[int, ...] = (2, 5, 10, 20, 40)
    """gHMC transitions (the second half kept) at ``fixed_chains`` chains."""
    chains: tuple[int, ...] = (2, 8, 32, 64)
    """gHMC chains at ``fixed_transitions`` transitions."""
    fixed_chains: int = 32
    fixed_transitions: int = 20
    scene: SceneConfig = field(default_factory=lambda: SceneConfig(object_set="test"))
    harness: HarnessConfig = field(default_factory=HarnessConfig)


def _posterior_samples(post: GraspPosterior, h_prior: torch.Tensor, transitions: int, chains: int,
                       generator: torch.Generator) -> np.ndarray:
    base = post.config.posterior_hmc
    post.config = replace(post.config, posterior_hmc=replace(base, num_transitions=transitions,
                                                              burn_in=transitions // 2, thin=1))
    try:
        samples, _, _ = post.sample_posterior(chain_starts(h_prior, chains), generator)
    finally:
        post.config = replace(post.config, posterior_hmc=base)
    return samples.numpy()


def _trials(world: SimWorld, hand: FrankaHand, state: int, h: np.ndarray, stop_at_success: bool) -> list[str]:
    outcomes = []
    for row in h:
        world.restore_state(state)
        outcomes.append(hand.execute(row[:3], float(math.atan2(row[4], row[3]))).outcome.value)
        if stop_at_success and outcomes[-1] == GraspOutcome.SUCCESS.value:
            break
    return outcomes


def _scene_record(world: SimWorld, models: GraspModels, cfg: SampleEfficiencyConfig, seed: int) -> dict | None:
    world.new_scene(cfg.scene, seed=seed)
    if not world.objects:
        return None
    hc = cfg.harness
    T_WC = camera_pose_W(hc, world.workspace)
    frame = observe(world, hc, T_WC)
    plan_cfg = PlanConfig(seed=seed)
    try:
        points, _ = depth_to_cloud_S(frame.depth_m, models.segmenter.mask(frame.depth_m), frame.K, T_WC,
                                     world.workspace.T_WS, plan_cfg.cloud)
    except PerceptionError:
        return None
    post = GraspPosterior(models, points, plan_cfg, camera_centre_S(T_WC, world.workspace.T_WS))
    g = torch.Generator().manual_seed(seed)
    rng = np.random.default_rng(seed)
    n = cfg.max_trials
    theta = rng.uniform(0.0, 2.0 * math.pi, n)
    lo, hi = post.lower.numpy(), post.upper.numpy()
    draws = {
        "uniform": np.column_stack([rng.uniform(lo, hi, size=(n, 3)), np.cos(theta), np.sin(theta)]),
        "prior": post.sample_prior(n, g).numpy(),
    }
    h_prior = post.sample_prior(max(cfg.chains + (cfg.fixed_chains,)), g)
    post_draws = _posterior_samples(post, h_prior, cfg.fixed_transitions, cfg.fixed_chains, g)
    draws["posterior"] = post_draws[rng.permutation(len(post_draws))[:n]]
    hand = FrankaHand(world, hc.gripper)
    state = world.save_state()
    try:
        first = {}
        for source, h in draws.items():
            outcomes = _trials(world, hand, state, h, stop_at_success=True)
            found = outcomes[-1] == GraspOutcome.SUCCESS.value
            first[source] = {"trials": len(outcomes), "found": found}
        quality: dict[str, dict[str, float]] = {"transitions": {}, "chains": {}}
        for key, settings in (("transitions", [(t, cfg.fixed_chains) for t in cfg.transitions]),
                              ("chains", [(cfg.fixed_transitions, c) for c in cfg.chains])):
            for transitions, chains in settings:
                s = _posterior_samples(post, h_prior, transitions, chains, g)
                pick = s[rng.choice(len(s), min(cfg.grasps_per_config, len(s)), replace=False)]
                outcomes = _trials(world, hand, state, pick, stop_at_success=False)
                value = transitions if key == "transitions" else chains
                quality[key][str(value)] = float(np.mean([o == GraspOutcome.SUCCESS.value for o in outcomes]))
    finally:
        hand.close()
    return {"seed": seed, "objects": len(world.objects), "first_success": first, "quality": quality}


def run_sample_efficiency(models: GraspModels, cfg: SampleEfficiencyConfig, out: Path,
                          show_progress: bool = True) -> dict:
    """out/sample_efficiency/scenes.jsonl (one scene per line, resumed) and the summary (returned and in
    out/sample_efficiency/summary.json)."""
    from tqdm.auto import tqdm

    check_run_config(out / "sample_efficiency", {**asdict(cfg), "harness": run_record(cfg.harness),
                                                 WEIGHTS_KEY: models.fingerprint()})
    path = out / "sample_efficiency" / "scenes.jsonl"
    records = read_jsonl(path) if path.exists() else []
    path.write_text("".join(json.dumps(r) + "\n" for r in records))  # without an incomplete last line
    done = {r["seed"] for r in records}
    world = SimWorld(seed=cfg.seed)
    try:
        for k in tqdm(range(cfg.scenes), desc="sample efficiency scenes", disable=not show_progress):
            seed = cfg.seed + k
            if seed in done:
                continue
            record = _scene_record(world, models, cfg, seed) or {"seed": seed, "skipped": "no object seen"}
            records.append(record)
            with path.open("a") as f:
                f.write(json.dumps(record) + "\n")
    finally:
        world.close()
    used = [r for r in records if "first_success" in r]
    summary: dict = {"scenes": len(used), "max_trials": cfg.max_trials, "first_success": {}, "quality": {}}
    for source in ("uniform", "prior", "posterior"):
        trials = np.array([r["first_success"][source]["trials"] for r in used])
        found = np.array([r["first_success"][source]["found"] for r in used])
        summary["first_success"][source] = {
            "median_trials": float(np.median(trials)) if len(trials) else None,
            "mean_trials_censored": float(trials.mean()) if len(trials) else None,
            "found_within_max": int(found.sum()), "trials": trials.tolist(), "found": found.tolist()}
    for key in ("transitions", "chains"):
        values = sorted({int(v) for r in used for v in r["quality"][key]})
        n_each = cfg.grasps_per_config * len(used)
        rows = {}
        for v in values:
            rate = float(np.mean([r["quality"][key][str(v)] for r in used]))
            lo, hi = wilson_interval(round(rate * n_each), n_each)
            rows[str(v)] = {"success_rate": rate, "ci95": [lo, hi], "grasps": n_each}
        summary["quality"][key] = rows
    summary["config"] = {k: v for k, v in asdict(cfg).items() if k not in ("scene", "harness")}
    (out / "sample_efficiency" / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def plot_sample_efficiency(summary: dict, path: Path) -> None:
    """Trials to the first success (per scene, sorted) and posterior success against transitions and chains."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for source, rec in summary["first_success"].items():
        trials = np.sort(np.array(rec["trials"]))
        if len(trials):
            axes[0].step(trials, np.arange(1, len(trials) + 1) / len(trials), where="post", label=source)
    axes[0].set_xscale("log")
    axes[0].set_xlabel(f"trials until the first success (cap {summary['max_trials']})")
    axes[0].set_ylabel("fraction of scenes")
    axes[0].legend()
    for ax, key, label in ((axes[1], "transitions", "gHMC transitions"), (axes[2], "chains", "gHMC chains")):
        rows = summary["quality"].get(key, {})
        xs = [int(k) for k in rows]
        ys = np.array([100 * rows[k]["success_rate"] for k in rows])
        ci = np.array([[100 * c for c in rows[k]["ci95"]] for k in rows]).reshape(-1, 2)
        ax.set_xscale("log")
        if xs:
            ax.errorbar(xs, ys, yerr=np.abs(ci.T - ys), marker="o", capsize=3)
            ax.set_xticks(xs, [str(v) for v in xs])
            ax.minorticks_off()
        ax.set_xlabel(label)
        ax.set_ylabel("success of posterior samples (%)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)




def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The simulation benchmark's settings (shared with ``sim_bridge.report``); the camera of the parsed arguments:
    :func:`sim_bridge.sim.harness.camera_from_args`."""
    parser.add_argument("--rounds", type=int, default=200, help="clutter-removal rounds on packed scenes")
    parser.add_argument("--pile-rounds", type=int, default=100, help="rounds on pile scenes (0: none)")
    parser.add_argument("--methods", nargs="+", choices=METHODS, default=list(DEFAULT_METHODS),
                        help="packed scenes (default: all but the candidate methods, sim_bridge.sim.methods)")
    parser.add_argument("--pile-methods", nargs="+", choices=METHODS,
                        default=["full", "full_margin_ghmc", "full_margin", "full_checked", "full_robust",
                                 "full_occupancy", "full_table_scale", "full_margin_ghmc_table_scale", "random",
                                 "heuristic", "oracle"])
    parser.add_argument("--objects", default="test", help='"train", "test", a .urdf, or a file listing URDFs')
    parser.add_argument("--num-objects", type=int, default=5)
    parser.add_argument("--scale-range", type=float, nargs=2, default=(0.6, 0.8))
    add_camera_arguments(parser)
    parser.add_argument("--extra-view-azimuths", type=float, nargs="+", default=[], metavar="RAD",
                        help="cameras besides the protocol's, on its sphere at these azimuths; the posterior pools "
                             "their clouds (a setting of its own: docs/benchmarks.md, \"A second camera\"; "
                             "default: none)")
    parser.add_argument("--seed", type=int, default=0, help="round r uses scene seed seed + r")
    parser.add_argument("--max-attempts", type=int, default=HarnessConfig.max_attempts_per_round,
                        help="grasps per round at most (1: the first grasp's success on each scene)")
    parser.add_argument("--efficiency-scenes", type=int, default=10, help="sample-efficiency scenes (0: skip)")
    parser.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS_DIR)
    parser.add_argument("--workers", type=int, default=1, help="methods run in parallel processes (same results)")


def harness_config(args: argparse.Namespace, scene_type: str, camera: CameraConfig | None = None) -> HarnessConfig:
    """The harness settings of the parsed arguments for a scene type ("packed" or "pile") and a camera (default: the
    protocol's)."""
    camera = camera if camera is not None else CameraConfig()
    return HarnessConfig(
        scene=SceneConfig(scene_type=scene_type, num_objects=args.num_objects, object_set=args.objects,
                          scale_range=tuple(args.scale_range)),
        **camera_fields(camera), depth_encoding=camera.depth_encoding, seed=args.seed,
        max_attempts_per_round=args.max_attempts,
        extra_view_azimuths_rad=tuple(getattr(args, "extra_view_azimuths", ())))


def run_simulation(args: argparse.Namespace, out: Path, show_progress: bool = True,
                   camera: CameraConfig | None = None) -> dict:
    """Clutter removal (packed, pile) and sample efficiency as the arguments say, with the camera (default: the
    protocol's); results under out (resumed)."""
    models = GraspModels.load(args.weights)
    results: dict = {"clutter": {}}
    for scene_type, rounds, methods in (("packed", args.rounds, args.methods),
                                        ("pile", args.pile_rounds, args.pile_methods)):
        if rounds > 0 and methods:
            cfg = harness_config(args, scene_type, camera)
            results["clutter"][scene_type] = run_clutter_removal(models, list(methods), cfg, rounds,
                                                                 out / scene_type, show_progress,
                                                                 workers=args.workers, weights=args.weights)
    if args.efficiency_scenes > 0:
        packed = harness_config(args, "packed", camera)
        se_cfg = SampleEfficiencyConfig(scenes=args.efficiency_scenes, scene=packed.scene, harness=packed)
        results["sample_efficiency"] = run_sample_efficiency(models, se_cfg, out, show_progress)
        plot_sample_efficiency(results["sample_efficiency"], out / "sample_efficiency.png")
    for scene_type, summaries in results["clutter"].items():
        plot_summaries(summaries, out / f"clutter_{scene_type}.png")
    return results


def main(argv: list[str] | None = None) -> int:
    """``python -m sim_bridge.sim.benchmark``: the simulation part alone (``ros2 run sim_bridge report`` runs it
    too, and resumes from the same --out)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    parser.add_argument("--out", type=Path, default=Path("runs/report/sim"))
    args = parser.parse_args(argv)
    if not all(math.isfinite(a) for a in args.extra_view_azimuths):
        parser.error(f"--extra-view-azimuths must be finite radians, got {args.extra_view_azimuths}")
    results = run_simulation(args, args.out, camera=camera_from_args(parser, args))
    for scene_type, summaries in results["clutter"].items():
        print(f"{scene_type}:")
        for name, summary in summaries.items():
            print("  " + format_summary(name, summary))
    print(f"results in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
