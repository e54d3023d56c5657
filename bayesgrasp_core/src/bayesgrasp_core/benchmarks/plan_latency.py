"""Benchmark: depth frame -> MAP grasp, per stage, on this CPU, and peak memory (the learned-posterior issue's §8).

``python -m bayesgrasp_core.benchmarks.plan_latency [--frame tests/fixtures/scene_test_seed0.npz] [--repeats 20]``

Runs ``plan()`` with the shipped weights and the default PlanConfig on one 640x480 frame ``repeats`` times (after
one warm-up run) and prints p50 / p95 per stage: segmentation, cloud, encoding, prior sampling (box HMC), MAP,
``frame_to_map`` (their sum: the MAP needs no gHMC), posterior sampling (gHMC, after the MAP) and the whole call; the
time per gHMC transition; and the peak resident memory of the process (``ru_maxrss``, which includes torch and the
models). Writes a JSON beside the printout.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

import numpy as np
import torch

from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels, PlanConfig, plan

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frame", type=Path, default=Path("tests/fixtures/scene_test_seed0.npz"))
    parser.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS_DIR)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--out", type=Path, default=Path("runs/bench/plan_latency.json"))
    args = parser.parse_args(argv)
    frame = np.load(args.frame)
    depth = frame["depth_mm"].astype(np.float32) / 1000.0
    models = GraspModels.load(args.weights)
    cfg = PlanConfig()
    plan(depth, frame["K"], frame["T_WC"], frame["T_WS"], models, cfg)  # warm-up
    totals, stages = [], {}
    for r in range(args.repeats):
        cfg.seed = r
        t0 = time.perf_counter()
        result = plan(depth, frame["K"], frame["T_WC"], frame["T_WS"], models, cfg)
        totals.append(1000.0 * (time.perf_counter() - t0))
        for k, v in result.timings_ms.items():
            stages.setdefault(k, []).append(v)
    transitions = cfg.posterior_hmc.num_transitions
    summary = {
        "torch_threads": torch.get_num_threads(), "repeats": args.repeats,
        "total_ms": {"p50": float(np.percentile(totals, 50)), "p95": float(np.percentile(totals, 95))},
        "stages_ms": {k: {"p50": float(np.percentile(v, 50)), "p95": float(np.percentile(v, 95))} for k, v in stages.items()},
        "ghmc_ms_per_transition_p50": float(np.percentile(stages["posterior_sampling"], 50)) / transitions,
        "ghmc_chains": cfg.posterior_chains, "ghmc_leapfrog_steps": cfg.posterior_hmc.num_steps,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }
    print(f"plan(): depth frame -> MAP grasp, {args.repeats} runs, {torch.get_num_threads()} torch threads")
    for k, v in summary["stages_ms"].items():
        print(f"  {k:<20} p50 {v['p50']:8.1f} ms   p95 {v['p95']:8.1f} ms")
    print(f"  {'plan() total':<20} p50 {summary['total_ms']['p50']:8.1f} ms   p95 {summary['total_ms']['p95']:8.1f} ms")
    print(f"  gHMC: {summary['ghmc_ms_per_transition_p50']:.2f} ms per transition ({cfg.posterior_chains} chains, "
          f"L = {cfg.posterior_hmc.num_steps}); peak RSS {summary['peak_rss_mb']:.0f} MB")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
