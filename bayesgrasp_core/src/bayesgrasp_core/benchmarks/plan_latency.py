"""Benchmark: depth frame -> MAP grasp, per stage, on this CPU, and peak memory (the learned-posterior issue's §8).

``python -m bayesgrasp_core.benchmarks.plan_latency [--frame FRAME.npz] [--repeats 20] [--threads 2]``

Runs ``plan()`` with the shipped weights and the default PlanConfig on one 640x480 frame ``repeats`` times (after
one warm-up run) with ``threads`` torch threads and prints p50 / p95 per stage: segmentation, cloud, encoding,
prior sampling (box HMC), MAP, ``frame_to_map`` (their sum: the MAP needs no gHMC; issue 15's "plan() alone to the
MAP"), posterior sampling (gHMC, after the MAP) and the whole call; the time per gHMC transition; and the peak
resident memory of the process (``ru_maxrss``, which includes torch and the models). Writes a JSON beside the
printout.

``--baseline DIR`` measures those weights too, in the same process and run, alternating repeat by repeat with the
weights under test (so both see the same machine load), and adds both side by side with the ratio of their
``frame_to_map`` and whole-call p50 (``comparison`` in the JSON). The peak memory is then that of both together.
``--baseline-autograd`` is the same with the same weights taking their gradients from autograd
(``PlanConfig.analytic_gradients = False``, the reference of :mod:`bayesgrasp_core.density_grad`).

The frame is an ``.npz`` with ``depth_mm`` (H, W) uint16, ``K`` (3, 3), ``T_WC`` and ``T_WS`` (4, 4) (what
``sim_bridge`` writes). Without ``--frame`` it is the repository's ``tests/fixtures/scene_test_seed0.npz``, looked up
in the current directory, beside this source tree (an editable install) and under ``$BAYESGRASP_ROOT``; where none
exists (an installed wheel outside the repository) the command says so and asks for ``--frame``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import resource
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels, PlanConfig, plan

__all__ = ["FIXTURE", "default_frame", "measure", "measure_many", "p50_p95", "main"]

FIXTURE = Path("tests") / "fixtures" / "scene_test_seed0.npz"
"""The repository's test frame, relative to the repository root."""


def default_frame(fixture: Path = FIXTURE) -> Path | None:
    """The repository's fixture frame (module docstring; another fixture's relative path with fixture), or None where
    it cannot be found."""
    roots = [Path.cwd(), Path(__file__).resolve().parents[4]]  # src/bayesgrasp_core/benchmarks -> the repository
    if os.environ.get("BAYESGRASP_ROOT"):
        roots.insert(0, Path(os.environ["BAYESGRASP_ROOT"]))
    return next((root / fixture for root in roots if (root / fixture).is_file()), None)


def _load_frame(frame_path: Path) -> tuple[np.ndarray, dict]:
    frame = np.load(frame_path)
    return frame["depth_mm"].astype(np.float32) / 1000.0, {k: frame[k] for k in ("K", "T_WC", "T_WS")}


def p50_p95(values: list[float]) -> dict[str, float]:
    """The median and 95th percentile of timings (the benchmarks' JSON entries)."""
    return {"p50": float(np.percentile(values, 50)), "p95": float(np.percentile(values, 95))}


def _summary(frame_path: Path, totals: list[float], stages: dict[str, list[float]], cfg: PlanConfig,
             repeats: int) -> dict:
    transitions = cfg.posterior_hmc.num_transitions
    stages.setdefault("posterior_sampling", [0.0])
    return {
        "frame": str(frame_path), "torch_threads": torch.get_num_threads(), "repeats": repeats,
        "total_ms": p50_p95(totals), "stages_ms": {k: p50_p95(v) for k, v in stages.items()},
        "ghmc_ms_per_transition_p50": float(np.percentile(stages["posterior_sampling"], 50)) / transitions,
        "ghmc_chains": cfg.posterior_chains, "ghmc_leapfrog_steps": cfg.posterior_hmc.num_steps,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "load_average_1_5_15": list(os.getloadavg()), "OMP_WAIT_POLICY": os.environ.get("OMP_WAIT_POLICY", ""),
    }


def measure_many(frame_path: Path, repeats: int, threads: int, weights: list[Path],
                 config: PlanConfig | None = None, configs: list[PlanConfig] | None = None) -> list[dict]:
    """plan() on the frame with each weights directory (and, given, its own PlanConfig), repeat r of every one
    before repeat r + 1 of any (seeds 0..repeats-1), after one warm-up each, with `threads` torch threads: one
    summary per directory."""
    torch.set_num_threads(threads)
    depth, geometry = _load_frame(frame_path)
    models = [GraspModels.load(w) for w in weights]
    if configs is None:
        configs = [PlanConfig() if config is None else replace(config) for _ in weights]
    if len(configs) != len(weights):
        raise ValueError(f"{len(configs)} configs for {len(weights)} weights directories")
    for m, cfg in zip(models, configs):
        plan(depth, geometry["K"], geometry["T_WC"], geometry["T_WS"], m, cfg)  # warm-up
    totals: list[list[float]] = [[] for _ in weights]
    stages: list[dict[str, list[float]]] = [{} for _ in weights]
    for r in range(repeats):
        for i, (m, cfg) in enumerate(zip(models, configs)):
            cfg.seed = r
            t0 = time.perf_counter()
            result = plan(depth, geometry["K"], geometry["T_WC"], geometry["T_WS"], m, cfg)
            totals[i].append(1000.0 * (time.perf_counter() - t0))
            for k, v in result.timings_ms.items():
                stages[i].setdefault(k, []).append(v)
    return [_summary(frame_path, t, st, cfg, repeats) for t, st, cfg in zip(totals, stages, configs)]


def measure(frame_path: Path, repeats: int, threads: int, weights: Path = DEFAULT_WEIGHTS_DIR,
            config: PlanConfig | None = None) -> dict:
    """plan() on the frame repeats times (seeds 0..repeats-1) after one warm-up with `threads` torch threads: the
    summary written to the JSON (p50 / p95 in ms of the call and of each stage)."""
    return measure_many(frame_path, repeats, threads, [weights], config)[0]


def _print(summary: dict, title: str) -> None:
    print(f"{title}: depth frame -> MAP grasp, {summary['repeats']} runs, {summary['torch_threads']} torch threads")
    for k, v in summary["stages_ms"].items():
        print(f"  {k:<20} p50 {v['p50']:8.1f} ms   p95 {v['p95']:8.1f} ms")
    print(f"  {'plan() total':<20} p50 {summary['total_ms']['p50']:8.1f} ms   p95 {summary['total_ms']['p95']:8.1f} ms")
    print(f"  gHMC: {summary['ghmc_ms_per_transition_p50']:.2f} ms per transition ({summary['ghmc_chains']} chains, "
          f"L = {summary['ghmc_leapfrog_steps']}); peak RSS {summary['peak_rss_mb']:.0f} MB")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frame", type=Path, default=None,
                        help=f"an .npz with depth_mm, K, T_WC, T_WS (default: the repository's {FIXTURE})")
    parser.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS_DIR)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--threads", type=int, default=2, help="torch intra-op threads (default 2: this machine)")
    parser.add_argument("--map-only", action="store_true", help="no posterior sampling (posterior_chains = 0)")
    parser.add_argument("--num-samples", type=int, default=None,
                        help="posterior samples, as a request's num_samples (default: PlanConfig's 32 chains = 320)")
    parser.add_argument("--baseline", type=Path, default=None,
                        help="another weights directory, measured in the same run for a side-by-side ratio")
    parser.add_argument("--baseline-autograd", action="store_true",
                        help="the same weights with autograd's gradients (PlanConfig.analytic_gradients = False), "
                             "measured in the same run for a side-by-side ratio")
    parser.add_argument("--out", type=Path, default=Path("runs/bench/plan_latency.json"))
    args = parser.parse_args(argv)
    frame_path = args.frame or default_frame()
    if frame_path is None or not frame_path.is_file():
        parser.error(f"no frame: {args.frame or FIXTURE} not found (run from the repository root, set "
                     "BAYESGRASP_ROOT, or pass --frame PATH to an .npz with depth_mm, K, T_WC, T_WS)")
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    if args.num_samples is not None and (args.num_samples < 0 or args.map_only):
        parser.error("--num-samples must be >= 0 and is not taken with --map-only")
    if args.baseline is not None and args.baseline_autograd:
        parser.error("give --baseline DIR or --baseline-autograd, not both")
    config = PlanConfig()
    if args.map_only or args.num_samples is not None:
        config.set_num_samples(0 if args.map_only else args.num_samples)
    weights, configs, baseline = [args.weights], [config], None
    if args.baseline is not None:
        weights, configs, baseline = [args.weights, args.baseline], [config, replace(config)], str(args.baseline)
    elif args.baseline_autograd:
        weights, configs = [args.weights] * 2, [config, replace(config, analytic_gradients=False)]
        baseline = f"{args.weights} with autograd's gradients (PlanConfig.analytic_gradients = False)"
    summaries = measure_many(frame_path, args.repeats, args.threads, weights, configs=configs)
    summary = {**summaries[0], "weights": str(args.weights), "date": datetime.date.today().isoformat(),
               "machine": machine_description(), "analytic_gradients": config.analytic_gradients}
    _print(summaries[0], f"plan() with {args.weights}")
    if baseline is not None:
        _print(summaries[1], f"plan() with the baseline {baseline}")
        f2m = [s["stages_ms"]["frame_to_map"]["p50"] for s in summaries]
        summary["comparison"] = {"baseline": baseline, "baseline_summary": summaries[1],
                                 "frame_to_map_p50_ratio": f2m[0] / f2m[1],
                                 "total_p50_ratio": summaries[0]["total_ms"]["p50"] / summaries[1]["total_ms"]["p50"]}
        print(f"frame -> MAP p50: {f2m[0]:.1f} ms vs {f2m[1]:.1f} ms for the baseline "
              f"({summary['comparison']['frame_to_map_p50_ratio']:.2f}x); whole plan() "
              f"{summary['comparison']['total_p50_ratio']:.2f}x")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
