"""``ros2 run sim_bridge report``: the benchmark report (markdown + JSON + PNG) from runs it makes itself.

(Also ``python -m sim_bridge.report``.) It lives on the simulation side because it runs the simulator: the product
package ``bayesgrasp_ros`` never imports ``sim_bridge`` (tests/test_dependencies.py checks that), while this report
uses both.

1. Clutter removal in simulation (:mod:`sim_bridge.sim.benchmark`): the full method against its ablations and the
   baselines on the same seeded packed scenes, and on pile scenes; 95 % Wilson intervals; the failure breakdown by
   cause; the published numbers beside, with what differs.
2. Sample efficiency: trials to the first success from uniform / prior / posterior draws; posterior success against
   gHMC transitions and chains.
3. Latency and cost through ROS 2 (:mod:`bayesgrasp_ros.bench_ros`): service round trip p50 / p95 with the per-stage
   breakdown, frame-to-grasp on the topic path, CPU time and peak memory per node.
4. Load and soak: consecutive requests and concurrent clients (lost / duplicated answers, memory growth).
5. and 6., included from the JSON of their own commands: reliability (``--reliability``) and the held-out shapes
   (``--heldout``); ``--render-only`` puts them into an existing report.

Writes ``<out>/report.md``, ``<out>/report.json`` and PNGs beside them; the simulation results are kept under
``<out>/sim`` and resumed by a second run with the same settings. ``--quick`` is the CI size (a few rounds and
requests: it checks the report is produced and well formed, not the numbers). Every figure in the report comes from
the runs it made (or resumed); nothing is typed in except the published numbers, which are labelled as such.
``--camera FILE`` (a camera YAML, docs/camera.md) sets the simulated camera of the simulation sections; the report
records it under ``meta.camera``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.posterior import GraspModels
from bayesgrasp_ros.bench_ros import RosBenchConfig, run_ros_benchmark
from sim_bridge.doc_tables import heldout
from sim_bridge.sim.benchmark import PUBLISHED, PUBLISHED_DIFFERENCES, add_arguments, run_simulation
from sim_bridge.sim.harness import camera_from_args

__all__ = ["main", "render_markdown", "render_headline", "TARGETS"]

TARGETS = {"success_rate_percent": 92.0, "percent_cleared": 85.0, "service_p50_ms": 200.0, "memory_growth_percent": 5.0}
"""The issue's targets, checked (not assumed) in the report."""

QUICK = {"rounds": 3, "pile_rounds": 1, "efficiency_scenes": 1, "requests": 5, "topic_frames": 5, "soak_requests": 20,
         "warmup_requests": 5, "clients": 3, "requests_per_client": 3}


UPPER_BOUND_LABELS = {"oracle": "oracle (upper bound: cheats, simulates candidates first)"}
"""Rows that are the cell's ceiling, not methods (sim_bridge.sim.oracle)."""


def _pct(x: float) -> str:
    return f"{x:.1f}"


def _row(name: str, s: dict) -> str:
    sr, (sl, sh) = 100 * s["success_rate"], s["success_rate_ci95"]
    pc, (pl, ph) = s["percent_cleared"], s["percent_cleared_ci95"]
    return (f"| {name} | {_pct(sr)} [{_pct(100 * sl)}, {_pct(100 * sh)}] | {_pct(pc)} [{_pct(pl)}, {_pct(ph)}] | "
            f"{s['grasps']} | {s['objects_placed']} | {s['rounds']} |")


def _clutter_table(summaries: dict[str, dict]) -> list[str]:
    lines = ["| method | success rate % [95 % CI] | cleared % [95 % CI] | grasps | objects | rounds |",
             "|---|---|---|---|---|---|"]
    return lines + [_row(UPPER_BOUND_LABELS.get(name, name), s) for name, s in summaries.items()]


def _verdicts(summaries: dict[str, dict]) -> list[str]:
    """The clutter-removal targets, checked on the measured intervals."""
    if "full" not in summaries:
        return []
    full = summaries["full"]
    lines = [f"- full method ≥ {TARGETS['success_rate_percent']:.0f} % success: "
             f"**{'met' if 100 * full['success_rate'] >= TARGETS['success_rate_percent'] else 'not met'}** "
             f"({_pct(100 * full['success_rate'])} %)",
             f"- full method ≥ {TARGETS['percent_cleared']:.0f} % cleared: "
             f"**{'met' if full['percent_cleared'] >= TARGETS['percent_cleared'] else 'not met'}** "
             f"({_pct(full['percent_cleared'])} %)"]
    for name, s in summaries.items():
        if name == "full" or name in UPPER_BOUND_LABELS:
            continue
        ahead_sr = full["success_rate_ci95"][0] > s["success_rate_ci95"][1]
        ahead_pc = full["percent_cleared_ci95"][0] > s["percent_cleared_ci95"][1]
        lines.append(f"- ahead of `{name}` beyond the intervals: success rate **{'yes' if ahead_sr else 'no'}**, "
                     f"cleared **{'yes' if ahead_pc else 'no'}**")
    return lines


def _failures(summaries: dict[str, dict]) -> list[str]:
    causes = sorted({c for s in summaries.values() for c in s.get("failure_causes", {})})
    lines = ["| method | failed grasps | " + " | ".join(causes) + " |", "|---|---|" + "---|" * len(causes)]
    for name, s in summaries.items():
        fc = s.get("failure_causes", {})
        total = sum(fc.values())
        cells = [f"{fc.get(c, 0)} ({100 * fc.get(c, 0) / total:.0f} %)" if total else "0" for c in causes]
        lines.append(f"| {name} | {total} | " + " | ".join(cells) + " |")
    return lines


def _ms(d: dict, key: str) -> str:
    return f"{d[key]:.0f}" if d.get("n") else "-"


def _ros_sections(ros: dict) -> list[str]:
    lines = ["## 3. Latency and cost through ROS 2", "",
             f"Camera stand-in at {ros['config']['camera_rate_hz']} Hz (the committed sim bag, restamped), "
             "segmentation_node, infer_node on its masks; the client in the report's process.", "",
             "| path | requests | p50 ms | p95 ms | max ms |", "|---|---|---|---|---|"]
    for mode, label in (("service_map_only", "service, map_only"), ("service_default", "service, default samples")):
        r = ros[mode]["round_trip_ms"]
        lines.append(f"| {label} | {ros[mode]['succeeded']}/{ros[mode]['requests']} | {_ms(r, 'p50')} | "
                     f"{_ms(r, 'p95')} | {_ms(r, 'max')} |")
    t = ros["topic_frame_to_grasp_ms"]
    lines.append(f"| topic path, frame stamp -> grasp received (MAP only) | {t.get('n', 0)} | {_ms(t, 'p50')} | "
                 f"{_ms(t, 'p95')} | {_ms(t, 'max')} |")
    p50 = ros["service_map_only"]["round_trip_ms"].get("p50")
    if p50 is not None:
        lines += ["", f"Target service round trip ≤ {TARGETS['service_p50_ms']:.0f} ms p50 (map_only): "
                      f"**{'met' if p50 <= TARGETS['service_p50_ms'] else 'not met'}** ({p50:.0f} ms)."]
    lines += ["", "Per stage (ms, p50 / p95; inside infer_node unless noted):", "",
              "| stage | map_only | default |", "|---|---|---|"]
    stages = list(ros["service_default"]["stages_ms"]) or list(ros["service_map_only"]["stages_ms"])
    for stage in stages:
        cells = []
        for mode in ("service_map_only", "service_default"):
            d = ros[mode]["stages_ms"].get(stage, {})
            cells.append(f"{_ms(d, 'p50')} / {_ms(d, 'p95')}" if d.get("n") else "-")
        lines.append(f"| {stage} | " + " | ".join(cells) + " |")
    lines += ["", "Cost per node (during the two latency runs; peak memory over the whole run):", "",
              "| process | CPU % of one core | CPU s | peak RSS MB |", "|---|---|---|---|"]
    for name, c in ros["cost_during_latency_runs"].items():
        lines.append(f"| {name} | {c['cpu_percent_of_one_core']:.0f} | {c['cpu_s']:.1f} | "
                     f"{ros['peak_memory_mb'].get(name, 0.0):.0f} |")
    soak, conc = ros["soak"], ros["concurrent"]
    growth = soak.get("memory_growth_percent")
    lines += ["", "## 4. Load and soak", "",
              "| run | requests | answered | lost | late or repeated | busy | succeeded | frame stamped before the "
              "request (max lead ms) | p50 ms | p95 ms |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for label, d in ((f"{soak['requests']} consecutive", soak),
                     (f"{conc['clients']} concurrent clients", conc)):
        lines.append(f"| {label} | {d['requests']} | {d['answered']} | {d['lost']} | {d['late_or_repeated']} | "
                     f"{d['busy_answers']} | "
                     f"{d['succeeded']} | {d['frames_stamped_before_the_request']} ({d['max_stamp_lead_ms']:.0f}) | "
                     f"{_ms(d['round_trip_ms'], 'p50')} | {_ms(d['round_trip_ms'], 'p95')} |")
    if growth is not None:
        lines += ["", f"infer_node resident memory: {soak['infer_node_rss_mb_after_warmup']:.0f} MB after the warm-up, "
                      f"{soak['infer_node_rss_mb_end']:.0f} MB at the end: growth {growth:+.2f} % (target < "
                      f"{TARGETS['memory_growth_percent']:.0f} %: **{'met' if growth < TARGETS['memory_growth_percent'] else 'not met'}**)."]
    lines.append(f"Nodes that exited during the run: {', '.join(ros['exited_early']) or 'none'}.")
    return lines


def _ci(rate: float, ci: list[float], scale: float) -> str:
    return f"{scale * rate:.1f} [{scale * ci[0]:.1f}, {scale * ci[1]:.1f}]"


def render_headline(report: dict) -> list[str]:
    """The headline table (the README quotes it): every method on packed and pile scenes, latency, soak."""
    clutter = report.get("simulation", {}).get("clutter", {})
    packed, pile = clutter.get("packed", {}), clutter.get("pile", {})
    lines = ["| method | packed: success % | packed: cleared % | pile: success % | pile: cleared % |",
             "|---|---|---|---|---|"]
    for name in list(packed) + [n for n in pile if n not in packed]:
        cells = []
        for table in (packed, pile):
            s = table.get(name)
            cells += ([_ci(s["success_rate"], s["success_rate_ci95"], 100.0),
                       _ci(s["percent_cleared"] / 100.0, [c / 100.0 for c in s["percent_cleared_ci95"]], 100.0)]
                      if s else ["-", "-"])
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    ros = report.get("ros")
    if ros:
        m, d = ros["service_map_only"]["round_trip_ms"], ros["service_default"]["round_trip_ms"]
        t, soak, conc = ros["topic_frame_to_grasp_ms"], ros["soak"], ros["concurrent"]
        growth = soak.get("memory_growth_percent")
        lines += ["", f"Grasp service round trip p50 / p95: {_ms(m, 'p50')} / {_ms(m, 'p95')} ms (map_only), "
                      f"{_ms(d, 'p50')} / {_ms(d, 'p95')} ms (default samples); frame to grasp on the topic path "
                      f"{_ms(t, 'p50')} / {_ms(t, 'p95')} ms. {soak['requests']} consecutive requests: {soak['lost']} "
                      f"lost, {soak['late_or_repeated']} late or repeated, infer_node memory "
                      f"{'n/a' if growth is None else f'{growth:+.1f} %'} after warm-up; {conc['clients']} concurrent "
                      f"clients x {conc['requests'] // max(1, conc['clients'])}: {conc['lost']} lost, "
                      f"{conc['late_or_repeated']} late or repeated, {conc['succeeded']} succeeded."]
    return lines


def _reliability_section(rel: dict) -> list[str]:
    """The faults-and-inputs figures of ``python -m bayesgrasp_ros.reliability_bench`` (its JSON, as measured)."""
    return ["## 5. Reliability: bad input, faults, soak", "",
            f"Measured {rel.get('date', '?')} by `{rel.get('command', 'python -m bayesgrasp_ros.reliability_bench')}` "
            f"(docs/reliability.md).", "",
            "| figure | value |", "|---|---|",
            f"| fuzzed messages and requests (Hypothesis) | {rel['fuzz_examples']} |",
            f"| node crashes under fuzzing | {rel['fuzz_node_crashes']} |",
            f"| regression corpus cases / crashes | {rel['corpus_cases']} / {rel['corpus_crashes']} |",
            f"| faults injected (SIGKILL mid-call, restart) / survived | {rel['faults_injected']} / {rel['faults_survived']} |",
            f"| requests lost | {rel['requests_lost']} |",
            f"| grasps executed twice | {rel['double_executions']} |",
            f"| resident memory growth over the soak after warm-up | {rel['soak_memory_growth_pct']:.2f} % |", ""]


def _heldout_section(held: dict) -> list[str]:
    """The held-out shape set (``docs/benchmarks/heldout.json``, measured by its own benchmark command)."""
    return ["## 6. Held-out shapes (never trained or tuned on)", "", f"Measured by `{held['command']}`.", "",
            *heldout(held), ""]


INCLUDED_SECTIONS: dict[str, Callable[[dict], list[str]]] = {"reliability": _reliability_section,
                                                             "heldout": _heldout_section}
"""Sections measured by their own commands and included from their JSON (``--reliability``, ``--heldout``)."""


def _markers(key: str) -> tuple[str, str]:
    return f"<!-- {key}:begin -->", f"<!-- {key}:end -->"


def _included_section(key: str, data: dict) -> str:
    begin, end = _markers(key)
    return "\n".join([begin, *INCLUDED_SECTIONS[key](data), end])


def add_included(out: Path, included: dict[str, dict]) -> None:
    """Put included sections (key -> its JSON, keys of INCLUDED_SECTIONS) into an existing report (out/report.json
    and the marked sections of report.md, appended when absent), leaving its measured sections as they were."""
    report = json.loads((out / "report.json").read_text())
    text = (out / "report.md").read_text()
    for key, data in included.items():
        report[key] = data
        begin, end = _markers(key)
        if begin in text:
            head, _, rest = text.partition(begin)
            text = head + _included_section(key, data) + rest.partition(end)[2]
        else:
            text = text.rstrip("\n") + "\n\n" + _included_section(key, data) + "\n"
    (out / "report.json").write_text(json.dumps(report, indent=2, default=str))
    (out / "report.md").write_text(text)


def render_markdown(report: dict) -> str:
    """The report as markdown (every number from report's measured sections)."""
    meta = report["meta"]
    lines = ["# bayesgrasp benchmark report", "",
             f"{meta['date']} on {meta['machine']}; weights `{meta['weights']}`"
             + (f" (fingerprint {meta['weights_fingerprint'][:12]})" if meta.get("weights_fingerprint") else "")
             + f"; objects `{meta['objects']}`, "
             f"{meta['num_objects']} per scene, camera radius {meta['camera_radius_m']} m, polar "
             f"{meta['camera_polar_rad']:.3f} rad, azimuth {meta['camera_azimuth_rad']:.3f} rad, noise "
             f"{'off' if meta['no_noise'] else 'on'}, seed {meta['seed']}.", ""]
    camera = meta.get("camera")
    if camera:  # reports made before camera files existed have none
        pose = camera["pose"].get("pose_W")
        lines += [f"Camera: {camera['width']}x{camera['height']}, K {camera['K']}, {camera['depth_encoding']}, "
                  f"depth {camera['near_m']}-{camera['far_m']} m, noise {camera['noise']}"
                  + (f", pose_W {pose}" if pose else "") + (f" (from `{meta['camera_file']}`)" if meta.get(
                      "camera_file") else " (the default camera)") + ".", ""]
    lines += ["## Headline", ""]
    lines += render_headline(report) + [""]
    sim = report.get("simulation", {})
    clutter = sim.get("clutter", {})
    if "packed" in clutter:
        lines += ["## 1. Clutter removal, packed scenes (single noisy side view, free Franka hand)", ""]
        lines += _clutter_table(clutter["packed"]) + ["", "![packed](clutter_packed.png)", ""]
        lines += ["Targets:", ""] + _verdicts(clutter["packed"]) + [""]
        lines += ["Failures by cause (IK / planning failures happen only with the arm, in the ROS cell):", ""]
        lines += _failures(clutter["packed"]) + [""]
    if "pile" in clutter:
        lines += ["### Pile scenes", ""] + _clutter_table(clutter["pile"]) + ["", "![pile](clutter_pile.png)", ""]
    lines += ["### Published numbers (not measured here)", "", "| source | success rate % | cleared % |", "|---|---|---|"]
    lines += [f"| {name} | {sr} | {pc} |" for name, (sr, pc) in PUBLISHED.items()]
    lines += ["", PUBLISHED_DIFFERENCES, ""]
    se = sim.get("sample_efficiency")
    if se:
        lines += ["## 2. Sample efficiency", "",
                  f"{se['scenes']} packed test scenes; trials drawn i.i.d. until the first success, at most "
                  f"{se['max_trials']} (a scene without a success counts {se['max_trials']}).", "",
                  "| drawn from | median trials | mean trials (censored) | scenes with a success |", "|---|---|---|---|"]
        for source, r in se["first_success"].items():
            lines.append(f"| {source} | {r['median_trials']:.0f} | {r['mean_trials_censored']:.1f} | "
                         f"{r['found_within_max']}/{se['scenes']} |")
        for key, label in (("transitions", "gHMC transitions (32 chains)"), ("chains", "gHMC chains (20 transitions)")):
            rows = se["quality"].get(key, {})
            lines += ["", f"| {label} | " + " | ".join(rows) + " |", "|---|" + "---|" * len(rows),
                      "| success of posterior samples % | " + " | ".join(
                          f"{100 * v['success_rate']:.1f} [{100 * v['ci95'][0]:.0f}, {100 * v['ci95'][1]:.0f}]"
                          for v in rows.values()) + " |"]
        lines += ["", "![sample efficiency](sample_efficiency.png)", ""]
    if "ros" in report:
        lines += _ros_sections(report["ros"]) + ["", "![latency](latency.png)", ""]
    for key in INCLUDED_SECTIONS:
        if key in report:
            lines += [_included_section(key, report[key]), ""]
    return "\n".join(lines).rstrip("\n") + "\n"


def plot_latency(ros: dict, path: Path) -> None:
    """Round-trip histograms of both service modes and the p50 of each stage."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.6))
    for mode in ("service_map_only", "service_default"):
        values = ros[mode].get("round_trips_ms", [])
        if values:
            a1.hist(values, bins=30, alpha=0.6, label=mode.replace("service_", ""))
    a1.axvline(TARGETS["service_p50_ms"], color="k", ls="--", lw=1, label="200 ms target (p50)")
    a1.set_xlabel("service round trip (ms)")
    a1.set_ylabel("requests")
    a1.legend()
    stages = [k for k in ros["service_default"]["stages_ms"] if k != "plan_total"]
    x = np.arange(len(stages))
    for offset, mode in ((-0.2, "service_map_only"), (0.2, "service_default")):
        values = [ros[mode]["stages_ms"].get(k, {}).get("p50", 0.0) for k in stages]
        a2.bar(x + offset, values, 0.4, label=mode.replace("service_", ""))
    a2.set_xticks(x, stages, rotation=30, ha="right", fontsize=8)
    a2.set_ylabel("p50 (ms)")
    a2.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Entry point (see the module docstring)."""
    import rclpy

    parser = argparse.ArgumentParser(prog="report", description=__doc__.splitlines()[0])
    add_arguments(parser)
    parser.add_argument("--requests", type=int, default=100, help="sequential requests per latency mode")
    parser.add_argument("--topic-frames", type=int, default=100)
    parser.add_argument("--soak-requests", type=int, default=1000)
    parser.add_argument("--warmup-requests", type=int, default=100)
    parser.add_argument("--clients", type=int, default=10)
    parser.add_argument("--requests-per-client", type=int, default=20)
    parser.add_argument("--camera-rate", type=float, default=15.0, help="Hz of the camera stand-in")
    parser.add_argument("--skip-ros", action="store_true", help="the simulation sections only")
    parser.add_argument("--skip-sim", action="store_true", help="the ROS sections only")
    parser.add_argument("--quick", action="store_true", help="CI size: a few rounds and requests")
    parser.add_argument("--out", type=Path, default=Path("runs/report"))
    parser.add_argument("--reliability", type=Path, default=None,
                        help="reliability_bench's JSON to include (docs/benchmarks/reliability.json)")
    parser.add_argument("--heldout", type=Path, default=None,
                        help="the held-out shapes' JSON to include (docs/benchmarks/heldout.json)")
    parser.add_argument("--render-only", action="store_true",
                        help="put --reliability / --heldout into <out>/report.json and report.md, measure nothing")
    args = parser.parse_args(rclpy.utilities.remove_ros_args(sys.argv if argv is None else ["report", *argv])[1:])
    if args.quick:
        for key, value in QUICK.items():
            setattr(args, key, value)
    camera = camera_from_args(parser, args)
    included = {key: json.loads(path.read_text()) for key, path in (("reliability", args.reliability),
                                                                    ("heldout", args.heldout)) if path is not None}
    if args.render_only:
        if not included:
            parser.error("--render-only needs --reliability FILE and/or --heldout FILE")
        add_included(args.out, included)
        print(f"report: the {' and '.join(included)} sections of {args.out / 'report.md'} rendered")
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    report: dict = {"meta": {
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": machine_description(),
        "weights": str(args.weights), "weights_fingerprint": GraspModels.load(args.weights).fingerprint(),
        "objects": args.objects, "num_objects": args.num_objects,
        "camera_radius_m": camera.on_sphere.radius_m, "camera_polar_rad": camera.on_sphere.polar_rad,
        "camera_azimuth_rad": camera.on_sphere.azimuth_rad, "no_noise": not camera.noise.enabled, "seed": args.seed,
        "camera": camera.to_dict(), "camera_file": None if args.camera is None else str(args.camera),
        "quick": args.quick, "rounds": args.rounds, "pile_rounds": args.pile_rounds}}
    if not args.skip_sim:
        report["simulation"] = run_simulation(args, args.out / "sim", camera=camera)
        for scene_type in report["simulation"]["clutter"]:
            (args.out / f"clutter_{scene_type}.png").write_bytes((args.out / "sim" / f"clutter_{scene_type}.png")
                                                                .read_bytes())
        if "sample_efficiency" in report["simulation"]:
            (args.out / "sample_efficiency.png").write_bytes((args.out / "sim" / "sample_efficiency.png").read_bytes())
    if not args.skip_ros:
        cfg = RosBenchConfig(requests=args.requests, topic_frames=args.topic_frames, soak_requests=args.soak_requests,
                             warmup_requests=args.warmup_requests, clients=args.clients,
                             requests_per_client=args.requests_per_client, camera_rate_hz=args.camera_rate)
        report["ros"] = run_ros_benchmark(cfg, args.out / "ros")
        plot_latency(report["ros"], args.out / "latency.png")
    report.update(included)
    (args.out / "report.json").write_text(json.dumps(report, indent=2, default=str))
    (args.out / "report.md").write_text(render_markdown(report))
    print(f"report: {args.out / 'report.md'} (+ report.json, PNGs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
