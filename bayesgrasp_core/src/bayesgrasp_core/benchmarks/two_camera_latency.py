"""Benchmark: what a second camera costs per plan (infer_node's ``extra_cameras``, :mod:`bayesgrasp_core.multiview`).

``python -m bayesgrasp_core.benchmarks.two_camera_latency [--frame FRAME.npz] [--repeats 20] [--threads 2]
[--num-samples N] [--out docs/benchmarks/two_camera_latency.json]``

On one scene seen by two cameras (default: the repository's ``tests/fixtures/scene_test_seed0_two_cameras.npz``:
``depth_mm`` (2, H, W) uint16, ``T_WC`` (2, 4, 4), ``K``, ``T_WS``) it times, alternating repeat by repeat so that
both see the same machine load, :func:`bayesgrasp_core.posterior.plan` on the first camera's frame and
:func:`bayesgrasp_core.multiview.plan_frames` on both frames, each with the served cloud (every frame's depth scale
undone from the table, ``table_depth_scale``) and the default PlanConfig otherwise, seeds 0..repeats-1, after one
warm-up each. Per stage p50 / p95 (segmentation and cloud run once per frame), ``frame_to_map`` (the issue's
latency budget: frame -> MAP) and the whole call, and the ratio of the two settings' p50s; the pooled cloud's
share of points from each camera. Writes the JSON with the date and the machine.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.benchmarks.plan_latency import default_frame, p50_p95
from bayesgrasp_core.depth_scale import served_table_scale
from bayesgrasp_core.multiview import CameraFrame, fuse_frames, plan_frames
from bayesgrasp_core.perception import CloudConfig
from bayesgrasp_core.plan_types import SERVED_TABLE_SCALE
from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels, PlanConfig, plan

__all__ = ["FIXTURE", "measure", "render", "main"]

FIXTURE = Path("tests") / "fixtures" / "scene_test_seed0_two_cameras.npz"
"""The repository's two-camera test frame, relative to the repository root."""
SETTINGS = ("one_camera", "two_cameras")


def _frames(path: Path) -> tuple[list[CameraFrame], np.ndarray]:
    with np.load(path) as f:
        depth = f["depth_mm"].astype(np.float32) / 1000.0
        if depth.ndim != 3 or depth.shape[0] != 2 or f["T_WC"].shape != (2, 4, 4):
            raise ValueError(f"{path}: needs depth_mm (2, H, W) and T_WC (2, 4, 4), got {depth.shape}, "
                             f"{f['T_WC'].shape}")
        return [CameraFrame(d, f["K"], T) for d, T in zip(depth, f["T_WC"])], f["T_WS"]


def measure(path: Path, repeats: int, threads: int, num_samples: int | None,
            weights: Path = DEFAULT_WEIGHTS_DIR) -> dict:
    """Both settings' per-stage and whole-call p50 / p95 (ms) on the frames at path (module docstring)."""
    torch.set_num_threads(threads)
    frames, T_WS = _frames(path)
    models = GraspModels.load(weights)
    cloud = CloudConfig(table_scale=served_table_scale(SERVED_TABLE_SCALE, PlanConfig().table_height_m))
    config = PlanConfig(cloud=cloud)
    if num_samples is not None:
        config.set_num_samples(num_samples)
    first = frames[0]
    calls = {"one_camera": lambda cfg: plan(first.depth_m, first.K, first.T_WC, T_WS, models, cfg),
             "two_cameras": lambda cfg: plan_frames(frames, T_WS, models, cfg)}
    for call in calls.values():
        call(replace(config))  # warm-up
    totals: dict[str, list[float]] = {k: [] for k in SETTINGS}
    stages: dict[str, dict[str, list[float]]] = {k: {} for k in SETTINGS}
    for r in range(repeats):
        for name, call in calls.items():
            t0 = time.perf_counter()
            result = call(replace(config, seed=r))
            totals[name].append(1000.0 * (time.perf_counter() - t0))
            for k, v in result.timings_ms.items():
                stages[name].setdefault(k, []).append(v)
    masks = [models.segmenter.mask(f.depth_m) for f in frames]
    fused = fuse_frames(frames, masks, T_WS, cloud)
    summary = {name: {"total_ms": p50_p95(totals[name]),
                      "stages_ms": {k: p50_p95(v) for k, v in stages[name].items()}} for name in SETTINGS}
    f2m = [summary[name]["stages_ms"]["frame_to_map"]["p50"] for name in SETTINGS]
    return {**summary, "frame": str(path), "repeats": repeats, "torch_threads": torch.get_num_threads(),
            "posterior_chains": config.posterior_chains, "table_depth_scale": SERVED_TABLE_SCALE,
            "object_points_per_camera": list(fused.points_per_frame),
            "frame_to_map_p50_ratio": f2m[1] / f2m[0],
            "total_p50_ratio": summary["two_cameras"]["total_ms"]["p50"] / summary["one_camera"]["total_ms"]["p50"],
            "load_average_1_5_15": list(os.getloadavg())}


def render(result: dict) -> list[str]:
    """Markdown lines: the measurement line and one row per setting."""
    samples = "the MAP only" if result["posterior_chains"] == 0 else f"{result['posterior_chains']} gHMC chains"
    lines = [f"Measured {result['date']} on {result['machine']}, {result['torch_threads']} torch threads, "
             f"{result['repeats']} plans each, alternating, {samples} (`python -m "
             f"bayesgrasp_core.benchmarks.two_camera_latency`; object points per camera "
             f"{', '.join(str(n) for n in result['object_points_per_camera'])}):", "",
             "| cameras | segmentation ms p50 | cloud ms p50 | frame -> MAP ms p50 | p95 | whole plan ms p50 |",
             "|---|---|---|---|---|---|"]
    for name, label in (("one_camera", "one (the first)"), ("two_cameras", "two (`plan_frames`)")):
        s = result[name]["stages_ms"]
        lines.append(f"| {label} | {s['segmentation']['p50']:.1f} | {s['cloud']['p50']:.1f} | "
                     f"{s['frame_to_map']['p50']:.1f} | {s['frame_to_map']['p95']:.1f} | "
                     f"{result[name]['total_ms']['p50']:.1f} |")
    lines += ["", f"Two cameras take {result['frame_to_map_p50_ratio']:.2f}x one camera's frame -> MAP p50 and "
                  f"{result['total_p50_ratio']:.2f}x its whole plan."]
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frame", type=Path, default=None, help=f"default: the repository's {FIXTURE}")
    parser.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS_DIR)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--threads", type=int, default=2, help="torch intra-op threads (default 2: this machine)")
    parser.add_argument("--num-samples", type=int, default=None,
                        help="posterior samples, as a request's num_samples (default: PlanConfig's 320; 0: MAP only)")
    parser.add_argument("--out", type=Path, default=Path("runs/bench/two_camera_latency.json"))
    args = parser.parse_args(argv)
    path = args.frame or default_frame(FIXTURE)
    if path is None or not path.is_file():
        parser.error(f"no frame: {args.frame or FIXTURE} not found (run from the repository root or pass --frame)")
    if args.repeats < 1 or (args.num_samples is not None and args.num_samples < 0):
        parser.error("--repeats must be >= 1 and --num-samples >= 0")
    result = {**measure(path, args.repeats, args.threads, args.num_samples, args.weights),
              "weights": str(args.weights), "date": datetime.date.today().isoformat(),
              "machine": machine_description()}
    print(f"one camera against two, {args.repeats} runs each, {result['torch_threads']} torch threads "
          f"(object points per camera {result['object_points_per_camera']}):")
    for name in SETTINGS:
        s = result[name]
        print(f"  {name:<12} frame -> MAP p50 {s['stages_ms']['frame_to_map']['p50']:7.1f} ms "
              f"p95 {s['stages_ms']['frame_to_map']['p95']:7.1f} ms; whole plan p50 {s['total_ms']['p50']:7.1f} ms")
    print(f"  two cameras / one: frame -> MAP {result['frame_to_map_p50_ratio']:.2f}x, whole plan "
          f"{result['total_p50_ratio']:.2f}x")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
