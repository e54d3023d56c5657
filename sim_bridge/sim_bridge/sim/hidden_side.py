r"""Offline: would the unseen side as a prior have avoided the posterior's failed first grasps? (issue 11)

``python -m sim_bridge.sim.hidden_side --data data/round9_packed_top data/round10_pile_top
--out docs/benchmarks/hidden_side_offline.json``

The data engine's ``--posterior-pick top`` trials are a model's own ranked candidates (its MAP first, then its best
gHMC samples by log posterior), each executed from the same state of its scene. So the success of any choice among a
scene's first ``--top`` of them is measured without a new simulation. For each depth d this chooses, per scene, the
first of them whose top-down approach is free (:func:`bayesgrasp_core.approach.approach_blocked`, the hand's swept
volume) in the object cloud continued d away from the camera (:func:`bayesgrasp_core.approach.continue_behind`;
d = 0 is the object cloud alone), the MAP when none is, and pairs it with the MAP by the sign test. It also reports
the share of candidates the test calls blocked (all of them, and those closing along the view:
:func:`sim_bridge.sim.view_outcomes.closing_view_angle_deg` below ``ALONG_DEG``) and their success rate when free
and when blocked. The object cloud is the shard's ``points_S`` (2048 points of the simulator's object mask; the
``full_hidden`` method continues the 2048 points of the U-Net's mask that plan() encodes).

This chooses the depth of the ``full_hidden`` method (:mod:`sim_bridge.sim.methods`) on development data; the
benchmark then measures the method itself on development seeds (docs/training.md, "The unseen side as a prior").
"""

from __future__ import annotations

import argparse
import datetime
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bayesgrasp_core.approach import HandGeometry, HiddenSide, approach_blocked, continue_behind
from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.frames import camera_centre_S
from bayesgrasp_core.metrics import wilson_interval
from bayesgrasp_core.train.common import load_scenes, proposal_indices, save_json
from sim_bridge.sim.approach_ranking import sign_test_p
from sim_bridge.sim.geometry import WorkspaceConfig
from sim_bridge.sim.view_outcomes import closing_view_angle_deg

__all__ = ["choice_row", "map_summary", "posterior_top", "scene_choices", "summarize", "main"]

DEPTHS_M = (0.0, 0.01, 0.02, 0.03, 0.04, 0.06)
TOP = 10
"""Candidates per scene the choice looks at (the MAP and the best-ranked samples)."""
ALONG_DEG = 30.0
"""Candidates whose closing axis is within this of the horizontal viewing direction close "along the view"."""
KEYS = ["points_S", "T_WC", "T_WS", "grasp_h", "grasp_success"]
POSTERIOR = "posterior"


def scene_choices(cloud_S: np.ndarray, camera_S: np.ndarray, h: np.ndarray, table_z_S_m: float,
                  depths_m: tuple[float, ...], hand: HandGeometry) -> np.ndarray:
    """(D, C) bool: which of the candidates h (C, 5) each depth's test calls blocked."""
    yaw = np.arctan2(h[:, 4], h[:, 3])
    return np.stack([approach_blocked(continue_behind(cloud_S, camera_S, table_z_S_m, HiddenSide(depth_m=d), hand),
                                      h[:, :3], yaw, table_z_S_m, hand) for d in depths_m])


def choice_row(blocked: np.ndarray, success: np.ndarray, along: np.ndarray) -> dict:
    """blocked, success, along (S, K) bool, K candidates per scene (the MAP first): the first free candidate of each
    scene (the MAP when none is) against the MAP, with the share the test blocks and the sign test."""
    map_ok = success[:, 0]
    first = np.argmax(~blocked, axis=1)  # the first free one; 0 (the MAP) when none is
    chosen = success[np.arange(len(success)), first]
    only_it, only_map = int((chosen & ~map_ok).sum()), int((~chosen & map_ok).sum())
    return {"blocked_share": float(blocked.mean()),
            "blocked_share_along_view": float(blocked[along].mean()) if along.any() else None,
            "success_rate_free": float(success[~blocked].mean()) if (~blocked).any() else None,
            "success_rate_blocked": float(success[blocked].mean()) if blocked.any() else None,
            "first_free_success_rate": float(chosen.mean()),
            "first_free_ci95": list(wilson_interval(int(chosen.sum()), len(chosen))),
            "only_it": only_it, "only_map": only_map, "sign_test_p": sign_test_p(only_it, only_map)}


def map_summary(success: np.ndarray) -> dict:
    """success (S, K) bool, the MAP first: the scene count and the MAP's success rate with its interval."""
    map_ok = success[:, 0]
    return {"scenes": int(len(success)), "map_success_rate": float(map_ok.mean()),
            "map_ci95": list(wilson_interval(int(map_ok.sum()), len(map_ok)))}


def summarize(blocked: np.ndarray, success: np.ndarray, along: np.ndarray, depths_m: tuple[float, ...]) -> dict:
    """blocked (S, D, K), success (S, K), along (S, K) bool, K candidates per scene (the MAP first): a row per depth."""
    rows = [{"depth_m": d, **choice_row(blocked[:, j], success, along)} for j, d in enumerate(depths_m)]
    return {**map_summary(success), "depths": rows}


def posterior_top(directory: Path, keys: list[str], top: int,
                  max_scenes: int | None) -> Iterator[tuple[dict[str, np.ndarray], int, np.ndarray]]:
    """(the shards' scenes, a scene index, the rows of its first ``top`` posterior trials) for every scene of one data
    directory with at least ``top`` of them and a valid object cloud (with a progress bar); SystemExit when none has."""
    try:
        index = int(proposal_indices([directory], [POSTERIOR])[0, 0])
    except ValueError as err:
        raise SystemExit(f"{err} (generate it with --posterior-pick top)") from None
    scenes = load_scenes(directory, [*keys, "grasp_proposal", "points_valid"], max_scenes)
    posterior = scenes["grasp_proposal"] == index
    found = 0
    for s in tqdm(range(len(posterior)), desc=Path(directory).name, unit="scene"):
        rows = np.flatnonzero(posterior[s])[:top]
        if len(rows) == top and scenes["points_valid"][s] > 0:
            found += 1
            yield scenes, s, rows
    if not found:
        raise SystemExit(f"{directory}: no scene has {top} posterior trials (generate it with --posterior-pick top)")


def evaluate(directory: Path, depths_m: tuple[float, ...], top: int, table_z_S_m: float,
             max_scenes: int | None) -> dict:
    """:func:`summarize` over the scenes of one data directory with at least ``top`` posterior trials."""
    hand = HandGeometry()
    blocked, success, along = [], [], []
    for scenes, s, rows in posterior_top(directory, KEYS, top, max_scenes):
        h = scenes["grasp_h"][s, rows].astype(np.float64)
        camera_S = camera_centre_S(scenes["T_WC"][s], scenes["T_WS"][s])
        cloud_S = scenes["points_S"][s].astype(np.float64)
        blocked.append(scene_choices(cloud_S, camera_S, h, table_z_S_m, depths_m, hand))
        success.append(scenes["grasp_success"][s, rows].astype(bool))
        along.append(closing_view_angle_deg(h, camera_S[None]) < ALONG_DEG)
    return summarize(np.array(blocked), np.array(success), np.array(along), depths_m)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", nargs="+", type=Path, required=True, help="data directories (--posterior-pick top)")
    parser.add_argument("--depths", nargs="+", type=float, default=list(DEPTHS_M), help="d in metres (0: the frame)")
    parser.add_argument("--top", type=int, default=TOP)
    parser.add_argument("--max-scenes", type=int, default=None)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.top < 2 or any(d < 0 for d in args.depths):
        parser.error("--top must be at least 2 and every depth >= 0")
    depths = tuple(args.depths)
    table_z = WorkspaceConfig().table_height_S_m
    result = {"date": datetime.date.today().isoformat(), "machine": machine_description(), "top": args.top,
              "along_view_deg": ALONG_DEG, "command": "python -m sim_bridge.sim.hidden_side " + " ".join(
                  sys.argv[1:] if argv is None else argv), "data": {}}
    for directory in args.data:
        summary = evaluate(directory, depths, args.top, table_z, args.max_scenes)
        result["data"][str(directory)] = summary
        print(f"{directory}: {summary['scenes']} scenes, MAP {100 * summary['map_success_rate']:.1f} %")
        for row in summary["depths"]:
            along = row["blocked_share_along_view"]
            print(f"  d = {100 * row['depth_m']:.0f} cm: blocked {100 * row['blocked_share']:.0f} % "
                  f"(along the view {'-' if along is None else f'{100 * along:.0f} %'}), first free "
                  f"{100 * row['first_free_success_rate']:.1f} % (only it {row['only_it']}, only the MAP "
                  f"{row['only_map']}, p = {row['sign_test_p']:.2g})")
    if args.out is not None:
        save_json(args.out, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
