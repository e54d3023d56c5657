"""What the arm cell's planner calls a collision against what the simulator then says (issue 11, item 7).

``python -m sim_bridge.sim.planner_confusion --scenes 40 --seed 3000 --candidates 20 --out runs/planner_confusion.json``

Per packed test scene (the benchmark's camera, noise and objects): one plan of the full method with posterior samples
(as ``infer_node`` answers a RequestGrasp with ``num_samples`` = 320), the ranked unique candidates of that answer
(``bayesgrasp_core.candidates.ranked_rows``, what the cell hands to the ExecuteGrasp action), and for each candidate:

* the **planner's verdict**: :func:`bayesgrasp_core.planning.plan_grasp_motion` from the ready pose with the object
  cloud in W as obstacles, exactly as ``planner_node`` runs it: ``accepted``, ``refused: collision`` (IK solutions in
  collision, or a straight segment in collision) or ``refused: other`` (unreachable, no path);
* the **simulator's verdict**: the free hand's dynamic trial of that grasp from the scene's snapshot (the
  benchmark's trial): ``success``, ``collision`` (at the pre-grasp or on the approach) or ``failure`` (missed,
  slipped).

Reported: the confusion matrix over all candidates, the planner's precision and recall as a collision detector, and
three first-grasp success rates on the same scenes: the MAP executed free-hand (the benchmark's ``full``), the arm
cell's choice (the first accepted candidate of the ranked list) and the first accepted candidate when the list has
only ``--cell-candidates`` entries (the cell's former request).
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import platform
import sys
from pathlib import Path

import numpy as np

from bayesgrasp_core.approach import approach_blocked
from bayesgrasp_core.approach_occupancy import approach_occupancy
from bayesgrasp_core.frames import transform_points
from bayesgrasp_core.metrics import wilson_interval
from bayesgrasp_core.perception import PerceptionError, depth_to_cloud_S
from bayesgrasp_core.planning import PANDA_READY_Q, PlanningConfig, plan_grasp_motion, top_down_grasp_pose
from bayesgrasp_core.posterior import (DEFAULT_WEIGHTS_DIR, GraspModels, GraspPosterior, PlanConfig, camera_centre_S,
                                       plan)
from bayesgrasp_core.candidates import ranked_rows
from sim_bridge.sim.geometry import camera_pose_on_sphere
from sim_bridge.sim.gripper import FrankaHand, GraspOutcome
from sim_bridge.sim.harness import HarnessConfig
from sim_bridge.sim.policies import Observation, observation_cloud_S
from sim_bridge.sim.world import SimWorld

__all__ = ["planner_verdict", "sim_verdict", "measure_scene", "summarize", "main"]

PLANNER_VERDICTS = ("accepted", "refused: collision", "refused: other")
SIM_VERDICTS = ("success", "collision", "failure")


def planner_verdict(reason: str | None) -> str:
    """The planner's verdict from plan_grasp_motion's reason (None: it succeeded)."""
    if reason is None:
        return "accepted"
    return "refused: collision" if "collision" in reason else "refused: other"


def sim_verdict(outcome: GraspOutcome) -> str:
    """The simulator's verdict on a free-hand trial."""
    if outcome == GraspOutcome.SUCCESS:
        return "success"
    if outcome in (GraspOutcome.COLLISION_PREGRASP, GraspOutcome.COLLISION_APPROACH):
        return "collision"
    return "failure"


def measure_scene(world: SimWorld, models: GraspModels, cfg: HarnessConfig, planning: PlanningConfig | None,
                  scene_seed: int, candidates: int) -> dict | None:
    """Every ranked candidate of one scene with the simulator's verdict, its log posterior, the observed-cloud check
    (``cloud_blocked``, :mod:`bayesgrasp_core.approach`) and the swept volume's occupancy (``occupancy``,
    :mod:`bayesgrasp_core.approach_occupancy`) and, unless ``planning`` is None, the planner's verdict (None when the
    camera sees no object)."""
    world.new_scene(cfg.scene, seed=scene_seed)
    T_WC = camera_pose_on_sphere(world.workspace, cfg.camera_radius_m, cfg.camera_polar_rad, cfg.camera_azimuth_rad)
    frame = world.render_depth(cfg.camera, T_WC, cfg.noise)
    T_WS = world.workspace.T_WS
    plan_cfg = PlanConfig(seed=scene_seed, approach_weight=0.0)  # the paper's ranking; occupancy read below
    try:
        result = plan(frame.depth_m, frame.K, T_WC, T_WS, models, plan_cfg)
        mask = models.segmenter.mask(frame.depth_m)
        points_S, _ = depth_to_cloud_S(frame.depth_m, mask, frame.K, T_WC, T_WS, plan_cfg.cloud)
    except PerceptionError:
        return None
    cloud_W = transform_points(T_WS, np.asarray(points_S, dtype=float))
    _, rows = ranked_rows(result, candidates)
    h_all = np.vstack([result.h_map[None], *(np.asarray(row.h, dtype=float)[None] for row in rows)])
    yaw_all = np.arctan2(h_all[:, 4], h_all[:, 3])
    table_z = world.workspace.table_height_S_m
    scene_S = observation_cloud_S(Observation(frame.depth_m, frame.K, T_WC, world.workspace))
    blocked = approach_blocked(scene_S, h_all[:, :3], yaw_all, table_z)
    planes = GraspPosterior(models, points_S, plan_cfg, camera_centre_S(T_WC, T_WS)).planes  # the view: see plan()
    occupancy = approach_occupancy(models.occupancy, planes, h_all[:, :3], yaw_all, table_z)
    yaw_WS = math.atan2(T_WS[1, 0], T_WS[0, 0])
    hand = FrankaHand(world, cfg.gripper)
    hand.park()
    state = world.save_state()
    records = []
    for rank, row in enumerate([None] + rows):  # None: the MAP, executed free-hand as the benchmark's `full`
        h = np.asarray(result.h_map if row is None else row.h, dtype=float)
        yaw_S = float(math.atan2(h[4], h[3]))
        world.restore_state(state)
        outcome = hand.execute(h[:3], yaw_S).outcome
        record = {"rank": rank - 1, "sim": sim_verdict(outcome), "sim_outcome": outcome.value,
                  "log_posterior": float(result.log_posterior_map if row is None else row.log_posterior),
                  "cloud_blocked": bool(blocked[rank]), "occupancy": float(occupancy[rank])}
        if row is not None and planning is not None:
            x_W = transform_points(T_WS, h[None, :3])[0]
            motion = plan_grasp_motion(np.array(PANDA_READY_Q), top_down_grasp_pose(x_W, yaw_S + yaw_WS), cloud_W,
                                       planning)
            record["planner"] = planner_verdict(None if motion.success else motion.reason)
            record["planner_reason"] = None if motion.success else motion.reason
        records.append(record)
    hand.close()
    return {"scene_seed": scene_seed, "map": records[0], "candidates": records[1:],
            "map_ranked_first": bool(np.allclose(result.h_map, rows[0].h))}


def _first_accepted(candidates: list[dict], limit: int | None) -> dict | None:
    for c in candidates[:limit]:
        if c["planner"] == "accepted":
            return c
    return None


def summarize(scenes: list[dict], cell_candidates: int) -> dict:
    """Confusion matrix, the planner's precision/recall on collisions, and first-grasp success of three choices."""
    matrix = {p: {s: 0 for s in SIM_VERDICTS} for p in PLANNER_VERDICTS}
    for scene in scenes:
        for c in scene["candidates"]:
            matrix[c["planner"]][c["sim"]] += 1
    refused_coll = matrix["refused: collision"]
    sim_coll = sum(matrix[p]["collision"] for p in PLANNER_VERDICTS)
    said_coll = sum(refused_coll.values())
    n = len(scenes)

    def rate(picks: list[dict | None]) -> dict:
        wins = sum(1 for p in picks if p is not None and p["sim"] == "success")
        return {"success_rate": wins / n if n else 0.0, "ci95": list(wilson_interval(wins, n)),
                "no_accepted_candidate": sum(p is None for p in picks)}

    return {
        "scenes": n,
        "candidates": sum(len(s["candidates"]) for s in scenes),
        "map_ranked_first": sum(bool(s.get("map_ranked_first")) for s in scenes),
        "confusion": matrix,
        "planner_collision_precision": refused_coll["collision"] / said_coll if said_coll else None,
        "planner_collision_recall": refused_coll["collision"] / sim_coll if sim_coll else None,
        "accepted_success_rate": (matrix["accepted"]["success"] / sum(matrix["accepted"].values())
                                  if sum(matrix["accepted"].values()) else None),
        "refused_success_rate": (sum(matrix[p]["success"] for p in PLANNER_VERDICTS[1:])
                                 / max(1, sum(sum(matrix[p].values()) for p in PLANNER_VERDICTS[1:]))),
        "first_grasp": {
            "map_free_hand": rate([s["map"] for s in scenes]),
            "arm_cell_choice": rate([_first_accepted(s["candidates"], None) for s in scenes]),
            f"arm_cell_choice_first_{cell_candidates}": rate([_first_accepted(s["candidates"], cell_candidates)
                                                                for s in scenes]),
        },
    }


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=40)
    parser.add_argument("--seed", type=int, default=3000, help="first scene seed (development range)")
    parser.add_argument("--candidates", type=int, default=20, help="ranked candidates per scene (the cell's request)")
    parser.add_argument("--cell-candidates", type=int, default=5, help="a shorter list to compare with")
    parser.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS_DIR)
    parser.add_argument("--out", type=Path, default=Path("runs/planner_confusion.json"))
    args = parser.parse_args(argv)
    if args.scenes < 1 or args.candidates < 1 or args.cell_candidates < 1:
        parser.error("--scenes, --candidates and --cell-candidates must be >= 1")
    from tqdm.auto import tqdm

    models = GraspModels.load(args.weights)
    cfg, planning = HarnessConfig(), PlanningConfig()
    world = SimWorld(seed=args.seed)
    try:
        scenes = [r for s in tqdm(range(args.seed, args.seed + args.scenes), desc="scenes")
                  if (r := measure_scene(world, models, cfg, planning, s, args.candidates)) is not None]
    finally:
        world.close()
    summary = summarize(scenes, args.cell_candidates)
    summary.update(date=datetime.date.today().isoformat(), machine=f"{platform.system()} {platform.machine()}",
                   weights=str(args.weights), first_seed=args.seed, candidates_per_scene=args.candidates)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"summary": summary, "scenes": scenes}, indent=1))
    print(f"{summary['candidates']} candidates on {summary['scenes']} scenes; rows: planner, columns: simulator")
    print(f"{'':20s}" + "".join(f"{s:>11s}" for s in SIM_VERDICTS))
    for p in PLANNER_VERDICTS:
        print(f"{p:20s}" + "".join(f"{summary['confusion'][p][s]:11d}" for s in SIM_VERDICTS))
    for name, r in summary["first_grasp"].items():
        print(f"first grasp, {name}: {100 * r['success_rate']:.1f} % [{100 * r['ci95'][0]:.1f}, "
              f"{100 * r['ci95'][1]:.1f}] (no accepted candidate in {r['no_accepted_candidate']} scenes)")
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
