"""The data engine's figures in one JSON: ``python -m sim_bridge.sim.data_engine_bench --out docs/benchmarks/data_engine.json``.

Measured in one run, side by side on the same machine:

* **throughput** of the engine as shipped (fast labels, the proposal mix, ``--scenes`` scenes of
  ``grasps_per_scene`` trials, ``--workers`` processes), and of the same engine with the full dynamic trial for
  every grasp (``--dynamic-scenes`` scenes, the labels of the original generator): trials/s, scenes/s, and trials per
  worker CPU-second (what the engine costs whatever else the machine does; the load average is recorded too);
* a **profile** of one worker (cProfile over ``--profile-scenes`` scenes in this process): where the time goes;
* from ``docs/benchmarks/label_agreement.json`` (``python -m sim_bridge.sim.label_agreement``): the agreement of
  the fast labels with the dynamic trial, the confusion matrix, the flip rate of the dynamic trial;
* from a generated data set's ``manifest.json`` (``--dataset``, e.g. data/train_v2): its size, wall time, throughput,
  positive fraction and success rate per proposal.
"""

from __future__ import annotations

import argparse
import cProfile
import datetime
import json
import os
import pstats
import sys
import tempfile
import time
from pathlib import Path

from bayesgrasp_core.benchmarks.machine import machine_description
from sim_bridge.sim.datagen import DataConfig, generate, generate_scene
from sim_bridge.sim.world import SceneConfig, SimWorld

__all__ = ["measure_throughput", "profile_worker", "render_tables", "update_doc", "main"]

PHASES = {
    ("scene_building.py", "new_scene"): "build and settle the scene (protocol)",
    ("world.py", "settle"): "settling (all, incl. the engine's extra settling)",
    ("world.py", "render_depth"): "render frames (observation + informed top view)",
    ("scene_geometry.py", "occupancy_S"): "occupancy labels",
    ("proposals.py", "draw_grasps"): "draw proposals",
    ("fastlabel.py", "run"): "label the trials (all paths)",
    ("fastlabel.py", "_close_and_lift"): "  of which: the fast dynamic close and lift",
    ("gripper.py", "execute"): "  of which: full dynamic trials (borderline band)",
    ("fastlabel.py", "_sweep"): "  of which: the geometric sweep",
}
"""Cumulative time of these functions (file, name) as shares of one worker's wall time."""

DOC_BEGIN, DOC_END = "<!-- data_engine_figures:begin -->", "<!-- data_engine_figures:end -->"
"""The generated part of docs/data_engine.md lies between these markers (tests check it matches the JSON)."""


def measure_throughput(cfg: DataConfig, scenes: int, workers: int, engine: str = "process") -> dict:
    """Generate `scenes` scenes into a temporary directory; the run's figures (and the label statistics)."""
    with tempfile.TemporaryDirectory(prefix="bayesgrasp_bench_") as tmp:
        load0 = os.getloadavg()[0]
        manifest = generate(Path(tmp), scenes, cfg, workers, show_progress=False, engine=engine)
        load1 = os.getloadavg()[0]
    run = manifest["this_run"]
    return {"engine": engine, "workers": workers, "scenes": run["scenes"], "trials": run["grasp_trials"],
            "wall_s": run["wall_s"], "trials_per_s": run["grasp_trials_per_s"], "scenes_per_s": run["scenes_per_s"],
            "trials_per_worker_cpu_s": run["grasp_trials_per_worker_cpu_s"], "load_average_1min": [load0, load1],
            "labels": cfg.labels, "grasps_per_scene": cfg.grasps_per_scene, **manifest["totals"]}


def profile_worker(cfg: DataConfig, scenes: int, seed: int, top: int = 12) -> dict:
    """cProfile of generate_scene over `scenes` scenes in this process, after one scene of warm-up (the per-process
    caches a long run fills once: mesh parsing, the object set): the top functions by own time, and phase shares."""
    world = SimWorld(seed=cfg.seed)
    generate_scene(world, cfg, seed - 1)
    profiler = cProfile.Profile()
    try:
        t0 = time.perf_counter()
        profiler.enable()
        for k in range(scenes):
            generate_scene(world, cfg, seed + k)
        profiler.disable()
        wall = time.perf_counter() - t0
    finally:
        world.close()
    stats = pstats.Stats(profiler)
    rows = sorted(((v[2], f"{Path(k[0]).name}:{k[1]}({k[2]})", v[1]) for k, v in stats.stats.items()), reverse=True)
    phases = {}
    for (path, _, name), v in stats.stats.items():
        label = PHASES.get((Path(path).name, name))
        if label is not None:
            phases[label] = phases.get(label, 0.0) + v[3]
    return {"scenes": scenes, "trials": scenes * cfg.grasps_per_scene, "wall_s": wall,
            "ms_per_trial": 1000.0 * wall / (scenes * cfg.grasps_per_scene),
            "phases_share": {k: phases[k] / wall for k in dict.fromkeys(PHASES.values()) if k in phases},
            "top_own_time": [{"function": name, "own_s": own, "share": own / wall, "calls": calls}
                             for own, name, calls in rows[:top]]}


def render_tables(result: dict, agreement: dict | None) -> str:
    """Markdown of the committed figures: throughput, the label paths, the confusion matrix, per-proposal success."""
    fast, dyn = result["fast"], result["dynamic_baseline"]
    lines = [f"Measured {result['date']} on {result['machine']} (`python -m sim_bridge.sim.data_engine_bench`).", "",
             "| labels | trials/s | scenes/s | trials per worker CPU-s | trials | workers |", "|---|---|---|---|---|---|"]
    for name, run in (("fast (shipped)", fast), ("dynamic trial (before)", dyn)):
        lines.append(f"| {name} | {run['trials_per_s']:.1f} | {run['scenes_per_s']:.2f} | "
                     f"{run['trials_per_worker_cpu_s']:.1f} | {run['trials']} | {run['workers']} |")
    lines += ["", f"Speed-up: {result['speedup_trials_per_s']:.2f}x in trials/s, {result['speedup_per_worker_cpu_s']:.2f}x "
              f"per worker CPU-second. Positives: {100 * result['positive_fraction']:.1f} % of the trials.", "",
              "| proposal | success rate % |", "|---|---|"]
    lines += [f"| {k} | {100 * v:.1f} |" for k, v in result["per_proposal_success"].items()]
    if agreement is not None:
        outcomes = list(agreement["confusion_matrix"]["counts"])
        lines += ["", f"Agreement of the fast label with the full dynamic trial on {agreement['trials']} trials "
                  f"({agreement['scenes']} training scenes, {agreement['date']}): **{100 * agreement['fast_label_agreement']:.2f} %** "
                  f"of outcomes, {100 * agreement['success_label_agreement']:.2f} % of success/failure labels; the dynamic "
                  f"trial re-run from the same snapshot flips {agreement['label_flips']} of {agreement['trials']} "
                  f"({100 * agreement['label_flip_rate']:.2f} %).", "",
                  "| dynamic \\ fast | " + " | ".join(outcomes) + " | agreement % |", "|---" * (len(outcomes) + 2) + "|"]
        for o in outcomes:
            row = agreement["confusion_matrix"]["counts"][o]
            share = agreement["per_class"][o]["agreement"]
            lines.append(f"| {o} | " + " | ".join(str(row[p]) for p in outcomes) + f" | {'-' if share is None else f'{100 * share:.1f}'} |")
        lines += ["", "| label path | trials | agreement % | mean ms |", "|---|---|---|---|"]
        lines += [f"| {p} | {v['trials']} | {100 * v['agreement']:.1f} | {v['mean_ms']:.1f} |" for p, v in agreement["per_path"].items()]
    lines += ["", f"Profile of one worker ({result['profile']['ms_per_trial']:.1f} ms per trial, everything included):", "",
              "| phase | share of wall time |", "|---|---|"]
    shares = result["profile"]["phases_share"]
    lines += [f"| {k} | {100 * shares[k]:.1f} % |" for k in dict.fromkeys(PHASES.values()) if k in shares]
    lines += ["", "| function (own time) | share of wall time | calls |", "|---|---|---|"]
    lines += [f"| `{r['function']}` | {100 * r['share']:.1f} % | {r['calls']} |" for r in result["profile"]["top_own_time"][:8]]
    return "\n".join(lines)


def update_doc(doc: Path, result: dict, agreement: dict | None) -> None:
    """Replace the generated section of doc with the tables of result."""
    text = doc.read_text()
    head, _, rest = text.partition(DOC_BEGIN)
    _, _, tail = rest.partition(DOC_END)
    doc.write_text(f"{head}{DOC_BEGIN}\n{render_tables(result, agreement)}\n{DOC_END}{tail}")


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description="The data engine's measured figures (JSON).")
    parser.add_argument("--scenes", type=int, default=96, help="scenes for the fast engine's throughput")
    parser.add_argument("--dynamic-scenes", type=int, default=6, help="scenes for the dynamic-label baseline")
    parser.add_argument("--profile-scenes", type=int, default=4)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--grasps-per-scene", type=int, default=DataConfig.grasps_per_scene)
    parser.add_argument("--seed", type=int, default=940000)
    parser.add_argument("--objects", default="train+procedural")
    parser.add_argument("--agreement", type=Path, default=Path("docs/benchmarks/label_agreement.json"))
    parser.add_argument("--dataset", type=Path, default=None, help="a generated data set whose manifest to include")
    parser.add_argument("--out", type=Path, default=Path("docs/benchmarks/data_engine.json"))
    parser.add_argument("--doc", type=Path, default=Path("docs/data_engine.md"), help="doc whose tables to regenerate")
    parser.add_argument("--render-only", action="store_true", help="regenerate the doc's tables from --out, measure nothing")
    args = parser.parse_args(argv)
    agreement = json.loads(args.agreement.read_text()) if args.agreement.is_file() else None
    if args.render_only:
        update_doc(args.doc, json.loads(args.out.read_text()), agreement)
        print(f"tables of {args.doc} regenerated from {args.out}")
        return 0
    cfg = DataConfig(scene=SceneConfig(object_set=args.objects), seed=args.seed, grasps_per_scene=args.grasps_per_scene)
    fast = measure_throughput(cfg, args.scenes, args.workers)
    print(f"fast labels: {fast['trials_per_s']:.1f} trials/s, {fast['scenes_per_s']:.2f} scenes/s "
          f"({fast['trials']} trials, {args.workers} workers; {fast['trials_per_worker_cpu_s']:.1f} trials per worker "
          f"CPU-s; load {fast['load_average_1min'][0]:.1f} -> {fast['load_average_1min'][1]:.1f})", flush=True)
    dynamic_cfg = DataConfig(scene=cfg.scene, labels="dynamic", seed=args.seed + 10_000,
                             grasps_per_scene=args.grasps_per_scene)
    dynamic = measure_throughput(dynamic_cfg, args.dynamic_scenes, args.workers)
    print(f"dynamic labels: {dynamic['trials_per_s']:.1f} trials/s ({dynamic['trials']} trials): fast/dynamic "
          f"{fast['trials_per_s'] / dynamic['trials_per_s']:.2f}x", flush=True)
    profile = profile_worker(cfg, args.profile_scenes, args.seed + 20_000)
    result = {
        "date": datetime.date.today().isoformat(), "machine": machine_description(),
        "trials_per_s": fast["trials_per_s"], "scenes_per_s": fast["scenes_per_s"], "workers": args.workers,
        "engine": fast["engine"], "positive_fraction": fast["positive_fraction"],
        "per_proposal_success": {k: v["success_rate"] for k, v in fast["per_proposal_success"].items()},
        "fast": fast, "dynamic_baseline": dynamic,
        "speedup_trials_per_s": fast["trials_per_s"] / dynamic["trials_per_s"],
        "speedup_per_worker_cpu_s": fast["trials_per_worker_cpu_s"] / dynamic["trials_per_worker_cpu_s"],
        "profile": profile,
    }
    if agreement is not None:
        result.update(fast_label_agreement=agreement["fast_label_agreement"],
                      success_label_agreement=agreement["success_label_agreement"],
                      label_flip_rate=agreement["label_flip_rate"], confusion_matrix=agreement["confusion_matrix"],
                      agreement_source={"file": str(args.agreement), "trials": agreement["trials"],
                                        "date": agreement.get("date")})
    if args.dataset is not None and (args.dataset / "manifest.json").is_file():
        m = json.loads((args.dataset / "manifest.json").read_text())
        result["dataset"] = {"path": str(args.dataset), "scenes": m["num_scenes"], "objects": m["config"]["scene"]["object_set"],
                             "last_run": m.get("this_run"), "totals": m.get("totals"), "bytes_per_scene": m.get("bytes_per_scene")}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    if args.doc.is_file():
        update_doc(args.doc, result, agreement)
    print(f"profile: {profile['ms_per_trial']:.1f} ms per trial in one worker; top: "
          + ", ".join(f"{r['function']} {100 * r['share']:.0f} %" for r in profile["top_own_time"][:4]))
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
