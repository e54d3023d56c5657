r"""Does the learned posterior rank grasps where it puts them? Its own candidates against privileged ones, all labelled.

``python -m sim_bridge.sim.ratio_calibration --scenes 200 --seed 34000 --num-objects 1 --runs RUNS/ratio_calibration
--out docs/benchmarks/ratio_calibration.json``

Per development scene (the benchmark's camera, noise and test objects): one plan of the full method with posterior
samples, its MAP and first ``--samples`` gHMC samples (the **posterior** candidates), and ``--mix-grasps`` grasps of
the data engine's proposal mix (:mod:`sim_bridge.sim.proposals`; its ``informed`` proposal sees the objects' tops in a
noiseless top view, so these are privileged, never a method). Every candidate is labelled by the fast labeller on
the true state (:func:`sim_bridge.sim.fastlabel.labels_on_snapshot`, as the oracle does) and scored by the ensemble:
:math:`\overline{\log r}` (the members' mean), :math:`\log p(o{=}1 \mid x, P)` and the members' spread.

Reported (issue 11, "where a round loses"):

* **calibration by source**: the observed success per bin of :math:`\overline{\log r}`, for the posterior's
  candidates and for each proposal. A ratio that is a sufficient statistic of success gives the same frequency in a
  bin whatever drew the grasp; a lower frequency for the posterior's own candidates at the same log r is the
  optimiser's curse: the search finds where the ratio is too optimistic;
* **choices**: the first-grasp success of the top candidate by log r, and by log posterior (log r + log p, what the
  MAP maximises), among the posterior's candidates, among the mix, and among all; and the within-scene AUC of log r;
* **offset**: where the posterior's candidates sit against the object (the axis-aligned box centre of the object
  nearest each candidate), split into the component towards the camera (horizontal) and across it, in metres;
* **the MAP moved back**: the MAP's success when it is moved horizontally away from the camera by each of
  ``BACK_SHIFTS_M`` (same yaw and height; labelled like the rest): how much of its failure is where it sits.

Resumable: one JSON line per scene in ``--runs``; the summary is rebuilt from the lines of the requested seeds.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import sys
from pathlib import Path

import numpy as np
import pybullet as pb
import torch

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.perception import PerceptionError
from bayesgrasp_core.posterior import (DEFAULT_WEIGHTS_DIR, GraspModels, GraspPosterior, PlanConfig,
                                       camera_centre_S, plan)
from bayesgrasp_core.train.common import binary_auc
from sim_bridge.sim.approach_ranking import SUCCESS, paired
from sim_bridge.sim.benchmark import add_arguments, harness_config
from sim_bridge.sim.fastlabel import labels_on_snapshot
from sim_bridge.sim.harness import HarnessConfig, camera_pose_W, observe, read_jsonl
from sim_bridge.sim.methods import PosteriorPolicy
from sim_bridge.sim.policies import Observation
from sim_bridge.sim.proposals import PROPOSALS, ProposalMix, draw_grasps
from sim_bridge.sim.world import SimWorld

__all__ = ["SOURCES", "measure_scene", "summarize", "main"]

BACK_SHIFTS_M = (0.005, 0.010, 0.015)
"""How far the MAP is moved away from the camera for the "moved back" rows (metres)."""
SHIFT_SOURCES = tuple(f"map_back_{round(1000 * d)}mm" for d in BACK_SHIFTS_M)
SOURCES = ("map", "sample") + PROPOSALS + SHIFT_SOURCES
"""Where a candidate came from: the MAP, a gHMC sample, a proposal of the mix (by name), the MAP moved back."""
POSTERIOR_SOURCES = ("map", "sample")
LOG_RATIO_BINS = (-math.inf, -1.0, -0.5, 0.0, 0.25, 0.5, math.inf)
"""Edges of the calibration bins of the ensemble's mean log r (nats)."""


def _object_centres_S(world: SimWorld) -> np.ndarray:
    """The axis-aligned box centres (K, 3) of the scene's objects in S (metres)."""
    T_SW = np.linalg.inv(world.workspace.T_WS)
    centres = []
    for body in world.objects:
        lo, hi = pb.getAABB(body, physicsClientId=world.client)
        centres.append((T_SW @ np.r_[0.5 * (np.asarray(lo) + np.asarray(hi)), 1.0])[:3])
    return np.array(centres)


def measure_scene(world: SimWorld, cfg: HarnessConfig, models: GraspModels, plan_config: PlanConfig, seed: int,
                  mix_grasps: int, samples: int) -> dict | None:
    """One scene's labelled, scored candidates (None when the segmenter sees no object). Rows h are (x, y, z, yaw)
    in S (metres, radians)."""
    world.new_scene(cfg.scene, seed=seed)
    T_WC = camera_pose_W(cfg, world.workspace)
    frame = observe(world, cfg, T_WC)
    observation = Observation(frame.depth_m, frame.K, T_WC, world.workspace)
    try:
        result = plan(frame.depth_m, frame.K, T_WC, world.workspace.T_WS, models, plan_config)
    except PerceptionError:
        return None
    posterior = np.vstack([result.h_map[None], result.samples[:samples]])
    h_mix, tags = draw_grasps(world, None, mix_grasps, ProposalMix(), np.random.default_rng(seed))
    camera_S = camera_centre_S(T_WC, world.workspace.T_WS)
    back = result.h_map[:2] - camera_S[:2]
    back /= max(float(np.linalg.norm(back)), 1e-9)  # horizontal, away from the camera
    yaw_map = math.atan2(result.h_map[4], result.h_map[3])
    h_back = np.array([[*(result.h_map[:2] + d * back), result.h_map[2], yaw_map] for d in BACK_SHIFTS_M])
    h = np.vstack([np.column_stack([posterior[:, :3], np.arctan2(posterior[:, 4], posterior[:, 3])]), h_mix, h_back])
    sources = (["map"] + ["sample"] * (len(posterior) - 1) + [PROPOSALS[int(t)] for t in tags]
               + list(SHIFT_SOURCES))
    outcomes = [label.result.outcome.value for label in labels_on_snapshot(world, h)]
    cloud_S = PosteriorPolicy(models, plan_config)._object_cloud_S(observation)
    model = GraspPosterior(models, cloud_S, plan_config, camera_centre_S(observation.T_WC, observation.workspace.T_WS))
    h5 = torch.tensor(np.column_stack([h[:, :3], np.cos(h[:, 3]), np.sin(h[:, 3])]), dtype=model.dtype)[None]
    with torch.no_grad():
        psi = models.occupancy.point_features(model.planes, h5[..., :3])
        members = models.ratio.member_log_ratios(model.planes, psi, h5)[:, 0]
        log_prior = model.log_prior(h5[0])
    centres = _object_centres_S(world)
    nearest = centres[np.argmin(np.linalg.norm(h[:, None, :2] - centres[None, :, :2], axis=-1), axis=1)]
    return {"seed": seed, "h": h.tolist(), "source": sources, "outcome": outcomes,
            "log_ratio": members.mean(0).tolist(), "log_ratio_sd": members.std(0).tolist(),
            "log_prior": log_prior.tolist(), "object_centre_S": nearest.tolist(), "camera_S": camera_S.tolist()}


def _calibration(records: list[dict]) -> dict:
    """Observed success per log-r bin, per source group."""
    groups = {"map_and_samples": POSTERIOR_SOURCES, **{name: (name,) for name in PROPOSALS}}
    out = {}
    for group, names in groups.items():
        lr = np.array([v for r in records for v, s in zip(r["log_ratio"], r["source"]) if s in names])
        ok = np.array([o == SUCCESS for r in records for o, s in zip(r["outcome"], r["source"]) if s in names])
        if len(lr) == 0:
            continue
        rows = []
        for lo, hi in zip(LOG_RATIO_BINS[:-1], LOG_RATIO_BINS[1:]):
            sel = (lr >= lo) & (lr < hi)
            rows.append({"log_ratio": [lo if math.isfinite(lo) else None, hi if math.isfinite(hi) else None],
                         "candidates": int(sel.sum()), "success_rate": float(ok[sel].mean()) if sel.any() else None})
        out[group] = {"candidates": int(len(lr)), "success_rate": float(ok.mean()), "bins": rows}
    return out


def _choices(records: list[dict]) -> dict:
    """Top-1 success by log r and by log posterior within each candidate pool, and the within-scene AUC of log r."""
    pools = {"map_and_samples": lambda s: s in POSTERIOR_SOURCES, "mix": lambda s: s in PROPOSALS,
             "all": lambda s: s in POSTERIOR_SOURCES or s in PROPOSALS}
    out = {}
    for pool, keep in pools.items():
        top_r, top_post, aucs = [], [], []
        for r in records:
            idx = [i for i, s in enumerate(r["source"]) if keep(s)]
            ok = np.array([r["outcome"][i] == SUCCESS for i in idx])
            lr, lp = np.array(r["log_ratio"])[idx], np.array(r["log_prior"])[idx]
            top_r.append(ok[np.argmax(lr)])
            top_post.append(ok[np.argmax(lr + lp)])
            if ok.any() and not ok.all():  # the AUC needs both outcomes in the scene
                aucs.append(binary_auc(lr, ok))
        out[pool] = {"top_log_ratio": float(np.mean(top_r)), "top_log_posterior": float(np.mean(top_post)),
                     "auc_log_ratio": float(np.mean(aucs)) if aucs else None, "auc_scenes": len(aucs)}
    out["map"] = float(np.mean([r["outcome"][0] == SUCCESS for r in records]))
    return out


def _offsets(records: list[dict]) -> dict:
    """Mean offset of the posterior's candidates from their object's centre: towards the camera and across (m)."""
    out = {}
    for name in POSTERIOR_SOURCES:
        toward, across = [], []
        for r in records:
            for h, s, c in zip(r["h"], r["source"], r["object_centre_S"]):
                if s != name:
                    continue
                u = np.asarray(r["camera_S"][:2]) - np.asarray(c[:2])
                u /= max(np.linalg.norm(u), 1e-9)
                d = np.asarray(h[:2]) - np.asarray(c[:2])
                toward.append(float(d @ u))
                across.append(float(d @ np.array([-u[1], u[0]])))
        if toward:
            out[name] = {"candidates": len(toward), "toward_camera_m": float(np.mean(toward)),
                         "across_m": float(np.mean(across))}
    return out


def _moved_back(records: list[dict]) -> dict:
    """The MAP's success moved away from the camera by each shift, paired with the MAP's on the same scenes
    (:func:`sim_bridge.sim.approach_ranking.paired`: discordant scenes and the sign test); key "0": the MAP itself."""
    the_map = {r["seed"]: r["outcome"][0] for r in records}
    out = {"0": {"scenes": len(records), "success_rate": float(np.mean([o == SUCCESS for o in the_map.values()]))}}
    for d, name in zip(BACK_SHIFTS_M, SHIFT_SOURCES):
        moved = {r["seed"]: r["outcome"][r["source"].index(name)] for r in records if name in r["source"]}
        if moved:
            out[str(round(1000 * d))] = paired(the_map, moved)
    return out


def summarize(records: list[dict]) -> dict:
    """The summary of scene records (see the module docstring)."""
    return {"scenes": len(records), "calibration": _calibration(records), "choices": _choices(records),
            "offsets": _offsets(records), "map_moved_back_mm": _moved_back(records)}


def _read(path: Path, seeds: range) -> list[dict]:
    """The records of the wanted seeds, in seed order, up to a half-written last line (:func:`harness.read_jsonl`)."""
    if not path.exists():
        return []
    wanted = set(seeds)
    records = {r["seed"]: r for r in read_jsonl(path) if r.get("seed") in wanted}
    return [records[s] for s in sorted(records)]


def _keep_complete_lines(path: Path) -> None:
    """Drop a half-written last line (a killed run's) before appending, so the lines after it stay readable."""
    if path.exists():
        path.write_text("".join(json.dumps(r) + "\n" for r in read_jsonl(path)))


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    from tqdm import tqdm

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=34000, help="first scene seed (development range)")
    parser.add_argument("--num-objects", type=int, default=1)
    parser.add_argument("--samples", type=int, default=16, help="gHMC samples labelled besides the MAP")
    parser.add_argument("--mix-grasps", type=int, default=48, help="proposal-mix grasps labelled per scene")
    parser.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS_DIR)
    parser.add_argument("--runs", type=Path, required=True, help="directory of the per-scene lines (resumable)")
    parser.add_argument("--out", type=Path, default=None, help="summary JSON (default: RUNS/summary.json)")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args(argv)
    if args.scenes < 1 or args.samples < 0 or args.mix_grasps < 1 or args.num_objects < 1:
        parser.error("--scenes, --mix-grasps and --num-objects must be >= 1, --samples >= 0")
    torch.set_num_threads(args.threads)
    protocol = argparse.ArgumentParser()
    add_arguments(protocol)  # the benchmark's defaults: test objects, scale range, camera, noise
    cfg = harness_config(protocol.parse_args(["--num-objects", str(args.num_objects), "--seed", str(args.seed),
                                              "--max-attempts", "1"]), "packed")
    models = GraspModels.load(args.weights)
    plan_config = PlanConfig(approach_weight=0.0, seed=0)  # the paper's ranking
    seeds = range(args.seed, args.seed + args.scenes)
    args.runs.mkdir(parents=True, exist_ok=True)
    lines = args.runs / "scenes.jsonl"
    _keep_complete_lines(lines)
    done = {r["seed"] for r in _read(lines, seeds)}
    world = SimWorld(seed=0)
    with lines.open("a") as f:
        for seed in tqdm([s for s in seeds if s not in done], desc="scenes"):
            record = measure_scene(world, cfg, models, plan_config, seed, args.mix_grasps, args.samples)
            if record is not None:
                f.write(json.dumps(record) + "\n")
                f.flush()
    world.close()
    summary = {"date": datetime.date.today().isoformat(), "machine": machine_description(),
               "weights": str(args.weights), "seeds": [seeds.start, seeds.stop - 1], "num_objects": args.num_objects,
               "samples": args.samples, "mix_grasps": args.mix_grasps, **summarize(_read(lines, seeds))}
    out = args.out if args.out is not None else args.runs / "summary.json"
    summary["out"] = str(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(summary, indent=1) + "\n")
    c = summary["choices"]
    print(f"{summary['scenes']} scenes: MAP {100 * c['map']:.1f} %; top by log r among the posterior's candidates "
          f"{100 * c['map_and_samples']['top_log_ratio']:.1f} %, among all {100 * c['all']['top_log_ratio']:.1f} %")
    for group, g in summary["calibration"].items():
        cells = ", ".join(f"{b['success_rate']:.2f} ({b['candidates']})" for b in g["bins"] if b["candidates"])
        print(f"  {group:12s} success by log-r bin: {cells}")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
