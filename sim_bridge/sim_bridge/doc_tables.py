"""Numbers that cannot go stale: the README's headline table and the docs' benchmark tables, generated from the
committed JSON results.

``python -m sim_bridge.doc_tables``           rewrite every generated block (between its markers) from the JSONs
``python -m sim_bridge.doc_tables --check``   exit 1 and name the blocks that differ from what the JSONs say

A block is ``<!-- NAME:begin -->`` ... ``<!-- NAME:end -->`` in a markdown file; :data:`BLOCKS` says which file,
which JSON and which renderer. ``tests/test_doc_tables.py`` runs the check, so a changed result without its table
(or a hand-edited table) fails CI. docs/data_engine.md and the report's reliability section have their own renderers
(``sim_bridge.sim.data_engine_bench --render-only``, ``sim_bridge.report --render-only``) and tests.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from bayesgrasp_core.benchmarks.table_scale_cost import render as table_scale_cost
from bayesgrasp_core.benchmarks.two_camera_latency import render as two_camera_latency
from bayesgrasp_core.train.table_scale_iou import render as table_scale_iou
from bayesgrasp_core.train.test_figures import render as test_figures
from sim_bridge.doc_tables_cell import cell, plan_latency, planner_confusion
from sim_bridge.doc_tables_ranking import (approach_ranking, candidate_coverage, candidate_picks, ci_text,
                                          confidence_curve, consistency_training, hidden_side,
                                          occupancy_gate, paired_rounds, ratio_calibration, segmentation,
                                          view_outcomes, weight_candidates)
from sim_bridge.sim.collision_sides import render as collision_sides
from sim_bridge.sim.report_progress import render as report_progress
from sim_bridge.sim.rollout_outcomes import render as rollout_outcomes

__all__ = ["Block", "BLOCKS", "render_block", "update", "main", "ROOT"]

ROOT = Path(__file__).resolve().parents[1].parent
"""The repository root (sim_bridge/ is symlinked into the colcon workspace; resolve() follows the link)."""

METHOD_ORDER = ("full", "full_margin_ghmc", "full_margin", "full_checked", "full_robust", "full_occupancy",
                "uniform_prior", "prior_only", "one_ratio", "best_sample", "full_table_scale",
                "full_margin_ghmc_table_scale", "uniform_prior_table_scale", "prior_only_table_scale",
                "one_ratio_table_scale", "random", "heuristic", "oracle")



def headline(report: dict) -> list[str]:
    """Success and percent cleared per method, packed and pile, with 95 % Wilson intervals (report.json)."""
    meta, clutter = report["meta"], report["simulation"]["clutter"]
    packed, pile = clutter.get("packed", {}), clutter.get("pile", {})
    seeds = f"scene seeds {meta['seed']}-{meta['seed'] + meta['rounds'] - 1}"
    lines = [f"Measured {meta['date']} on {meta['machine']}: {meta['rounds']} packed and {meta['pile_rounds']} pile "
             f"rounds per method, {meta['num_objects']} `{meta['objects']}` objects, {seeds}, one noisy side view "
             "(`docs/report/report.json`; 95 % Wilson intervals).", "",
             "| method | packed: success % | packed: cleared % | pile: success % | pile: cleared % |",
             "|---|---|---|---|---|"]
    for m in [m for m in METHOD_ORDER if m in packed or m in pile] + sorted(set(packed) - set(METHOD_ORDER)):
        cells = []
        for part in (packed, pile):
            row = part.get(m)
            cells += ([ci_text(row["success_rate"], row["success_rate_ci95"], 100.0),
                       ci_text(row["percent_cleared"], row["percent_cleared_ci95"])] if row else ["-", "-"])
        name = f"{m} (the cell's ceiling, not a method)" if m == "oracle" else m
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def _crop(row: dict) -> str:
    """The ratio's local view: the rotated xy crop (side m / cells) or the gripper-frame grid (points per axis)."""
    if row.get("crop_kind", "xy") == "gripper":
        return "gripper grid " + " x ".join(str(n) for n in row.get("gripper_cells") or ())
    return f"xy crop {row.get('crop_size_m', 0.1):.2f} m / {row.get('crop_cells', 8)}"


def _collisions(row: dict) -> str:
    """First grasps that collided on the approach, of all first grasps ("-" where not recorded)."""
    outcomes = row.get("first_grasp_outcomes")
    return f"{outcomes.get('collision_on_approach', 0)} of {row['grasps']}" if outcomes else "-"


def _occupancy(row: dict) -> str:
    """The occupancy network a row's ratio was trained over: plane resolution R and feature channels C, training
    scenes and steps (R 32, C 16 and the session-2 network where a row predates the columns)."""
    scenes, steps = row.get("occupancy_train_scenes") or 320, row.get("occupancy_steps") or 6000
    return f"R {row.get('occupancy_resolution') or 32}, C {row.get('occupancy_feature_dim') or 16}; {scenes:,} / {steps:,}"


def scaling(table: dict) -> list[str]:
    """The scaling study's rows (docs/benchmarks/scaling.json)."""
    lines = [f"Measured {table['date']} on {table['machine']}; first grasp of the MAP on packed scenes with seeds "
             f"{table['eval_seeds'][0]}-{table['eval_seeds'][1]} (development range); `full_robust`: the robust "
             "decision among the same posterior's candidates.", "",
             "| run | training trials | hidden | local view | occupancy (R, C; scenes / steps) | members | steps | test AUC | "
             "test ECE | first grasp, full % | of which collide on the approach | first grasp, full_robust % |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in table["rows"]:
        robust = (ci_text(r["robust_first_grasp_success"], r["robust_first_grasp_ci95"], 100.0)
                  if "robust_first_grasp_success" in r else "-")
        lines.append(f"| {r.get('run', '')} | {r['train_trials']:,} | {r['hidden_dim']} | "
                     f"{_crop(r)} | {_occupancy(r)} | {r['members']} | {r['steps']} | "
                     f"{r['test_auc']:.3f} | {r['test_ece']:.3f} | "
                     f"{ci_text(r['first_grasp_success'], r['first_grasp_ci95'], 100.0)} | {_collisions(r)} | {robust} |")
    ref = table.get("reference_shipped_weights")
    if ref:
        label = table.get("reference_label", "the shipped weights (model card)")
        lines.append(f"| {label} | | | | | | | | | "
                     f"{ci_text(ref['first_grasp_success'], ref['first_grasp_ci95'], 100.0)} | {_collisions(ref)} | - |")
    return lines


def latency(result: dict) -> list[str]:
    """The grasp service's latency figures (docs/benchmarks/latency.json)."""
    keys = [("map_only_p50_ms", "RequestGrasp `map_only`, p50"), ("map_only_p95_ms", "RequestGrasp `map_only`, p95"),
            ("default_p50_ms", "RequestGrasp default samples, p50"), ("default_p95_ms", "RequestGrasp default samples, p95"),
            ("topic_p50_ms", "topic path frame -> grasp, p50"), ("concurrent_p50_ms", "concurrent clients, p50"),
            ("plan_alone_map_p50_ms", "plan() alone to the MAP, p50")]
    targets = result.get("targets_ms", {})
    lines = [f"Measured {result.get('date', '?')} on {result.get('machine', '?')} (`docs/benchmarks/latency.json`).", "",
             "| figure | ms | target ms |", "|---|---|---|"]
    for key, label in keys:
        if result.get(key) is not None:
            target = f"<= {targets[key]:.0f}" if key in targets else ""
            lines.append(f"| {label} | {float(result[key]):.0f} | {target} |")
    if "concurrent_lost" in result:
        lines.append(f"| concurrent clients: requests lost | {result['concurrent_lost']} | 0 |")
    return lines


def heldout(result: dict) -> list[str]:
    """The held-out shape set's figures (docs/benchmarks/heldout.json)."""
    lines = [f"Measured {result['date']} on {result['machine']}: {result['rows']['full']['rounds']} "
             f"{result['scene_type']} rounds per method, scene seeds {result['scene_seeds'][0]}-"
             f"{result['scene_seeds'][1]}, weights: {result['weights']} (`docs/benchmarks/heldout.json`).", "",
             "| method | success % | cleared % | grasps |", "|---|---|---|---|"]
    for m, row in result["rows"].items():
        name = f"{m} (the cell's ceiling)" if m == "oracle" else m
        lines.append(f"| {name} | {ci_text(row['success_rate'], row['success_rate_ci95'], 100.0)} | "
                     f"{ci_text(row['percent_cleared'], row['percent_cleared_ci95'])} | {row['grasps']} |")
    return lines


def objects_left(result: dict) -> list[str]:
    """Each grasp's success by the objects left in its scene, and the training sets' scenes by object count
    (docs/benchmarks/objects_left.json)."""
    counts = sorted({int(k) for run in result["runs"].values() for k in run["by_objects_left"]}, reverse=True)
    source = result.get("out", "docs/benchmarks/objects_left.json")  # tables made before it was recorded: that one
    lines = [f"Measured {result['date']} on {result['machine']}: {result['what']} (`{source}`). "
             "Success % of the grasps made with that many objects left (grasps).", "",
             "| run | " + " | ".join(f"{k} left" for k in counts) + " |", "|---|" + "---|" * len(counts)]
    for label, run in result["runs"].items():
        cells = [run["by_objects_left"].get(str(k)) for k in counts]
        kept = f"; measured {run['measured']['date']} on {run['measured']['machine']}" if run.get("measured") else ""
        lines.append(f"| {label} ({run['rounds']} rounds{kept}) | " + " | ".join(
            f"{100 * c['success_rate']:.0f} ({c['grasps']})" if c else "-" for c in cells) + " |")
    after = {label: run["after_outcome"] for label, run in result["runs"].items() if "after_outcome" in run}
    if after:
        keys = ("after_success", "repeating_a_failure", "after_other_failure")
        lines += ["", "Every grasp but a round's first, by the attempt before it: success % [95 % interval] (grasps); "
                  "a grasp repeats a failure when it lies within full_memory's radius and yaw of it.", "",
                  "| run | after a success | repeating the failure before it | after another failure |",
                  "|---|---|---|---|"]
        for label, row in after.items():
            lines.append(f"| {label} | " + " | ".join(
                f"{ci_text(row[k]['success_rate'], row[k]['success_rate_ci95'], 100.0)} "
                f"({row[k]['grasps']})" if row[k]["grasps"] else "-" for k in keys) + " |")
    if result.get("datasets"):
        sizes = range(1, max(int(k) for d in result["datasets"].values() for k in d) + 1)
        lines += ["", "| training set | " + " | ".join(f"scenes of {k}" for k in sizes) + " |",
                  "|---|" + "---|" * len(sizes)]
        for name, d in result["datasets"].items():
            lines.append(f"| `{name}` | " + " | ".join(f"{d.get(str(k), 0):,}" for k in sizes) + " |")
    return lines


def stability(table: dict) -> list[str]:
    """The executed grasp under 1 mm quantisation and a fresh noise draw, before and after (docs/benchmarks/stability.json)."""
    lines = ["Measured (`docs/benchmarks/stability.json`; the machine per row): the same packed scenes per row, "
             "each planned on frame A (noisy), Q (A rounded to whole millimetres) and B (a fresh noise draw), and all "
             "three grasps executed from the same snapshot.", "",
             "| row | date | machine | weights | method | scenes | success on A % | Q: moved > 1 cm % | Q: outcome flips | "
             "B: moved > 1 cm % | B: outcome flips |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for label, r in table["rows"].items():
        q, b = r["quantised_1mm"], r["fresh_noise"]
        lines.append(f"| {label} | {r['date']} | {r.get('machine', table['machine'])} | `{r['weights']}` | "
                     f"{r['method']} | {r['scenes']} | "
                     f"{ci_text(r['success_rate_A'], r['success_rate_A_ci95'], 100.0)} | "
                     f"{100 * q['moved_over_1cm']:.0f} | {q['outcome_flips']} ({100 * (1 - q['outcome_agreement']):.0f} %) | "
                     f"{100 * b['moved_over_1cm']:.0f} | {b['outcome_flips']} ({100 * (1 - b['outcome_agreement']):.0f} %) |")
    return lines


def first_grasp_readme(table: dict) -> list[str]:
    """The shipped weights' first grasp against the previous weights' on the development scenes (scaling.json): the
    rows labelled "shipped..." and "previously shipped...", then the reference."""
    shipped = [r for r in table["rows"] if r["run"].startswith(("shipped", "previously shipped"))]
    ref = table.get("reference_shipped_weights")
    lines = [f"First grasp of the MAP on 100 packed development scenes (seeds {table['eval_seeds'][0]}-"
             f"{table['eval_seeds'][1]}; `docs/benchmarks/scaling.json`, measured {table['date']}):", "",
             "| weights | first grasp, success % | of which collide on the approach |", "|---|---|---|"]
    for r in shipped:
        lines.append(f"| {r['run']} ({r['train_trials']:,} training trials, {_crop(r)}) | "
                     f"{ci_text(r['first_grasp_success'], r['first_grasp_ci95'], 100.0)} | {_collisions(r)} |")
    if ref:
        lines.append(f"| {table.get('reference_label', 'reference')} | "
                     f"{ci_text(ref['first_grasp_success'], ref['first_grasp_ci95'], 100.0)} | {_collisions(ref)} |")
    return lines


@dataclass(frozen=True)
class Block:
    """One generated block: its markdown file, its JSON source and renderer (relative to the repository root)."""

    name: str
    markdown: str
    source: str
    render: Callable[[dict], list[str]]


def paired_block(name: str, markdown: str) -> Block:
    """The block of a paired_rounds comparison whose JSON is docs/benchmarks/<name>.json."""
    return Block(name, markdown, f"docs/benchmarks/{name}.json", paired_rounds)


BLOCKS = (
    Block("headline", "README.md", "docs/report/report.json", headline),
    Block("report_progress", "docs/benchmarks.md", "docs/benchmarks/report_progress.json", report_progress),
    Block("report_headline", "docs/benchmarks.md", "docs/report/report.json", headline),
    Block("scaling", "docs/training.md", "docs/benchmarks/scaling.json", scaling),
    Block("latency", "docs/benchmarks.md", "docs/benchmarks/latency.json", latency),
    Block("latency_readme", "README.md", "docs/benchmarks/latency.json", latency),
    Block("heldout", "docs/benchmarks.md", "docs/benchmarks/heldout.json", heldout),
    Block("objects_left", "docs/benchmarks.md", "docs/benchmarks/objects_left.json", objects_left),
    Block("stability", "docs/benchmarks.md", "docs/benchmarks/stability.json", stability),
    Block("plan_latency", "docs/benchmarks.md", "docs/benchmarks/plan_latency.json", plan_latency),
    Block("cell", "docs/benchmarks.md", "docs/benchmarks/cell.json", cell),
    Block("cell_readme", "README.md", "docs/benchmarks/cell.json", cell),
    Block("first_grasp_readme", "docs/training.md", "docs/benchmarks/scaling.json", first_grasp_readme),
    Block("planner_confusion", "docs/real_cell.md", "docs/benchmarks/planner_confusion.json", planner_confusion),
    Block("candidate_coverage", "docs/benchmarks.md", "docs/benchmarks/candidate_coverage.json", candidate_coverage),
    Block("approach_ranking", "docs/benchmarks.md", "docs/benchmarks/approach_ranking.json", approach_ranking),
    Block("served_clutter_dev", "docs/benchmarks.md", "docs/benchmarks/served_clutter_dev.json", paired_rounds),
    Block("analytic_gradients_packed_dev", "docs/latency.md", "docs/benchmarks/analytic_gradients_packed_dev.json",
          paired_rounds),
    Block("ratio_calibration", "docs/benchmarks.md", "docs/benchmarks/ratio_calibration.json", ratio_calibration),
    Block("ratio_calibration_packed", "docs/benchmarks.md", "docs/benchmarks/ratio_calibration_packed.json",
          ratio_calibration),
    Block("weight_candidates", "docs/training.md", "docs/benchmarks/weight_candidates.json", weight_candidates),
    Block("weight_candidates_fresh", "docs/training.md", "docs/benchmarks/weight_candidates_fresh.json",
          weight_candidates),
    Block("weight_candidates_lone", "docs/training.md", "docs/benchmarks/weight_candidates_lone.json",
          weight_candidates),
    Block("weight_candidates_shipped", "docs/training.md", "docs/benchmarks/weight_candidates_shipped.json",
          weight_candidates),
    Block("weight_candidates_fresh_candidate", "docs/training.md", "docs/benchmarks/weight_candidates_fresh_candidate.json",
          weight_candidates),
    Block("round8_clutter_dev", "docs/training.md", "docs/benchmarks/round8_clutter_dev.json", paired_rounds),
    Block("round8_lone_dev", "docs/training.md", "docs/benchmarks/round8_lone_dev.json", paired_rounds),
    Block("candidate_picks", "docs/training.md", "docs/benchmarks/candidate_picks.json", candidate_picks),
    Block("picks_r13_packed", "docs/training.md", "docs/benchmarks/picks_r13_packed.json", candidate_picks),
    Block("picks_r13_pile", "docs/training.md", "docs/benchmarks/picks_r13_pile.json", candidate_picks),
    Block("consistency_training", "docs/training.md", "docs/benchmarks/consistency_training.json",
          consistency_training),
    Block("consistency2_packed_dev", "docs/training.md", "docs/benchmarks/consistency2_packed_dev.json", paired_rounds),
    Block("consistency10_packed_dev", "docs/training.md", "docs/benchmarks/consistency10_packed_dev.json",
          paired_rounds),
    Block("margin_prior_packed_dev", "docs/training.md", "docs/benchmarks/margin_prior_packed_dev.json", paired_rounds),
    Block("margin_ghmc_packed_dev", "docs/training.md", "docs/benchmarks/margin_ghmc_packed_dev.json", paired_rounds),
    Block("margin_ghmc_report_packed", "docs/training.md", "docs/benchmarks/margin_ghmc_report_packed.json",
          paired_rounds),
    Block("margin_ghmc_pile_dev", "docs/training.md", "docs/benchmarks/margin_ghmc_pile_dev.json", paired_rounds),
    Block("margin_ghmc_report_pile", "docs/training.md", "docs/benchmarks/margin_ghmc_report_pile.json",
          paired_rounds),
    Block("margin_ascent_packed_dev", "docs/training.md", "docs/benchmarks/margin_ascent_packed_dev.json",
          paired_rounds),
    Block("margin_ascent_pile_dev", "docs/training.md", "docs/benchmarks/margin_ascent_pile_dev.json", paired_rounds),
    Block("view_outcomes", "docs/training.md", "docs/benchmarks/view_outcomes.json", view_outcomes),
    Block("view_predicted", "docs/training.md", "docs/benchmarks/view_predicted.json", view_outcomes),
    Block("view_lone_dev", "docs/training.md", "docs/benchmarks/view_lone_dev.json", paired_rounds),
    Block("view_lone_fresh", "docs/training.md", "docs/benchmarks/view_lone_fresh.json", paired_rounds),
    Block("view_clutter_dev", "docs/training.md", "docs/benchmarks/view_clutter_dev.json", paired_rounds),
    Block("view_pile_dev", "docs/training.md", "docs/benchmarks/view_pile_dev.json", paired_rounds),
    Block("joint_lone_dev", "docs/training.md", "docs/benchmarks/joint_lone_dev.json", paired_rounds),
    Block("joint_clutter_dev", "docs/training.md", "docs/benchmarks/joint_clutter_dev.json", paired_rounds),
    Block("joint_pile_dev", "docs/training.md", "docs/benchmarks/joint_pile_dev.json", paired_rounds),
    Block("r10_pile_dev", "docs/training.md", "docs/benchmarks/r10_pile_dev.json", paired_rounds),
    Block("r10_clutter_dev", "docs/training.md", "docs/benchmarks/r10_clutter_dev.json", paired_rounds),
    Block("joint_report_packed", "docs/training.md", "docs/benchmarks/joint_report_packed.json", paired_rounds),
    Block("occ_inputs_lone_dev", "docs/training.md", "docs/benchmarks/occ_inputs_lone_dev.json", paired_rounds),
    Block("occ_inputs_clutter_dev", "docs/training.md", "docs/benchmarks/occ_inputs_clutter_dev.json", paired_rounds),
    Block("occ_inputs_pile_dev", "docs/training.md", "docs/benchmarks/occ_inputs_pile_dev.json", paired_rounds),
    Block("joint_l3_lone_dev", "docs/training.md", "docs/benchmarks/joint_l3_lone_dev.json", paired_rounds),
    Block("joint_l3_clutter_dev", "docs/training.md", "docs/benchmarks/joint_l3_clutter_dev.json", paired_rounds),
    Block("joint_l3_pile_dev", "docs/training.md", "docs/benchmarks/joint_l3_pile_dev.json", paired_rounds),
    Block("likeliest_clutter_dev", "docs/training.md", "docs/benchmarks/likeliest_clutter_dev.json", paired_rounds),
    Block("likeliest_lone_dev", "docs/training.md", "docs/benchmarks/likeliest_lone_dev.json", paired_rounds),
    Block("likeliest_pile_dev", "docs/training.md", "docs/benchmarks/likeliest_pile_dev.json", paired_rounds),
    Block("r11_clutter_dev", "docs/training.md", "docs/benchmarks/r11_clutter_dev.json", paired_rounds),
    Block("depth_clutter_dev", "docs/training.md", "docs/benchmarks/depth_clutter_dev.json", paired_rounds),
    Block("r12_clutter_dev", "docs/training.md", "docs/benchmarks/r12_clutter_dev.json", paired_rounds),
    Block("depth12_clutter_dev", "docs/training.md", "docs/benchmarks/depth12_clutter_dev.json", paired_rounds),
    Block("r12_pile_dev", "docs/training.md", "docs/benchmarks/r12_pile_dev.json", paired_rounds),
    Block("r12_report_packed", "docs/training.md", "docs/benchmarks/r12_report_packed.json", paired_rounds),
    Block("hidden_side_offline", "docs/training.md", "docs/benchmarks/hidden_side_offline.json", hidden_side),
    Block("hidden_pile_dev", "docs/training.md", "docs/benchmarks/hidden_pile_dev.json", paired_rounds),
    Block("hidden_pile_full_dev", "docs/training.md", "docs/benchmarks/hidden_pile_full_dev.json", paired_rounds),
    Block("occupancy_gate_offline", "docs/training.md", "docs/benchmarks/occupancy_gate_offline.json", occupancy_gate),
    Block("gated_packed_dev", "docs/training.md", "docs/benchmarks/gated_packed_dev.json", paired_rounds),
    Block("gated_pile_dev", "docs/training.md", "docs/benchmarks/gated_pile_dev.json", paired_rounds),
    Block("true_mask_packed_dev", "docs/training.md", "docs/benchmarks/true_mask_packed_dev.json", paired_rounds),
    Block("true_mask_pile_dev", "docs/training.md", "docs/benchmarks/true_mask_pile_dev.json", paired_rounds),
    Block("segmentation", "docs/training.md", "docs/benchmarks/segmentation.json", segmentation),
    Block("seg_packed_dev", "docs/training.md", "docs/benchmarks/seg_packed_dev.json", paired_rounds),
    Block("seg_pile_dev", "docs/training.md", "docs/benchmarks/seg_pile_dev.json", paired_rounds),
    Block("floor_packed_dev", "docs/training.md", "docs/benchmarks/floor_packed_dev.json", paired_rounds),
    Block("true_mask_clutter_dev", "docs/training.md", "docs/benchmarks/true_mask_clutter_dev.json", paired_rounds),
    Block("unet_clouds_packed_dev", "docs/training.md", "docs/benchmarks/unet_clouds_packed_dev.json", paired_rounds),
    Block("unet_clouds_pile_dev", "docs/training.md", "docs/benchmarks/unet_clouds_pile_dev.json", paired_rounds),
    Block("r12_report_progress", "docs/training.md", "docs/benchmarks/r12_report_progress.json", report_progress),
    Block("r12u_report_progress", "docs/training.md", "docs/benchmarks/r12u_report_progress.json", report_progress),
    Block("soup13_report_progress", "docs/training.md", "docs/benchmarks/report_progress_onpolicy13.json",
          report_progress),
    Block("unet_report_packed", "docs/training.md", "docs/benchmarks/unet_report_packed.json", paired_rounds),
    Block("unet_report_pile", "docs/training.md", "docs/benchmarks/unet_report_pile.json", paired_rounds),
    Block("collision_sides_dev", "docs/training.md", "docs/benchmarks/collision_sides_dev.json", collision_sides),
    Block("slid_packed_dev", "docs/training.md", "docs/benchmarks/slid_packed_dev.json", paired_rounds),
    Block("slid_pile_dev", "docs/training.md", "docs/benchmarks/slid_pile_dev.json", paired_rounds),
    Block("hidden_unet_packed_dev", "docs/training.md", "docs/benchmarks/hidden_unet_packed_dev.json", paired_rounds),
    Block("hidden_unet_pile_dev", "docs/training.md", "docs/benchmarks/hidden_unet_pile_dev.json", paired_rounds),
    Block("unet_occ_packed_dev", "docs/training.md", "docs/benchmarks/unet_occ_packed_dev.json", paired_rounds),
    Block("unet_occ_pile_dev", "docs/training.md", "docs/benchmarks/unet_occ_pile_dev.json", paired_rounds),
    Block("occ_hidden_pile_dev", "docs/training.md", "docs/benchmarks/occ_hidden_pile_dev.json", paired_rounds),
    Block("occ_report_progress", "docs/training.md", "docs/benchmarks/occ_report_progress.json", report_progress),
    Block("occ_report_packed", "docs/training.md", "docs/benchmarks/occ_report_packed.json", paired_rounds),
    Block("occ_report_pile", "docs/training.md", "docs/benchmarks/occ_report_pile.json", paired_rounds),
    Block("hidden_modes_packed_dev", "docs/training.md", "docs/benchmarks/hidden_modes_packed_dev.json", paired_rounds),
    Block("hidden_modes_pile_dev", "docs/training.md", "docs/benchmarks/hidden_modes_pile_dev.json", paired_rounds),
    Block("gated_hidden_packed_dev", "docs/training.md", "docs/benchmarks/gated_hidden_packed_dev.json", paired_rounds),
    Block("hidden_margin_packed_dev", "docs/training.md", "docs/benchmarks/hidden_margin_packed_dev.json", paired_rounds),
    Block("collision_sides_occ_dev", "docs/training.md", "docs/benchmarks/collision_sides_occ_dev.json",
          collision_sides),
    Block("onpolicy13_packed_dev", "docs/training.md", "docs/benchmarks/onpolicy13_packed_dev.json", paired_rounds),
    Block("onpolicy13_pile_dev", "docs/training.md", "docs/benchmarks/onpolicy13_pile_dev.json", paired_rounds),
    Block("objects_left_occ", "docs/training.md", "docs/benchmarks/objects_left_occ.json", objects_left),
    Block("memory_packed_dev", "docs/training.md", "docs/benchmarks/memory_packed_dev.json", paired_rounds),
    Block("members12_packed_dev", "docs/training.md", "docs/benchmarks/members12_packed_dev.json", paired_rounds),
    Block("soup_packed_dev", "docs/training.md", "docs/benchmarks/soup_packed_dev.json", paired_rounds),
    Block("soup_pile_dev", "docs/training.md", "docs/benchmarks/soup_pile_dev.json", paired_rounds),
    Block("soup_packed_dev400", "docs/training.md", "docs/benchmarks/soup_packed_dev400.json", paired_rounds),
    Block("soup_report_packed", "docs/training.md", "docs/benchmarks/soup_report_packed.json", paired_rounds),
    Block("soup_report_pile", "docs/training.md", "docs/benchmarks/soup_report_pile.json", paired_rounds),
    Block("onpolicy14_packed_dev", "docs/training.md", "docs/benchmarks/onpolicy14_packed_dev.json", paired_rounds),
    Block("onpolicy14_pile_dev", "docs/training.md", "docs/benchmarks/onpolicy14_pile_dev.json", paired_rounds),
    Block("onpolicy1314_packed_dev", "docs/training.md", "docs/benchmarks/onpolicy1314_packed_dev.json",
          paired_rounds),
    Block("onpolicy1314_pile_dev", "docs/training.md", "docs/benchmarks/onpolicy1314_pile_dev.json", paired_rounds),
    Block("jitter5_packed_dev", "docs/training.md", "docs/benchmarks/jitter5_packed_dev.json", paired_rounds),
    Block("jitter10_packed_dev", "docs/training.md", "docs/benchmarks/jitter10_packed_dev.json", paired_rounds),
    Block("map_starts1_packed_dev", "docs/training.md", "docs/benchmarks/map_starts1_packed_dev.json", paired_rounds),
    Block("map_starts16_packed_dev", "docs/training.md", "docs/benchmarks/map_starts16_packed_dev.json",
          paired_rounds),
    Block("map_starts32_packed_dev", "docs/training.md", "docs/benchmarks/map_starts32_packed_dev.json",
          paired_rounds),
    Block("members12_soup13_packed_dev", "docs/training.md", "docs/benchmarks/members12_soup13_packed_dev.json",
          paired_rounds),
    Block("confidence_packed_dev", "docs/training.md", "docs/benchmarks/confidence_packed_dev.json", confidence_curve),
    Block("margin_packed_dev", "docs/training.md", "docs/benchmarks/margin_packed_dev.json", paired_rounds),
    Block("margin_pile_dev", "docs/training.md", "docs/benchmarks/margin_pile_dev.json", paired_rounds),
    Block("margin_report_packed", "docs/training.md", "docs/benchmarks/margin_report_packed.json", paired_rounds),
    Block("margin_report_pile", "docs/training.md", "docs/benchmarks/margin_report_pile.json", paired_rounds),
    Block("soup_margin_packed_dev", "docs/training.md", "docs/benchmarks/soup_margin_packed_dev.json", paired_rounds),
    Block("rollout_data", "docs/training.md", "docs/benchmarks/rollout_data.json", rollout_outcomes),
    Block("objects_left_rollout", "docs/training.md", "docs/benchmarks/objects_left_rollout.json", objects_left),
    Block("rollout1_packed_dev", "docs/training.md", "docs/benchmarks/rollout1_packed_dev.json", paired_rounds),
    Block("rollout1_pile_dev", "docs/training.md", "docs/benchmarks/rollout1_pile_dev.json", paired_rounds),
    Block("rollout1_tuned_packed_dev", "docs/training.md", "docs/benchmarks/rollout1_tuned_packed_dev.json",
          paired_rounds),
    Block("rollout1_tuned_pile_dev", "docs/training.md", "docs/benchmarks/rollout1_tuned_pile_dev.json",
          paired_rounds),
    Block("rollout2_packed_dev", "docs/training.md", "docs/benchmarks/rollout2_packed_dev.json", paired_rounds),
    Block("rollout2_pile_dev", "docs/training.md", "docs/benchmarks/rollout2_pile_dev.json", paired_rounds),
    Block("rollout_occupancy_packed_dev", "docs/training.md", "docs/benchmarks/rollout_occupancy_packed_dev.json",
          paired_rounds),
    Block("rollout_data_min3", "docs/training.md", "docs/benchmarks/rollout_data_min3.json", rollout_outcomes),
    Block("rollout2_min3_packed_dev", "docs/training.md", "docs/benchmarks/rollout2_min3_packed_dev.json",
          paired_rounds),
    Block("rollout2_min3_pile_dev", "docs/training.md", "docs/benchmarks/rollout2_min3_pile_dev.json", paired_rounds),
    Block("rollout2_min3_soup_packed_dev", "docs/training.md", "docs/benchmarks/rollout2_min3_soup_packed_dev.json",
          paired_rounds),
    Block("objects_left_min3", "docs/training.md", "docs/benchmarks/objects_left_min3.json", objects_left),
    Block("two_views_packed_dev", "docs/benchmarks.md", "docs/benchmarks/two_views_packed_dev.json", paired_rounds),
    Block("two_views_pile_dev", "docs/benchmarks.md", "docs/benchmarks/two_views_pile_dev.json", paired_rounds),
    Block("rollout_data_2v", "docs/training.md", "docs/benchmarks/rollout_data_2v.json", rollout_outcomes),
    Block("two_view_test_split", "docs/training.md", "docs/benchmarks/two_view_test_split.json", test_figures),
    Block("two_view_trained_packed_dev", "docs/training.md", "docs/benchmarks/two_view_trained_packed_dev.json",
          paired_rounds),
    Block("two_view_trained_one_camera_packed_dev", "docs/training.md",
          "docs/benchmarks/two_view_trained_one_camera_packed_dev.json", paired_rounds),
    Block("rollout_mix_packed_dev", "docs/training.md", "docs/benchmarks/rollout_mix_packed_dev.json", paired_rounds),
    Block("table_scale_iou", "docs/training.md", "docs/benchmarks/table_scale_iou.json", table_scale_iou),
    Block("table_scale_two_views_packed_dev", "docs/benchmarks.md",
          "docs/benchmarks/table_scale_two_views_packed_dev.json", paired_rounds),
    Block("table_scale_two_views_vs_one_packed_dev", "docs/benchmarks.md",
          "docs/benchmarks/table_scale_two_views_vs_one_packed_dev.json", paired_rounds),
    Block("table_scale_one_camera_packed_dev", "docs/benchmarks.md",
          "docs/benchmarks/table_scale_one_camera_packed_dev.json", paired_rounds),
    Block("table_scale_one_camera_pile_dev", "docs/benchmarks.md", "docs/benchmarks/table_scale_one_camera_pile_dev.json",
          paired_rounds),
    *(paired_block(name, "docs/training.md") for name in (
        "table_scale_finetune_packed_dev", "table_scale_members_packed_dev", "table_scale_soup_packed_dev",
        "raw_members_packed_dev", "raw_members_ts_vs_shipped_packed_dev", "raw_members_ts_packed_dev")),
    Block("table_scale_cost", "docs/benchmarks.md", "docs/benchmarks/table_scale_cost.json", table_scale_cost),
    *(paired_block(name, "docs/benchmarks.md") for name in (
        "table_scale_report_packed", "table_scale_served_report_packed", "table_scale_one_ratio_report_packed",
        "table_scale_report_pile", "table_scale_served_report_pile")),
    Block("rollout_mix_parent_packed_dev", "docs/training.md", "docs/benchmarks/rollout_mix_parent_packed_dev.json",
          paired_rounds),
    Block("rollout1_report_progress", "docs/training.md", "docs/benchmarks/report_progress_rollout1.json",
          report_progress),
    Block("served_readme_packed", "README.md", "docs/benchmarks/table_scale_served_report_packed.json", paired_rounds),
    Block("served_readme_pile", "README.md", "docs/benchmarks/table_scale_served_report_pile.json", paired_rounds),
    *(paired_block(name, "docs/benchmarks.md") for name in (
        "served_two_cameras_packed_dev", "served_two_cameras_vs_map_packed_dev", "report_two_cameras_served_packed",
        "report_two_cameras_map_packed")),
    Block("two_camera_latency", "docs/benchmarks.md", "docs/benchmarks/two_camera_latency.json", two_camera_latency),
)


def _markers(name: str) -> tuple[str, str]:
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def render_block(block: Block, root: Path = ROOT) -> str | None:
    """The block's text as the JSON says it (None when the JSON does not exist yet)."""
    source = root / block.source
    if not source.is_file():
        return None
    return "\n".join(block.render(json.loads(source.read_text())))


def update(root: Path = ROOT, check: bool = False) -> list[str]:
    """Rewrite (or, with check, compare) every block; returns the names of blocks that differed."""
    stale = []
    for block in BLOCKS:
        path = root / block.markdown
        begin, end = _markers(block.name)
        text = path.read_text() if path.is_file() else ""
        if begin not in text:
            continue  # the markdown does not carry this block
        body = render_block(block, root)
        if body is None:
            raise FileNotFoundError(f"{block.markdown} has the block {block.name!r} but {block.source} is missing")
        head, rest = text.split(begin, 1)
        if end not in rest:
            raise ValueError(f"{block.markdown}: {begin} without {end}")
        current, tail = rest.split(end, 1)
        if current.strip() != body.strip():
            stale.append(f"{block.markdown}:{block.name}")
            if not check:
                path.write_text(f"{head}{begin}\n{body}\n{end}{tail}")
    return stale


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare only; exit 1 when a block is stale")
    parser.add_argument("--root", type=Path, default=ROOT, help="the repository root")
    args = parser.parse_args(argv)
    stale = update(args.root, check=args.check)
    if args.check and stale:
        print("stale generated tables (run python -m sim_bridge.doc_tables): " + ", ".join(stale), file=sys.stderr)
        return 1
    print(("rewrote " + ", ".join(stale)) if stale else "every generated table matches its JSON")
    return 0


if __name__ == "__main__":
    sys.exit(main())
