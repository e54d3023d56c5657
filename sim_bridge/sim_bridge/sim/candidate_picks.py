r"""Which of the posterior's own executed candidates would a set of weights pick? Offline, on data-engine shards
(issue 11: a ranking judged without simulating it again).

``python -m sim_bridge.sim.candidate_picks --data data/rerank_test --weights shipped=DIR --weights tuned=DIR
--out docs/benchmarks/candidate_picks.json``

The data engine's posterior proposal with ``--posterior-pick top`` executes, in each scene, the proposing weights' MAP
and then their distinct gHMC samples best first (by log posterior; :func:`bayesgrasp_core.candidates.ranked_rows`),
each labelled in simulation from the same state. On the first ``--top`` of them, per scene:

* ``first``: the MAP's outcome (what the proposing weights execute);
* ``any``: whether one of them succeeds (the ceiling of any choice among them);
* per weights: the outcome of the candidate of highest log r (the ensemble's mean log ratio f_1), of highest
  log r + log p(o=1 | x) (their log posterior: the paper's choice) and of highest mean_k (f_1 - f_0) (the log odds
  of success, ``PlanConfig.choose_by = "success_odds"``) and of highest mean_k (f_1 - f_0) - ``DISAGREEMENT_STDS`` x
  std_k (f_1 - f_0) (the odds less the members' disagreement on them, ``success_odds_robust``), each paired with
  ``first`` by the exact sign test;
* per weights: the AUC of log r for the candidates' success, pooled over scenes and within each scene (the mean
  over scenes with both outcomes: how well it orders one scene's candidates, which is what a choice needs), and
  the within-scene AUC of each score (``auc_within_scene_by``: f_1, the log posterior, the log odds, -f_0).

Why the log odds can order a scene's good candidates where f_1 cannot: at the NRE optimum
f_s = log p(S = s | h, P) - log p(S = s | P), so between two candidates a and b, f_1(a) - f_1(b) =
log p(S=1 | a) / p(S=1 | b) while f_0(a) - f_0(b) = log p(S=0 | a) / p(S=0 | b): from 90 % to 99 % success f_1 rises by
log(0.99 / 0.9) = 0.095 and f_0 falls by log(0.1 / 0.01) = 2.3. The posterior's MAP reads f_1, whose differences among
good grasps are of the order of the members' errors and of the prior's term. ``resolution`` gives, per scene with
both outcomes, the gap of each score's mean between its successes and its failures in units of the score's standard
deviation there (the mean over those scenes); ``within_scene_std``, each term's standard deviation over a scene's
candidates (the mean over the scenes: the prior's term beside the ratio's).

Scenes without posterior trials (the segmenter saw nothing) are left out. Weights that proposed or were trained on
the scenes are not judged fairly here: give held-out shards.
"""

from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.metrics import wilson_interval
from bayesgrasp_core.posterior import GraspModels, GraspPosterior, PlanConfig, WeightsError, camera_centre_S
from bayesgrasp_core.train.common import binary_auc, load_scenes, save_json
from bayesgrasp_core.train.ratio import keep_trials
from sim_bridge.sim.approach_ranking import sign_test_p

__all__ = ["Scores", "score_candidates", "score_resolution", "summarize_picks", "main"]

TOP_CANDIDATES = 10
"""Candidates per scene judged: the MAP and the nine best-ranked distinct samples (the data's trial order)."""
DISAGREEMENT_STDS = 1.0
"""The robust odds' penalty in members' standard deviations (one, as the robust decision's default,
:class:`bayesgrasp_core.decision.RobustConfig`)."""


class Scores(NamedTuple):
    """One set of weights' scores of every scene's candidates, each (S, C): the ensemble's mean f_1 (log r), the
    occupancy prior's log p(o=1 | x), the ensemble's mean f_0 (log r(S = 0 | h, P)) and the members' standard
    deviation of f_1 - f_0."""

    log_r: np.ndarray
    log_p: np.ndarray
    log_r_failure: np.ndarray
    margin_std: np.ndarray

    def by_name(self) -> dict[str, np.ndarray]:
        """The scores compared within a scene, each (S, C), higher meaning likelier a success."""
        return {"log_ratio": self.log_r, "log_posterior": self.log_r + self.log_p,
                "success_odds": self.log_r - self.log_r_failure, "minus_log_ratio_failure": -self.log_r_failure,
                "success_odds_robust": self.log_r - self.log_r_failure - DISAGREEMENT_STDS * self.margin_std}


def score_candidates(models: GraspModels, points_S: np.ndarray, h: np.ndarray,
                     viewpoint_S: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """(log r, log p(o=1 | x), mean f_0, the members' std of f_1 - f_0) of each candidate h (C, 5) on a scene's
    cloud points_S (N, 3) seen from viewpoint_S (3,) in S; each (C,)."""
    posterior = GraspPosterior(models, points_S, PlanConfig(), viewpoint_S)
    with torch.no_grad():
        h_t = torch.from_numpy(np.ascontiguousarray(h, dtype=np.float32))
        log_r, log_p = posterior.log_terms(h_t)
        members = posterior.member_logits(h_t)
        margins = members[..., 1] - members[..., 0]
        margin_std = margins.std(dim=0) if len(margins) > 1 else torch.zeros_like(log_r)
    return log_r.numpy(), log_p.numpy(), members[..., 0].mean(dim=0).numpy(), margin_std.numpy()


def score_resolution(score: np.ndarray, success: np.ndarray) -> float | None:
    """Mean over scenes of (mean score of the successes - mean score of the failures) / the score's standard
    deviation within the scene, over the scenes with both outcomes and a spread; score and success (S, C)."""
    gaps = [(score[s][success[s]].mean() - score[s][~success[s]].mean()) / score[s].std()
            for s in range(len(success)) if 0 < success[s].sum() < success.shape[1] and score[s].std() > 0]
    return float(np.mean(gaps)) if gaps else None


def _rate(outcomes: np.ndarray) -> dict:
    k, n = int(outcomes.sum()), int(outcomes.size)
    return {"success_rate": k / n, "success_rate_ci95": list(wilson_interval(k, n)), "scenes": n}


def _paired(pick: np.ndarray, first: np.ndarray) -> dict:
    only_pick, only_first = int((pick & ~first).sum()), int((first & ~pick).sum())
    return {**_rate(pick), "only_it": only_pick, "only_first": only_first,
            "sign_test_p": sign_test_p(only_pick, only_first)}


def _auc_within(score: np.ndarray, success: np.ndarray) -> float | None:
    within = [binary_auc(score[s], success[s]) for s in range(len(success))
              if 0 < success[s].sum() < success.shape[1]]
    return float(np.mean(within)) if within else None


def summarize_picks(success: np.ndarray, scores: dict[str, Scores]) -> dict:
    """success (S, C) bool of each scene's candidates in trial order (the MAP first); scores[name]: that weights'
    :class:`Scores`, each (S, C): the summary described in the module docstring."""
    first = success[:, 0]
    rows = np.arange(len(success))
    both = int(sum(0 < n < success.shape[1] for n in success.sum(axis=1)))
    out: dict = {"first": _rate(first), "any": _rate(success.any(axis=1)), "weights": {}}
    for name, score in scores.items():
        named = score.by_name()
        out["weights"][name] = {
            "max_log_ratio": _paired(success[rows, np.argmax(score.log_r, axis=1)], first),
            "max_log_posterior": _paired(success[rows, np.argmax(named["log_posterior"], axis=1)], first),
            "max_success_odds": _paired(success[rows, np.argmax(named["success_odds"], axis=1)], first),
            "max_success_odds_robust": _paired(success[rows, np.argmax(named["success_odds_robust"], axis=1)], first),
            "auc_pooled": binary_auc(score.log_r.ravel(), success.ravel()),
            "auc_within_scene": _auc_within(score.log_r, success), "scenes_with_both_outcomes": both,
            "auc_within_scene_by": {k: _auc_within(v, success) for k, v in named.items()},
            "resolution": {k: score_resolution(v, success) for k, v in named.items()},
            "within_scene_std": {k: float(v.std(axis=1).mean()) for k, v in
                                 {**named, "log_prior": score.log_p, "log_ratio_failure": score.log_r_failure}.items()}}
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
        scores[name] = Scores(*(np.stack([t[i] for t in terms]) for i in range(len(Scores._fields))))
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
              f"{100 * row['max_log_posterior']['success_rate']:.1f} %, max log odds "
              f"{100 * row['max_success_odds']['success_rate']:.1f} % "
              f"(p {row['max_success_odds']['sign_test_p']:.2g}), AUC pooled {row['auc_pooled']:.3f}; within "
              "scenes: " + ", ".join(f"{k} {v:.3f}" for k, v in row["auc_within_scene_by"].items() if v is not None))
    return 0


if __name__ == "__main__":
    sys.exit(main())
