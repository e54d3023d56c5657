r"""What the served depth-scale correction costs per frame, and what looking at every second pixel changes
(:mod:`bayesgrasp_core.depth_scale`, ``TableScaleConfig.pixel_stride``).

``python -m bayesgrasp_core.benchmarks.table_scale_cost --data data/test_v2 --out docs/benchmarks/table_scale_cost.json``

On a data set's frames (the data engine's noisy depth in millimetres and the simulator's object masks), the frame's
scale g read off its table pixels with every pixel looked at (stride 1) and with the served stride, and the wall time
of :func:`~bayesgrasp_core.depth_scale.table_depth_scale` for each (median and 95th percentile over
``--repeats`` calls a frame). The figures: the largest |g_served - g_all| over the frames (a depth at 0.6 m moves by
0.6 m times it) beside the spread of g itself, and the times. A benchmark, not a test: the machine's load moves the
times; the JSON names the machine and the date.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bayesgrasp_core.benchmarks.plan_latency import p50_p95
from bayesgrasp_core.depth_scale import TableScaleConfig, table_depth_scale
from bayesgrasp_core.frame_errors import PerceptionError
from bayesgrasp_core.train.common import MM, save_measurement

__all__ = ["measure", "render", "main"]

MS = 1000.0


def _timed(args: tuple, config: TableScaleConfig, repeats: int) -> tuple[float, list[float]]:
    """table_depth_scale(*args, config) called ``repeats`` times: its scale and each call's wall time (ms)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        scale = table_depth_scale(*args, config)
        times.append(MS * (time.perf_counter() - t0))
    return scale, times


def measure(data: Path, repeats: int, config: TableScaleConfig | None = None) -> dict:
    """The figures of the module docstring over every frame of the data set's shards. Raises FileNotFoundError
    without shards."""
    served = config if config is not None else TableScaleConfig()
    every = replace(served, pixel_stride=1)
    shards = sorted(data.glob("shard_*.npz"))
    if not shards:
        raise FileNotFoundError(f"{data}: no shard_*.npz")
    settings = {"served": served, "all": every}
    scales: dict[str, list[float]] = {name: [] for name in settings}
    times_ms: dict[str, list[float]] = {name: [] for name in settings}
    skipped = 0
    for path in tqdm(shards, desc="table scale cost", unit="shard"):
        with np.load(path) as shard:
            arrays = {k: shard[k] for k in ("depth_mm", "mask", "K", "T_WC", "T_WS")}
        for s in range(len(arrays["depth_mm"])):
            depth_m = arrays["depth_mm"][s].astype(np.float32) * np.float32(MM)
            args = (depth_m, arrays["mask"][s], arrays["K"][s], arrays["T_WC"][s], arrays["T_WS"][s])
            try:
                runs = {name: _timed(args, cfg, repeats) for name, cfg in settings.items()}
            except PerceptionError:
                skipped += 1
                continue
            for name, (scale, ms) in runs.items():
                scales[name].append(scale)
                times_ms[name] += ms
    g_served, g_all = np.array(scales["served"]), np.array(scales["all"])
    return {"data": str(data), "frames": int(len(g_all)), "frames_without_table": skipped, "repeats": repeats,
            "pixel_stride": served.pixel_stride, "max_abs_scale_difference": float(np.max(np.abs(g_served - g_all))),
            "scale_std": float(np.std(g_all)),
            "ms": {name: p50_p95(t) for name, t in times_ms.items()}}


def render(result: dict) -> list[str]:
    """Markdown lines: the measurement line and one row per setting."""
    lines = [f"Measured {result['date']} on {result['machine']}: `table_depth_scale` on the {result['frames']} frames "
             f"of `{result['data']}` ({result['repeats']} calls a frame; `python -m "
             f"bayesgrasp_core.benchmarks.table_scale_cost`). One pixel in {result['pixel_stride']} along rows and "
             f"columns against every pixel: the scales differ by at most "
             f"{result['max_abs_scale_difference']:.1e} (the scales spread by {result['scale_std']:.3f}).", "",
             "| pixels looked at | ms p50 | ms p95 |", "|---|---|---|"]
    for name, label in (("all", "every pixel"),
                        ("served", f"one in {result['pixel_stride']} along rows and columns (served)")):
        lines.append(f"| {label} | {result['ms'][name]['p50']:.1f} | {result['ms'][name]['p95']:.1f} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, required=True, help="a data-engine directory (depth_mm and mask)")
    parser.add_argument("--out", type=Path, required=True, help="the JSON to write")
    parser.add_argument("--repeats", type=int, default=5, help="timed calls per frame and setting")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    try:
        fields = measure(args.data, args.repeats)
    except FileNotFoundError as err:
        parser.error(str(err))
    save_measurement(args.out, fields, render)
    return 0


if __name__ == "__main__":
    sys.exit(main())
