"""The grasp service's latency alone (issue 15): ``docs/benchmarks/latency.json`` and ``latency.png``.

``python -m bayesgrasp_ros.bench_latency [--requests 100] [--input cloud] [--out docs/benchmarks]``
(``ros2 run bayesgrasp_ros bench_latency`` is the same.)

The set-up of :mod:`bayesgrasp_ros.bench_ros` (a live camera stand-in at 15 Hz, ``segmentation_node``,
``infer_node`` on its object cloud or, with ``--input mask``, on depth + mask), measured in this order:

1. ``requests`` sequential ``map_only`` requests, then ``requests`` default requests (``num_samples`` = the node's
   320), each after ``warmup`` map_only requests; every request asks for a frame received after it (the default);
2. ``clients`` concurrent clients x ``requests_per_client`` map_only requests (lost = not answered within the
   timeout + 20 s; the fraction answered from a shared plan);
3. the topic path: infer_node restarted with ``continuous:=true`` (MAP only), frame stamp -> ``/bayesgrasp/grasp``
   arrival for ``topic_frames`` grasps;
4. after the nodes are down, ``plan()`` alone on the repository's fixture frame with 2 torch threads (and with 1),
   :func:`bayesgrasp_core.benchmarks.plan_latency.measure`: ``frame_to_map`` is the figure.

Writes ``latency.json`` (the keys of issue 15: ``map_only_p50_ms``, ``map_only_p95_ms``, ``default_p50_ms``,
``default_p95_ms``, ``topic_p50_ms``, ``concurrent_p50_ms``, ``concurrent_lost``, ``plan_alone_map_p50_ms``,
``date``, ``machine``; the machine's load average before and after, and the details) and ``latency.png`` (a
histogram of the round trips per mode). Latency figures are only as good as the machine is quiet: the JSON says
what the load was. About 4-6 minutes on an idle 2-core machine.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import rclpy

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.benchmarks.plan_latency import default_frame
from bayesgrasp_ros.bench_ros import (RosBenchConfig, _Client, _find_bag, _latency, _percentiles, _start, _stop,
                                      concurrent_clients)

__all__ = ["run_latency", "main"]

TARGETS_MS = {"map_only_p50_ms": 200.0, "map_only_p95_ms": 400.0, "default_p50_ms": 600.0, "default_p95_ms": 1000.0,
              "topic_p50_ms": 200.0, "concurrent_p50_ms": 1000.0, "plan_alone_map_p50_ms": 80.0}
"""Issue 15's targets, for the printout and the JSON."""
WARMUP_REQUESTS = 10
PLAN_ALONE_REPEATS = 30
PLAN_ALONE_TIMEOUT_S = 300.0


def _service_runs(client: _Client, cfg: RosBenchConfig, result: dict, out: Path) -> None:
    for _ in range(WARMUP_REQUESTS):
        client.call(0, True, cfg.timeout_s)
    for mode, map_only in (("map_only", True), ("default", False)):
        result[f"service_{mode}"] = _latency([client.call(0, map_only, cfg.timeout_s) for _ in range(cfg.requests)])
    result["concurrent"] = concurrent_clients(client, cfg)


def run_latency(cfg: RosBenchConfig, out: Path) -> dict:
    """Bring the stand-in and the nodes up, measure 1-3 of the module docstring, tear down; the raw results."""
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    camera = _start(["play_bag", "--bag", str(cfg.bag or _find_bag()), "--loop", "0", "--restamp", "--period",
                     str(1.0 / cfg.camera_rate_hz)], out / "camera.log", env)
    procs = [camera, _start(["segmentation_node"], out / "segmentation_node.log", env),
             _start(cfg.infer_args(), out / "infer_node.log", env)]
    result: dict = {"config": {k: str(v) for k, v in cfg.__dict__.items()}}
    owned = not rclpy.ok()
    if owned:
        rclpy.init()
    client = _Client(max(1, cfg.clients))
    try:
        if not client.wait_ready(cfg.start_timeout_s):
            raise RuntimeError(f"infer_node did not serve within {cfg.start_timeout_s:.0f} s (see {out}/infer_node.log)")
        _service_runs(client, cfg, result, out)
        _stop(procs.pop())
        procs.append(_start(cfg.infer_args() + ["-p", "continuous:=true", "-p", "num_samples:=0"],
                            out / "infer_node_continuous.log", env))
        client.grasps.clear()
        deadline = time.monotonic() + cfg.start_timeout_s + cfg.topic_frames
        while len(client.grasps) < cfg.topic_frames + 5 and time.monotonic() < deadline and procs[-1].poll() is None:
            time.sleep(0.05)
        result["topic_frame_to_grasp_ms"] = _percentiles(
            [1000.0 * (received - stamp) for received, stamp in client.grasps[5:]])  # the first ones: warm-up
    finally:
        client.close()
        if owned:
            rclpy.shutdown()
        for p in procs:
            _stop(p)
    return result


def _plan_alone(frame: Path, threads: int, logs: Path) -> dict:
    """plan_latency --map-only in a fresh process (torch's thread pool is set before its first use there)."""
    out = logs / f"plan_latency_{threads}_threads.json"
    subprocess.run([sys.executable, "-m", "bayesgrasp_core.benchmarks.plan_latency", "--frame", str(frame),
                    "--threads", str(threads), "--repeats", str(PLAN_ALONE_REPEATS), "--map-only", "--out", str(out)],
                   check=True, stdout=subprocess.DEVNULL, timeout=PLAN_ALONE_TIMEOUT_S)
    return json.loads(out.read_text())


def _histogram(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    modes = {"map_only": result["service_map_only"]["round_trips_ms"],
             "default": result["service_default"]["round_trips_ms"],
             "concurrent (10 clients)": result["concurrent"]["round_trips_ms"]}
    fig, axes = plt.subplots(1, len(modes), figsize=(13, 3.6))
    for ax, (name, values) in zip(axes, modes.items()):
        ax.hist(values, bins=30, color="tab:blue", alpha=0.8)
        for q, style in ((50, "-"), (95, "--")):
            if values:
                v = float(np.percentile(values, q))  # as the JSON's figures
                ax.axvline(v, color="k", linestyle=style, label=f"p{q} {v:.0f} ms")
        ax.set_title(f"RequestGrasp {name}, n = {len(values)}", fontsize=10)
        ax.set_xlabel("round trip (ms)")
        ax.legend()
    axes[0].set_ylabel("requests")
    load = result.get("load_average_1_5_15_before")
    if load:
        fig.suptitle(f"load average before the run {load[0]:.1f} (1 min) on {os.cpu_count()} cores", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=100, help="sequential requests per mode")
    parser.add_argument("--topic-frames", type=int, default=100)
    parser.add_argument("--clients", type=int, default=10)
    parser.add_argument("--requests-per-client", type=int, default=20)
    parser.add_argument("--input", choices=("cloud", "mask"), default="cloud")
    parser.add_argument("--out", type=Path, default=Path("docs/benchmarks"))
    parser.add_argument("--logs", type=Path, default=Path("runs/latency/ros"))
    args = parser.parse_args(argv)
    frame = default_frame()
    if frame is None:
        parser.error("the fixture frame tests/fixtures/scene_test_seed0.npz was not found (set BAYESGRASP_ROOT)")
    cfg = RosBenchConfig(requests=args.requests, topic_frames=args.topic_frames, clients=args.clients,
                         requests_per_client=args.requests_per_client, input=args.input)
    load_before = list(os.getloadavg())
    raw = run_latency(cfg, args.logs)
    raw["load_average_1_5_15_before"] = load_before
    raw["plan_alone"] = {str(t): _plan_alone(frame, t, args.logs) for t in (2, 1)}
    stat = lambda section, q: raw[section]["round_trip_ms"].get(q)  # noqa: E731
    figures = {
        "map_only_p50_ms": stat("service_map_only", "p50"), "map_only_p95_ms": stat("service_map_only", "p95"),
        "default_p50_ms": stat("service_default", "p50"), "default_p95_ms": stat("service_default", "p95"),
        "topic_p50_ms": raw["topic_frame_to_grasp_ms"].get("p50"),
        "concurrent_p50_ms": raw["concurrent"]["round_trip_ms"].get("p50"),
        "concurrent_lost": raw["concurrent"]["lost"],
        "plan_alone_map_p50_ms": raw["plan_alone"]["2"]["stages_ms"]["frame_to_map"]["p50"],
    }
    report = {**figures, "date": dt.date.today().isoformat(), "machine": machine_description(),
              "load_average_1_5_15_before": load_before, "load_average_1_5_15_after": list(os.getloadavg()),
              "command": "python -m bayesgrasp_ros.bench_latency " + " ".join(argv if argv is not None else sys.argv[1:]),
              "input": args.input, "targets_ms": TARGETS_MS,
              "met": {k: figures[k] is not None and figures[k] <= v for k, v in TARGETS_MS.items()},
              "details": raw}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "latency.json").write_text(json.dumps(report, indent=2))
    _histogram(raw, args.out / "latency.png")
    for k, v in figures.items():
        print(f"{k:<24} {v if v is None or isinstance(v, int) else round(v, 1)}"
              + (f"   target <= {TARGETS_MS[k]:.0f}" if k in TARGETS_MS else ""))
    print(f"load average before {load_before}, after {report['load_average_1_5_15_after']}; wrote "
          f"{args.out / 'latency.json'} and {args.out / 'latency.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
