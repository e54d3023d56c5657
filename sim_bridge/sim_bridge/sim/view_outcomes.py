r"""How the outcome of the posterior's executed candidates depends on where the camera looked from (issue 11).

``python -m sim_bridge.sim.view_outcomes --data data/round8_sparse_top data/round9_packed_top
--out docs/benchmarks/view_outcomes.json``

One side view leaves every object's far side unseen. For a top-down grasp at x with closing axis
:math:`a = (\sin t, -\cos t)` and the camera's optical centre c (both in S), the angle between the closing axis and
the horizontal viewing direction

.. math:: \alpha = \arccos \frac{|(x - c)_{xy} \cdot a|}{\lVert (x - c)_{xy} \rVert} \in [0, 90^\circ]

is 0 when the jaw closes along the view (one finger comes down on the side the camera did not see) and 90 deg when
it closes across it (both fingers beside what was seen). The data engine draws a random camera azimuth per scene, so
the angle of a scene's grasps is independent of its objects. Binned by alpha, for the posterior proposal's trials
(``--posterior-pick top``: the proposing weights' MAP first, then their best samples), this reports the success
rate and the outcome shares of the MAP alone and of all the posterior's candidates, with Wilson intervals.

A flat curve says the ratio already accounts for the view; a slope says the members cannot tell the unseen side
(their planes encode the points alone), which ``RatioConfig.view_inputs`` and ``ConvONetConfig.view_inputs`` address.

Whether the slope can be had by choosing the yaw alone: ``prefer_across`` executes, per scene, the first of the
posterior's first ``PREFER_TOP`` candidates whose alpha is at least ``PREFER_MIN_DEG`` (the MAP when none is), paired
with the MAP by the sign test. If it does not beat the MAP, the angle marks objects the single view leaves hard
(their graspable sides face along the view), not a yaw the choice could avoid.

Whether the members know it (``--weights DIR``): every bin also gets the ensemble's mean predicted success
probability, :math:`\sigma(\overline{f_1 - f_0} + \mathrm{logit}\,\bar s)` with :math:`\bar s` the data's success
rate (:func:`bayesgrasp_core.train.ratio.success_probability`, the calibration of ``train.ratio``), and the AUC of
:math:`\overline{f_1}` inside the bin. A predicted column that falls with the angle as the observed one does says the
members see the view's risk; a flat one says they do not, and then no choice by their score avoids it. Weights
trained on the data score them optimistically; with the proposing weights the MAP rows are their own decisions.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from pathlib import Path

import numpy as np
import torch

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.metrics import wilson_interval
from bayesgrasp_core.posterior import GraspModels, WeightsError
from bayesgrasp_core.train.common import (binary_auc, load_scenes, proposal_indices, save_json, scene_viewpoints_S,
                                          SOURCE_KEY)
from bayesgrasp_core.train.ratio import DEPTH_KEYS, encode_scenes, member_logits, scene_depth_views, success_probability
from sim_bridge.sim.approach_ranking import sign_test_p

__all__ = ["closing_view_angle_deg", "summarize", "predicted_success", "main"]

BIN_EDGES_DEG = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0)
"""Bins of the closing-axis-to-view angle alpha."""
PREFER_TOP = 10
"""Candidates per scene the ``prefer_across`` choice looks at (the MAP and the best-ranked samples)."""
PREFER_MIN_DEG = 45.0
"""The least alpha ``prefer_across`` accepts."""


def closing_view_angle_deg(grasp_h: np.ndarray, camera_S: np.ndarray) -> np.ndarray:
    """alpha (see the module docstring) of grasps grasp_h (..., 5) = (x, y, z, cos t, sin t) in S seen from
    camera_S (..., 3) in S (broadcast over the grasps), degrees in [0, 90]."""
    view = grasp_h[..., :2] - camera_S[..., :2]
    norm = np.maximum(np.linalg.norm(view, axis=-1), 1e-9)
    along = np.abs(view[..., 0] * grasp_h[..., 4] - view[..., 1] * grasp_h[..., 3]) / norm
    return np.degrees(np.arccos(np.clip(along, 0.0, 1.0)))


def _bins(angle: np.ndarray, success: np.ndarray, outcome: np.ndarray, outcome_names: list[str],
          scores: tuple[np.ndarray, np.ndarray] | None = None) -> list[dict]:
    """Rows per angle bin; with scores (predicted probability, ensemble f_1), each like angle, also the members'
    prediction and ranking inside the bin."""
    rows = []
    for lo, hi in zip(BIN_EDGES_DEG[:-1], BIN_EDGES_DEG[1:]):
        sel = (angle >= lo) & ((angle < hi) | (hi == BIN_EDGES_DEG[-1]))
        k, n = int(success[sel].sum()), int(sel.sum())
        counts = np.bincount(outcome[sel], minlength=len(outcome_names))
        row = {"angle_deg": [lo, hi], "trials": n, "success_rate": k / n if n else None,
               "success_rate_ci95": list(wilson_interval(k, n)) if n else None,
               "outcome_shares": {name: float(c / n) if n else None for name, c in zip(outcome_names, counts)}}
        if scores is not None:
            prob, f1 = scores
            row["predicted_success"] = float(prob[sel].mean()) if n else None
            row["auc"] = binary_auc(f1[sel], success[sel]) if 0 < k < n else None
        rows.append(row)
    return rows


def summarize(scenes: dict[str, np.ndarray], posterior_index: np.ndarray, outcome_names: list[str],
              scores: tuple[np.ndarray, np.ndarray] | None = None) -> dict:
    """scenes as :func:`load_scenes` returns them with grasp_h, grasp_success, grasp_outcome, grasp_proposal, T_WC,
    T_WS; posterior_index (D,) each source directory's index of the posterior proposal. The MAP is each scene's first
    posterior trial. scores: :func:`predicted_success` on the same trials, or None."""
    camera_S = scene_viewpoints_S(scenes["T_WC"], scenes["T_WS"]).astype(np.float64)[:, None]  # (S, 1, 3)
    angle = closing_view_angle_deg(scenes["grasp_h"].astype(np.float64), camera_S)
    is_posterior = scenes["grasp_proposal"] == posterior_index[scenes[SOURCE_KEY]][:, None]
    first = is_posterior & (np.cumsum(is_posterior, axis=1) == 1)
    success, outcome = scenes["grasp_success"].astype(bool), scenes["grasp_outcome"].astype(np.int64)

    def picked(sel: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        return None if scores is None else (scores[0][sel], scores[1][sel])

    return {"scenes_with_posterior_trials": int(is_posterior.any(axis=1).sum()),
            "map": _bins(angle[first], success[first], outcome[first], outcome_names, picked(first)),
            "all_posterior": _bins(angle[is_posterior], success[is_posterior], outcome[is_posterior], outcome_names,
                                   picked(is_posterior)),
            "prefer_across": _prefer_across(angle, success, is_posterior)}


def predicted_success(models: GraspModels, scenes: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The ensemble's predicted success probability and mean f_1 for every trial (S, T) of scenes (with points_S,
    T_WC, T_WS, grasp_h, grasp_success; and ``DEPTH_KEYS`` for weights that read the depth frame)."""
    planes = encode_scenes(models.occupancy, scenes["points_S"].astype(np.float32), T_WC=scenes["T_WC"],
                           T_WS=scenes["T_WS"])
    members = list(models.ratio.members)
    if models.reads_depth:
        planes = planes.with_depth(scene_depth_views(scenes, members[0].config.depth_stride))
    f = member_logits(models.occupancy, members, planes, scenes["grasp_h"].astype(np.float32))
    base = float(np.clip(scenes["grasp_success"].mean(), 1e-3, 1 - 1e-3))
    return success_probability((f[..., 1] - f[..., 0]).mean(0), base), f[..., 1].mean(0)


def _prefer_across(angle: np.ndarray, success: np.ndarray, is_posterior: np.ndarray) -> dict:
    """The first of each scene's first PREFER_TOP posterior candidates with alpha >= PREFER_MIN_DEG, against the MAP."""
    picked, first = [], []
    for s in np.flatnonzero(is_posterior.any(axis=1)):
        rows = np.flatnonzero(is_posterior[s])[:PREFER_TOP]
        across = rows[angle[s, rows] >= PREFER_MIN_DEG]
        picked.append(success[s, across[0] if len(across) else rows[0]])
        first.append(success[s, rows[0]])
    pick, mapped = np.array(picked), np.array(first)
    only_pick, only_map = int((pick & ~mapped).sum()), int((mapped & ~pick).sum())
    return {"top": PREFER_TOP, "min_angle_deg": PREFER_MIN_DEG, "scenes": len(pick),
            "success_rate": float(pick.mean()), "map_success_rate": float(mapped.mean()),
            "only_it": only_pick, "only_map": only_map, "sign_test_p": sign_test_p(only_pick, only_map)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, nargs="+", required=True,
                        help="data-engine directories made with the posterior proposal (--posterior-pick top)")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--weights", type=Path, default=None,
                        help="also the members' predicted success per bin (weights that did not see the data)")
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    args = parser.parse_args(argv)
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    try:
        manifests = [json.loads((d / "manifest.json").read_text()) for d in args.data]
        posterior_index = proposal_indices(args.data, ["posterior"])[:, 0]  # every directory needs the posterior
        outcome_names = manifests[0]["outcomes"]
        if any(m["outcomes"] != outcome_names for m in manifests):
            raise ValueError("the directories name their outcomes differently")
        models = None
        keys = ["grasp_h", "grasp_success", "grasp_outcome", "grasp_proposal", "T_WC", "T_WS"]
        if args.weights is not None:
            models = GraspModels.load(args.weights)
            keys += ["points_S"] + [k for k in DEPTH_KEYS if models.reads_depth and k not in keys]
        scenes = load_scenes(args.data, keys)
    except (FileNotFoundError, KeyError, ValueError, json.JSONDecodeError, WeightsError) as err:
        parser.error(str(err))
    scores = None if models is None else predicted_success(models, scenes)
    result = {"date": datetime.date.today().isoformat(), "machine": machine_description(),
              "data": [str(d) for d in args.data],
              **({} if models is None else {"weights": str(args.weights), "weights_fingerprint": models.fingerprint()}),
              **summarize(scenes, posterior_index, outcome_names, scores)}
    save_json(args.out, result)
    pref = result["prefer_across"]
    print(f"the first of the top {pref['top']} with alpha >= {pref['min_angle_deg']:.0f} deg: "
          f"{100 * pref['success_rate']:.1f} % vs the MAP {100 * pref['map_success_rate']:.1f} % "
          f"({pref['only_it']} / {pref['only_map']}, p {pref['sign_test_p']:.2g})")
    for name in ("map", "all_posterior"):
        print(name)
        for row in result[name]:
            lo, hi = row["angle_deg"]
            rate = "-" if row["success_rate"] is None else f"{100 * row['success_rate']:.1f} %"
            predicted = "" if row.get("predicted_success") is None else \
                f"  predicted {100 * row['predicted_success']:.1f} %  AUC {row['auc'] or float('nan'):.3f}"
            print(f"  {lo:4.0f}-{hi:2.0f} deg  {row['trials']:6d} trials  success {rate}{predicted}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
