"""Benchmark: depth frame -> MAP grasp, per stage, on this CPU, and peak memory (the learned-posterior issue's §8).

``python -m bayesgrasp_core.benchmarks.plan_latency [--frame FRAME.npz] [--repeats 20] [--threads 2]``

Runs ``plan()`` with the shipped weights and the default PlanConfig on one 640x480 frame ``repeats`` times (after
one warm-up run) with ``threads`` torch threads and prints p50 / p95 per stage: segmentation, cloud, encoding,
prior sampling (box HMC), MAP, ``frame_to_map`` (their sum: the MAP needs no gHMC; issue 15's "plan() alone to the
MAP"), posterior sampling (gHMC, after the MAP) and the whole call; the time per gHMC transition; and the peak
resident memory of the process (``ru_maxrss``, which includes torch and the models). Writes a JSON beside the
printout.

The frame is an ``.npz`` with ``depth_mm`` (H, W) uint16, ``K`` (3, 3), ``T_WC`` and ``T_WS`` (4, 4) (what
``sim_bridge`` writes). Without ``--frame`` it is the repository's ``tests/fixtures/scene_test_seed0.npz``, looked up
in the current directory, beside this source tree (an editable install) and under ``$BAYESGRASP_ROOT``; where none
exists (an installed wheel outside the repository) the command says so and asks for ``--frame``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np
import torch

from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels, PlanConfig, plan

__all__ = ["FIXTURE", "default_frame", "measure", "main"]

FIXTURE = Path("tests") / "fixtures" / "scene_test_seed0.npz"
"""The repository's test frame, relative to the repository root."""


def default_frame() -> Path | None:
    """The repository's fixture frame (module docstring), or None where it cannot be found."""
    roots = [Path.cwd(), Path(__file__).resolve().parents[4]]  # src/bayesgrasp_core/benchmarks -> the repository
    if os.environ.get("BAYESGRASP_ROOT"):
        roots.insert(0, Path(os.environ["BAYESGRASP_ROOT"]))
    return next((root / FIXTURE for root in roots if (root / FIXTURE).is_file()), None)


def measure(frame_path: Path, repeats: int, threads: int, weights: Path = DEFAULT_WEIGHTS_DIR,
            config: PlanConfig | None = None) -> dict:
    """plan() on the frame repeats times (seeds 0..repeats-1) after one warm-up with `threads` torch threads: the
    summary written to the JSON (p50 / p95 in ms of the call and of each stage)."""
    torch.set_num_threads(threads)
    frame = np.load(frame_path)
    depth = frame["depth_mm"].astype(np.float32) / 1000.0
    models = GraspModels.load(weights)
    cfg = config if config is not None else PlanConfig()
    plan(depth, frame["K"], frame["T_WC"], frame["T_WS"], models, cfg)  # warm-up
    totals, stages = [], {}
    for r in range(repeats):
        cfg.seed = r
        t0 = time.perf_counter()
        result = plan(depth, frame["K"], frame["T_WC"], frame["T_WS"], models, cfg)
        totals.append(1000.0 * (time.perf_counter() - t0))
        for k, v in result.timings_ms.items():
            stages.setdefault(k, []).append(v)
    transitions = cfg.posterior_hmc.num_transitions
    stages.setdefault("posterior_sampling", [0.0])
    pct = lambda v: {"p50": float(np.percentile(v, 50)), "p95": float(np.percentile(v, 95))}  # noqa: E731
    return {
        "frame": str(frame_path), "torch_threads": torch.get_num_threads(), "repeats": repeats,
        "total_ms": pct(totals), "stages_ms": {k: pct(v) for k, v in stages.items()},
        "ghmc_ms_per_transition_p50": float(np.percentile(stages["posterior_sampling"], 50)) / transitions,
        "ghmc_chains": cfg.posterior_chains, "ghmc_leapfrog_steps": cfg.posterior_hmc.num_steps,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "load_average_1_5_15": list(os.getloadavg()), "OMP_WAIT_POLICY": os.environ.get("OMP_WAIT_POLICY", ""),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frame", type=Path, default=None,
                        help=f"an .npz with depth_mm, K, T_WC, T_WS (default: the repository's {FIXTURE})")
    parser.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS_DIR)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--threads", type=int, default=2, help="torch intra-op threads (default 2: this machine)")
    parser.add_argument("--map-only", action="store_true", help="no posterior sampling (posterior_chains = 0)")
    parser.add_argument("--out", type=Path, default=Path("runs/bench/plan_latency.json"))
    args = parser.parse_args(argv)
    frame_path = args.frame or default_frame()
    if frame_path is None or not frame_path.is_file():
        parser.error(f"no frame: {args.frame or FIXTURE} not found (run from the repository root, set "
                     "BAYESGRASP_ROOT, or pass --frame PATH to an .npz with depth_mm, K, T_WC, T_WS)")
    summary = measure(frame_path, args.repeats, args.threads, args.weights,
                      PlanConfig(posterior_chains=0) if args.map_only else None)
    print(f"plan(): depth frame -> MAP grasp, {args.repeats} runs, {summary['torch_threads']} torch threads")
    for k, v in summary["stages_ms"].items():
        print(f"  {k:<20} p50 {v['p50']:8.1f} ms   p95 {v['p95']:8.1f} ms")
    print(f"  {'plan() total':<20} p50 {summary['total_ms']['p50']:8.1f} ms   p95 {summary['total_ms']['p95']:8.1f} ms")
    print(f"  gHMC: {summary['ghmc_ms_per_transition_p50']:.2f} ms per transition ({summary['ghmc_chains']} chains, "
          f"L = {summary['ghmc_leapfrog_steps']}); peak RSS {summary['peak_rss_mb']:.0f} MB")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
