"""The doc_tables renderers of the arm cell and the latency: the planner's verdicts against the simulator's, plan()'s
stages, the cell against the free hand. Registered in :data:`sim_bridge.doc_tables.BLOCKS`."""

from __future__ import annotations

from sim_bridge.doc_tables_ranking import ci_text, opt_percent

__all__ = ["planner_confusion", "plan_latency", "cell"]


def planner_confusion(result: dict) -> list[str]:
    """The arm planner's verdicts against the simulator's (docs/benchmarks/planner_confusion.json)."""
    s = result["summary"]
    lines = [f"Measured {s['date']} on {s['machine']}, weights `{s['weights']}`: {s['candidates']} ranked candidates "
             f"({s['candidates_per_scene']} per scene) on {s['scenes']} packed scenes from seed {s['first_seed']} "
             "(`docs/benchmarks/planner_confusion.json`). Rows: the planner; columns: the free hand's trial.", "",
             "| planner \\ simulator | success | collision | other failure |", "|---|---|---|---|"]
    for verdict, row in s["confusion"].items():
        lines.append(f"| {verdict} | {row['success']} | {row['collision']} | {row['failure']} |")
    precision, recall = s["planner_collision_precision"], s["planner_collision_recall"]
    lines += ["", f"As a collision detector the planner has precision {opt_percent(precision)} and recall {opt_percent(recall)}; "
              f"accepted candidates succeed {opt_percent(s['accepted_success_rate'])}, refused ones "
              f"{opt_percent(s['refused_success_rate'])}. The MAP is the first-ranked candidate in "
              f"{s.get('map_ranked_first', '?')} of {s['scenes']} scenes.", "", "| first grasp | success % | scenes without an accepted candidate |",
              "|---|---|---|"]
    for name, r in s["first_grasp"].items():
        lines.append(f"| {name.replace('_', ' ')} | {ci_text(r['success_rate'], r['ci95'], 100.0)} | "
                     f"{r['no_accepted_candidate']} |")
    return lines


def plan_latency(result: dict) -> list[str]:
    """plan()'s stages for the shipped weights and, where measured in the same run, a baseline
    (docs/benchmarks/plan_latency.json)."""
    base = result.get("comparison", {}).get("baseline_summary")
    head = "| stage | p50 ms | p95 ms |" + (" baseline p50 ms | baseline p95 ms |" if base else "")
    lines = [f"Measured {result['date']} on {result['machine']}: weights `{result['weights']}`, {result['repeats']} "
             f"runs, {result['torch_threads']} torch threads, load average {result['load_average_1_5_15'][0]:.1f} "
             "(`docs/benchmarks/plan_latency.json`)" + (f"; baseline `{result['comparison']['baseline']}` in the same "
                                                        "run, repeat by repeat." if base else "."), "",
             head, "|---|---|---|" + ("---|---|" if base else "")]
    for stage, v in result["stages_ms"].items():
        row = f"| {stage} | {v['p50']:.1f} | {v['p95']:.1f} |"
        if base and stage in base["stages_ms"]:
            row += f" {base['stages_ms'][stage]['p50']:.1f} | {base['stages_ms'][stage]['p95']:.1f} |"
        lines.append(row)
    total = result["total_ms"]
    lines.append(f"| whole `plan()` | {total['p50']:.1f} | {total['p95']:.1f} |"
                 + (f" {base['total_ms']['p50']:.1f} | {base['total_ms']['p95']:.1f} |" if base else ""))
    lines += ["", f"Depth frame to MAP: **{result['stages_ms']['frame_to_map']['p50']:.0f} ms p50** (target <= 150 ms); "
              f"peak resident memory {result['peak_rss_mb']:.0f} MB."]
    if base:
        c = result["comparison"]
        lines[-1] += (f" Against the baseline: frame to MAP x{c['frame_to_map_p50_ratio']:.2f}, whole plan() "
                      f"x{c['total_p50_ratio']:.2f}.")
    return lines


def cell(result: dict) -> list[str]:
    """The arm cell over ROS against the free-hand benchmark on the same scenes (docs/benchmarks/cell.json)."""
    c, f, d = result["cell"], result["free_hand"], result["difference_points"]
    lines = [f"Measured {result['date']} on {result['machine']}: {c['rounds_requested']} {result['scene_type']} rounds of "
             f"`{result['objects']}` objects, scene seeds {result['scene_seeds'][0]}-{result['scene_seeds'][1]} "
             f"(`docs/benchmarks/cell.json`; the cell asked for {c['num_samples']} samples and {c['max_candidates']} "
             "candidates per grasp).", "",
             "| run | success % | cleared % | grasps |", "|---|---|---|---|",
             _cell_row(c), *(_cell_row(o) for o in result.get("other_cells", [])),
             _hand_row(result.get("free_hand_method", "full"), f),
             *([_hand_row("full", result["free_hand_full"])] if "free_hand_full" in result and
               result.get("free_hand_method") != "full" else []), "",
             f"Cell minus free hand (`{result.get('free_hand_method', 'full')}`): {d['success_rate']:+.1f} points of "
             f"success, {d['percent_cleared']:+.1f} points cleared."]
    for o in result.get("other_cells", []):
        od, setting = o["difference_points"], _setting(o)
        lines[-1] += (f" {setting[0].upper() + setting[1:]}: {od['success_rate']:+.1f} / "
                      f"{od['percent_cleared']:+.1f} points.")
    if "approach_failure_percent" in result:
        a = result["approach_failure_percent"]
        lines[-1] += (f" Grasps that failed in the approach: {a['cell']:.1f} % in the cell, {a['free_hand']:.1f} % "
                      "for the free hand (collisions on the approach).")
    return lines


def _hand_row(method: str, f: dict) -> str:
    return (f"| the benchmark's `{method}` (free hand) | {ci_text(f['success_rate'], f['success_rate_ci95'], 100.0)} | "
            f"{ci_text(f['percent_cleared'], f['percent_cleared_ci95'])} | {f['grasps']} |")


def _setting(c: dict) -> str:
    """A cell run's setting in words: its contact stop, and what ``cell_comparison --other-cell`` named."""
    stop = "contact stop" if c.get("abort_on_contact", False) else "no contact stop: the arm pushes through"
    return f"{stop}; {c['setting']}" if c.get("setting") else stop


def _cell_row(c: dict) -> str:
    return (f"| the main command's cell (arm, ROS, planner; {_setting(c)}) | "
            f"{ci_text(c['success_rate'], c['success_rate_ci95'], 100.0)} | "
            f"{ci_text(c['percent_cleared'], c['percent_cleared_ci95'])} | {c['grasps']} |")
