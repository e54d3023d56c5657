r"""Where the hand meets the object on a failed approach, as the camera sees it (issue 11: what collides).

``python -m sim_bridge.sim.collision_sides --run LABEL runs/X/packed/full [--run ...] --out
docs/benchmarks/collision_sides.json``

The harness records for every collision what the hand touched (``touched``: the table, the *target*, an object whose
axis-aligned box holds the grasp point, or another object) and where (``contact_S``, the mean contact point, metres
in S; :mod:`sim_bridge.sim.gripper`). The camera of the run (``run_config.json``: radius, polar and azimuth angles,
:func:`~sim_bridge.sim.geometry.camera_pose_on_sphere`) sees the grasp point x along the horizontal unit vector

    v = (x - c)_xy / |(x - c)_xy|,   c the camera's centre in S,

so the contact point p lies on the **far side** of the grasp (the side the single view sees least of, or not at all)
when (p - x)_xy . v > ``near_m`` (default 5 mm), on the **near side** when below -``near_m``, and **level** between
(a contact on the finger that crosses the view, or straight under the grasp). A collision with the target on its
far side is the object extending further behind what the view saw (the hidden side), on its near side an error the
view could have caught. Per run: the collisions by touched kind and side, and their share.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from bayesgrasp_core.approach_slide import closing_axis_S
from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.frames import invert_transform, pose7_to_matrix
from bayesgrasp_core.train.common import save_json
from sim_bridge.sim.geometry import WorkspaceConfig, camera_pose_on_sphere
from sim_bridge.sim.harness import read_jsonl

__all__ = ["NEAR_M", "SIDES", "contact_side", "camera_centre_S", "collision_sides", "render", "main"]

NEAR_M = 0.005
"""Contacts within this distance of the grasp point along the view (metres) count as level with it."""
SIDES = ("far", "level", "near")


def contact_side(grasp_S: np.ndarray, contact_S: np.ndarray, camera_S: np.ndarray, near_m: float = NEAR_M) -> str:
    """"far", "level" or "near": where ``contact_S`` lies from ``grasp_S`` along the camera's horizontal view of the
    grasp (each (3,), metres in S; ``camera_S`` the camera's centre)."""
    view_xy = np.asarray(grasp_S, dtype=float)[:2] - np.asarray(camera_S, dtype=float)[:2]
    norm = float(np.linalg.norm(view_xy))
    if norm == 0.0:
        return "level"  # straight under the camera: no side
    along_m = float(np.dot(np.asarray(contact_S, dtype=float)[:2] - np.asarray(grasp_S, dtype=float)[:2],
                           view_xy / norm))
    return "far" if along_m > near_m else ("near" if along_m < -near_m else "level")


def camera_centre_S(run_config: dict) -> np.ndarray:
    """The camera's centre in S (3,), metres, from a run's record: its harness's camera pose when it names one, else
    its sphere angles (:func:`sim_bridge.sim.harness.camera_pose_W`), around the default workspace the harness uses."""
    harness = run_config["harness"]
    workspace = WorkspaceConfig()
    if harness.get("camera_pose_W") is not None:
        T_WC = pose7_to_matrix(harness["camera_pose_W"])
    else:
        T_WC = camera_pose_on_sphere(workspace, harness["camera_radius_m"], harness["camera_polar_rad"],
                                     harness["camera_azimuth_rad"])
    return (invert_transform(workspace.T_WS) @ T_WC)[:3, 3]


def collision_sides(rounds: list[dict], camera_S: np.ndarray, near_m: float = NEAR_M) -> dict:
    """Over every attempt of the rounds (as in rounds.jsonl): grasps, collisions, and the collisions that record a
    contact point counted by "KIND SIDE" (KIND as in ``touched``, several joined by " and "); over those, the median
    distance of the contact from the grasp point along the closing axis (``median_closing_offset_m``) and the median
    |cos| of the angle between the closing axis and the horizontal view (``median_closing_view_cos``: 1 when the hand
    closes along the line of sight)."""
    grasps = collisions = 0
    counts: Counter = Counter()
    offsets_m, view_cos = [], []
    for r in rounds:
        for attempt in r["attempts"]:
            grasps += 1
            if not attempt["outcome"].startswith("collision"):
                continue
            collisions += 1
            if "contact_S" not in attempt:
                continue
            grasp_S, contact_S = np.asarray(attempt["x_S"], dtype=float), np.asarray(attempt["contact_S"], dtype=float)
            side = contact_side(grasp_S, contact_S, camera_S, near_m)
            counts[f"{' and '.join(attempt.get('touched', ['unknown']))} {side}"] += 1
            closing = closing_axis_S(float(attempt["yaw_rad"]))[:2]
            view_xy = grasp_S[:2] - np.asarray(camera_S, dtype=float)[:2]
            offsets_m.append(abs(float(np.dot(contact_S[:2] - grasp_S[:2], closing))))
            view_cos.append(abs(float(np.dot(closing, view_xy))) / max(float(np.linalg.norm(view_xy)), 1e-9))
    located = sum(counts.values())
    return {"grasps": grasps, "collisions": collisions, "located": located,
            "by_kind_and_side": dict(counts.most_common()),
            "share": {key: n / located for key, n in counts.most_common()} if located else {},
            "median_closing_offset_m": float(np.median(offsets_m)) if offsets_m else None,
            "median_closing_view_cos": float(np.median(view_cos)) if view_cos else None}


def render(result: dict) -> list[str]:
    """The table of a written JSON (``python -m sim_bridge.doc_tables``): per run, the collisions by what and where."""
    keys = sorted({k for run in result["runs"].values() for k in run["by_kind_and_side"]},
                  key=lambda k: (-sum(run["by_kind_and_side"].get(k, 0) for run in result["runs"].values()), k))
    lines = [f"Measured {result['date']} on {result['machine']}: the collisions of each run by what the hand touched "
             f"and on which side of the grasp point the contact lay along the camera's view (level within "
             f"{1000 * result['near_m']:.0f} mm; `sim_bridge.sim.collision_sides`).", "",
             "| run | grasps | collisions | " + " | ".join(keys) + " | contact from the grasp point along the "
             "closing axis (median) | closing axis to view, abs cos (median) |", "|---" * (5 + len(keys)) + "|"]
    for label, run in result["runs"].items():
        counts = [run["by_kind_and_side"].get(k, 0) for k in keys]
        lines.append(f"| {label} (`{run['method']}`, {run['scene_type']}) | {run['grasps']} | {run['collisions']} | "
                     + " | ".join(f"{n} ({100 * n / run['located']:.0f} %)" for n in counts)
                     + f" | {1000 * run['median_closing_offset_m']:.0f} mm | {run['median_closing_view_cos']:.2f} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", nargs=2, action="append", required=True, metavar=("LABEL", "DIR"),
                        help="a label and a run directory (rounds.jsonl, run_config.json)")
    parser.add_argument("--near-m", type=float, default=NEAR_M, help="contacts this close along the view are level")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    if args.near_m < 0:
        parser.error(f"--near-m must be >= 0, got {args.near_m}")
    runs = {}
    for label, directory in args.run:
        path = Path(directory)
        if not (path / "rounds.jsonl").is_file() or not (path / "run_config.json").is_file():
            parser.error(f"{path}: no rounds.jsonl and run_config.json (a benchmark run directory)")
        config = json.loads((path / "run_config.json").read_text())
        result = collision_sides(read_jsonl(path / "rounds.jsonl"), camera_centre_S(config), args.near_m)
        if result["located"] == 0:
            parser.error(f"{path}: no collision records a contact point (runs before session 23 do not)")
        runs[label] = {"dir": str(path), "method": config.get("method"), "scene_type": config["harness"]["scene"][
            "scene_type"], **result}
        print(f"{label}: {result['collisions']} collisions in {result['grasps']} grasps; " + ", ".join(
            f"{key} {n}" for key, n in result["by_kind_and_side"].items()))
    save_json(args.out, {"date": datetime.date.today().isoformat(), "machine": machine_description(),
                         "near_m": args.near_m, "runs": runs})
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
