r"""Which of the posterior's own executed candidates would a set of weights pick? Offline, on data-engine shards
(issue 11: a ranking judged without simulating it again).

``python -m sim_bridge.sim.candidate_picks --data data/rerank_test --weights shipped=DIR --weights tuned=DIR
--out docs/benchmarks/candidate_picks.json``

The data engine's posterior proposal with ``--posterior-pick top`` executes, in each scene, the proposing weights' MAP
and then their distinct gHMC samples best first (by log posterior; :func:`bayesgrasp_core.candidates.ranked_rows`),
each labelled in simulation from the same state. On the first ``--top`` of them, per scene:

* ``first``: the MAP's outcome (what the proposing weights execute);
* ``any``: whether one of them succeeds (the ceiling of any choice among them);
* per weights: the outcome of the candidate of highest log r (the ensemble's mean log ratio) and of highest
  log r + log p(o=1 | x) (their log posterior), each paired with ``first`` by the exact sign test;
* per weights: the AUC of log r for the candidates' success, pooled over scenes and within each scene (the mean
  over scenes with both outcomes: how well it orders one scene's candidates, which is what a choice needs).

Scenes without posterior trials (the segmenter saw nothing) are left out. Weights that proposed or were trained on
the scenes are not judged fairly here: give held-out shards.
"""

from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path

import numpy as np
import torch

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.metrics import wilson_interval
from bayesgrasp_core.posterior import GraspModels, GraspPosterior, PlanConfig, WeightsError, camera_centre_S
from bayesgrasp_core.train.common import binary_auc, load_scenes, save_json
from bayesgrasp_core.train.ratio import keep_trials
from sim_bridge.sim.approach_ranking import sign_test_p

__all__ = ["score_candidates", "summarize_picks", "main"]

TOP_CANDIDATES = 10
"""Candidates per scene judged: the MAP and the nine best-ranked distinct samples (the data's trial order)."""


def score_candidates(models: GraspModels, points_S: np.ndarray, h: np.ndarray,
                     viewpoint_S: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(log r, log p(o=1 | x)) of each candidate h (C, 5) on a scene's cloud points_S (N, 3) seen from viewpoint_S
    (3,) in S; each (C,)."""
    posterior = GraspPosterior(models, points_S, PlanConfig(), viewpoint_S)
    with torch.no_grad():
        log_r, log_p = posterior.log_terms(torch.from_numpy(np.ascontiguousarray(h, dtype=np.float32)))
    return log_r.numpy(), log_p.numpy()


def _rate(outcomes: np.ndarray) -> dict:
    k, n = int(outcomes.sum()), int(outcomes.size)
    return {"success_rate": k / n, "success_rate_ci95": list(wilson_interval(k, n)), "scenes": n}


def _paired(pick: np.ndarray, first: np.ndarray) -> dict:
    only_pick, only_first = int((pick & ~first).sum()), int((first & ~pick).sum())
    return {**_rate(pick), "only_it": only_pick, "only_first": only_first,
            "sign_test_p": sign_test_p(only_pick, only_first)}


def summarize_picks(success: np.ndarray, scores: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict:
    """success (S, C) bool of each scene's candidates in trial order (the MAP first); scores[name] = (log r, log p),
    each (S, C): the summary described in the module docstring."""
    first = success[:, 0]
    rows = np.arange(len(success))
    out: dict = {"first": _rate(first), "any": _rate(success.any(axis=1)), "weights": {}}
    for name, (log_r, log_p) in scores.items():
        within = [binary_auc(log_r[s], success[s]) for s in rows if 0 < success[s].sum() < success.shape[1]]
        out["weights"][name] = {
            "max_log_ratio": _paired(success[rows, np.argmax(log_r, axis=1)], first),
            "max_log_posterior": _paired(success[rows, np.argmax(log_r + log_p, axis=1)], first),
            "auc_pooled": binary_auc(log_r.ravel(), success.ravel()),
            "auc_within_scene": float(np.mean(within)) if within else None, "scenes_with_both_outcomes": len(within)}
    return out


def _weights_argument(text: str) -> tuple[str, Path]:
    name, sep, directory = text.partition("=")
    if not sep or not name or not directory:
        raise argparse.ArgumentTypeError(f"expected NAME=DIR, got {text!r}")
    return name, Path(directory)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True, help="data-engine shards made with --posterior-pick top")
    parser.add_argument("--weights", type=_weights_argument, action="append", required=True, metavar="NAME=DIR")
    parser.add_argument("--top", type=int, default=TOP_CANDIDATES)
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    try:
        scenes = keep_trials(load_scenes(args.data, ["points_S", "grasp_h", "grasp_success", "grasp_proposal",
                                                        "T_WC", "T_WS"]),
                             [args.data], ["posterior"])
        models = {name: GraspModels.load(directory) for name, directory in args.weights}
    except (FileNotFoundError, ValueError, WeightsError) as err:
        parser.error(str(err))
    top = min(args.top, scenes["grasp_h"].shape[1])
    success = scenes["grasp_success"][:, :top].astype(bool)
    scores = {}
    for name, m in models.items():
        terms = [score_candidates(m, scenes["points_S"][s], scenes["grasp_h"][s, :top],
                                  camera_centre_S(scenes["T_WC"][s], scenes["T_WS"][s])) for s in range(len(success))]
        scores[name] = (np.stack([t[0] for t in terms]), np.stack([t[1] for t in terms]))
    result = {"date": datetime.date.today().isoformat(), "machine": machine_description(), "data": str(args.data),
              "top": top, "weights_dirs": {name: str(d) for name, d in args.weights},
              "weights_fingerprints": {name: m.fingerprint() for name, m in models.items()},
              **summarize_picks(success, scores)}
    save_json(args.out, result)
    print(f"{len(success)} scenes, the first {top} candidates: MAP {100 * result['first']['success_rate']:.1f} %, "
          f"any {100 * result['any']['success_rate']:.1f} %")
    for name, row in result["weights"].items():
        print(f"{name}: max log r {100 * row['max_log_ratio']['success_rate']:.1f} % "
              f"(p {row['max_log_ratio']['sign_test_p']:.2g}), max log posterior "
              f"{100 * row['max_log_posterior']['success_rate']:.1f} %, AUC pooled {row['auc_pooled']:.3f}, "
              f"within scenes {row['auc_within_scene']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
