r"""Offline: would the occupancy network's reading of the swept volume have avoided the posterior's failed first
grasps? The approach gate chosen on labelled candidates (issue 11).

``python -m sim_bridge.sim.occupancy_gate --weights weights/candidates/round12 --data data/gated_test_packed
data/hidden_test_pile --cloud shard true_mask unet --out docs/benchmarks/occupancy_gate_offline.json``

A single side view does not show where the back of an object ends, and the far finger of most failed grasps lands
there (docs/training.md, "The unseen side as a prior"). The occupancy network of the paper's prior (Sec. III,
"Priors") is trained on the whole scene's occupancy, the unseen side included. Each candidate's approach occupancy is

.. math:: a(h) = \max_{p \in V(h)} p(o{=}1 \mid p, P),

the maximum over the hand's swept volume V(h) from the pre-grasp down to the grasp
(:func:`bayesgrasp_core.approach_occupancy.approach_occupancy`, on the planes P of the object cloud the candidates
were planned on). The gate :math:`\tau` takes, per scene, the first of its first ``--top`` posterior trials (the
proposing weights' ranked candidates, the MAP first, each executed from the same state:
:mod:`sim_bridge.sim.hidden_side`) with :math:`a(h) \le \tau`, the MAP when none is, and pairs it with the MAP by
the sign test; with ``--hidden-depth`` d > 0 a second row per gate also blocks what the object cloud continued d
behind itself blocks
(:func:`bayesgrasp_core.approach.continue_behind`). It also reports the AUC of :math:`-a(h)` for the trials'
success over all of the candidates (the members' log ratio scores about 0.77 on the same kind of candidates:
docs/training.md, "Packed round 11").

The cloud the planes are encoded from (``--cloud``): ``shard``, the shard's ``points_S`` (the simulator's object mask,
what the models were trained on); ``true_mask``, the shard's rounded depth (``depth_mm``) under the simulator's mask
through plan()'s cloud stage (:func:`bayesgrasp_core.perception.depth_to_cloud_S`); ``unet``, the same frame under
the weights' U-Net mask, what plan() encodes when it serves. Scenes where a mask leaves too few points are skipped.

This chooses the gate of the ``full_gated`` method (:data:`bayesgrasp_core.plan_types.APPROACH_GATE`) on development
data; the benchmark then measures the method itself on development seeds (docs/training.md, "The occupancy gate").
The weights must not have been trained on the data's scenes for the figures to say how it generalises.
"""

from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path

import numpy as np
import torch

from bayesgrasp_core.approach import HandGeometry, HiddenSide, approach_blocked, continue_behind
from bayesgrasp_core.approach_occupancy import approach_occupancy
from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.frames import camera_centre_S
from bayesgrasp_core.perception import CloudConfig, PerceptionError, depth_to_cloud_S
from bayesgrasp_core.posterior import GraspModels, GraspPosterior, WeightsError
from bayesgrasp_core.train.common import binary_auc, save_json
from sim_bridge.sim.geometry import WorkspaceConfig
from sim_bridge.sim.hidden_side import ALONG_DEG, KEYS, TOP, choice_row, map_summary, posterior_top
from sim_bridge.sim.view_outcomes import closing_view_angle_deg

__all__ = ["CLOUDS", "GATES", "scene_cloud_S", "summarize", "evaluate", "main"]

GATES = (0.05, 0.1, 0.15, 0.2, 0.3, 0.4)
"""The gates tau measured by default (probabilities)."""
CLOUDS = ("shard", "true_mask", "unet")
"""The clouds the planes can be encoded from (see the module docstring)."""
HIDDEN_DEPTH_M = 0.03
"""The continuation of the union rows by default (full_hidden's HiddenSide.depth_m)."""


def summarize(occupancy: np.ndarray, hidden: np.ndarray | None, success: np.ndarray, along: np.ndarray,
              gates: tuple[float, ...]) -> dict:
    """occupancy (S, K) in [0, 1], hidden (S, K) bool or None, success, along (S, K) bool, K candidates per scene
    (the MAP first): a row per gate (and per gate with the continued cloud's verdict added when hidden is given)."""
    rows = [{"gate": t, **choice_row(occupancy > t, success, along)} for t in gates]
    union = [] if hidden is None else [{"gate": t, **choice_row((occupancy > t) | hidden, success, along)}
                                       for t in gates]
    return {**map_summary(success), "auc_free_occupancy": binary_auc(-occupancy.ravel(), success.ravel()),
            "gates": rows, **({} if hidden is None else {"hidden_only": choice_row(hidden, success, along),
                                                        "gates_with_hidden": union})}


def scene_cloud_S(scenes: dict[str, np.ndarray], s: int, models: GraspModels, cloud: str) -> np.ndarray | None:
    """The object cloud (N, 3) in S of scene s that ``cloud`` names (see the module docstring); None when the mask
    leaves too few points."""
    if cloud == "shard":
        return scenes["points_S"][s].astype(np.float64)
    depth_m = scenes["depth_mm"][s].astype(np.float64) / 1000.0
    mask = scenes["mask"][s] > 0 if cloud == "true_mask" else models.segmenter.mask(depth_m)
    try:
        return depth_to_cloud_S(depth_m, mask, scenes["K"][s], scenes["T_WC"][s], scenes["T_WS"][s], CloudConfig())[0]
    except PerceptionError:
        return None


def evaluate(directory: Path, models: GraspModels, gates: tuple[float, ...], top: int, hidden_depth_m: float,
             table_z_S_m: float, max_scenes: int | None, cloud: str = "shard") -> dict:
    """:func:`summarize` over the scenes of one data directory with at least ``top`` posterior trials."""
    hand = HandGeometry()
    occupancy, hidden, success, along = [], [], [], []
    keys = KEYS if cloud == "shard" else [*KEYS, "depth_mm", "mask", "K"]
    for scenes, s, rows in posterior_top(directory, keys, top, max_scenes):
        cloud_S = scene_cloud_S(scenes, s, models, cloud)
        if cloud_S is None:
            continue
        h = scenes["grasp_h"][s, rows].astype(np.float64)
        camera_S = camera_centre_S(scenes["T_WC"][s], scenes["T_WS"][s])
        yaw = np.arctan2(h[:, 4], h[:, 3])
        planes = GraspPosterior(models, cloud_S, viewpoint_S=camera_S).planes
        occupancy.append(approach_occupancy(models.occupancy, planes, h[:, :3], yaw, table_z_S_m, hand))
        if hidden_depth_m > 0.0:
            cloud_behind = continue_behind(cloud_S, camera_S, table_z_S_m, HiddenSide(depth_m=hidden_depth_m), hand)
            hidden.append(approach_blocked(cloud_behind, h[:, :3], yaw, table_z_S_m, hand))
        success.append(scenes["grasp_success"][s, rows].astype(bool))
        along.append(closing_view_angle_deg(h, camera_S[None]) < ALONG_DEG)
    return summarize(np.array(occupancy), np.array(hidden) if hidden else None, np.array(success),
                     np.array(along), gates)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", nargs="+", type=Path, required=True, help="data directories (--posterior-pick top)")
    parser.add_argument("--weights", type=Path, required=True, help="whose occupancy network reads the swept volume")
    parser.add_argument("--gates", nargs="+", type=float, default=list(GATES), help="tau, each in (0, 1)")
    parser.add_argument("--hidden-depth", type=float, default=HIDDEN_DEPTH_M,
                        help="metres the union rows continue the cloud (0: no union rows)")
    parser.add_argument("--cloud", choices=CLOUDS, nargs="+", default=["shard"],
                        help="the clouds the planes are encoded from, one table each (see above)")
    parser.add_argument("--top", type=int, default=TOP)
    parser.add_argument("--max-scenes", type=int, default=None)
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.top < 2 or args.hidden_depth < 0 or not all(0.0 < t < 1.0 for t in args.gates):
        parser.error("--top must be at least 2, --hidden-depth >= 0 and every gate in (0, 1)")
    try:
        models = GraspModels.load(args.weights)
    except (WeightsError, OSError) as err:
        parser.error(str(err))
    if models.reads_depth:
        parser.error(f"{args.weights}: these weights read the depth frame, which the shards' clouds do not carry")
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    gates, table_z = tuple(args.gates), WorkspaceConfig().table_height_S_m
    result = {"date": datetime.date.today().isoformat(), "machine": machine_description(), "top": args.top,
              "weights": str(args.weights), "weights_fingerprint": models.fingerprint(),
              "hidden_depth_m": args.hidden_depth, "along_view_deg": ALONG_DEG,
              "command": "python -m sim_bridge.sim.occupancy_gate " + " ".join(sys.argv[1:] if argv is None else argv),
              "data": {}}
    for directory, cloud in ((d, c) for d in args.data for c in args.cloud):
        summary = evaluate(directory, models, gates, args.top, args.hidden_depth, table_z, args.max_scenes, cloud)
        name = str(directory) if args.cloud == ["shard"] else f"{directory} ({cloud})"
        result["data"][name] = {"cloud": cloud, **summary}
        print(f"{name}: {summary['scenes']} scenes, MAP {100 * summary['map_success_rate']:.1f} %, AUC of the "
              f"free occupancy {summary['auc_free_occupancy']:.3f}")
        for key in ("gates", "gates_with_hidden"):
            for row in summary.get(key, []):
                print(f"  tau = {row['gate']:.2f}{' or hidden' if key != 'gates' else ''}: blocked "
                      f"{100 * row['blocked_share']:.0f} %, first free {100 * row['first_free_success_rate']:.1f} % "
                      f"(only it {row['only_it']}, only the MAP {row['only_map']}, p = {row['sign_test_p']:.2g})")
    if args.out is not None:
        save_json(args.out, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
