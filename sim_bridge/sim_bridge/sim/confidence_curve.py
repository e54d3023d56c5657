r"""How success trades against clearance when a policy refuses its unconfident grasps (issue 11: VGN's epsilon).

``python -m sim_bridge.sim.confidence_curve --run LABEL DIR [DIR ...] [--run ...] --score map_p_success
--thresholds 0 0.5 0.7 0.9 --out docs/benchmarks/confidence_packed_dev.json [--plot docs/benchmarks/X.png]``

VGN and the seed paper's table trade the two figures of the clutter-removal benchmark with a threshold
:math:`\varepsilon` on the predicted grasp quality: a scene whose best grasp scores below it gets no grasp, which ends
the round (the protocol's "no grasp found"). Here the score is what the posterior said of its MAP, which the harness
writes into every attempt of a run (``info``, :func:`sim_bridge.sim.methods.map_scores`), e.g. ``map_p_success``,
the ensemble's

.. math:: \hat P(S{=}1 \mid h^*, P) = \sigma\bigl(\tfrac1K \textstyle\sum_k f_1^k(h^*, P) - f_0^k(h^*, P)\bigr).

A policy with threshold :math:`\tau` executes, until it first refuses, exactly the grasps of the run without it: a
round is fully determined by its scene seed and the grasps before (the noise is seeded by the scene, plan() by its
config). So one run gives every threshold's rounds **exactly**, each round cut before its first grasp whose score is
below :math:`\tau` (a grasp without the score counts as refused; none of a run's learned methods lacks it). Per
:math:`\tau`: success per grasp and percent cleared with 95 % Wilson intervals
(:func:`sim_bridge.sim.harness.summarize`), the grasps and the rounds the threshold ended. Also the executed grasps'
calibration: their success per bin of the score, which says whether the score ranks grasps across scenes at all, and
the AUC of each score the attempts carry (``AUC_SCORES``).
"""

from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path

import numpy as np

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.metrics import wilson_interval
from bayesgrasp_core.train.common import binary_auc, save_json
from sim_bridge.sim.harness import RoundLog, summarize
from sim_bridge.sim.paired_rounds import load_side

__all__ = ["DEFAULT_THRESHOLDS", "CALIBRATION_BINS", "AUC_SCORES", "cut_round", "curve", "calibration", "score_aucs",
           "load_rounds", "main"]

DEFAULT_THRESHOLDS = (0.0, 0.5, 0.6, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95)
"""The thresholds a curve is measured at by default (a probability score; give others for another score)."""
CALIBRATION_BINS = (0.0, 0.5, 0.7, 0.8, 0.9, 0.95, 1.0)
"""Bin edges of the calibration table (a probability score; the last bin is closed)."""
AUC_SCORES = ("map_p_success", "map_log_ratio", "map_log_ratio_failure", "map_log_prior")
"""The scores whose AUC over the executed grasps a curve also reports (where the attempts carry them): the success
probability, the success head f_1 alone (what the ascent climbed), the failure head f_0 alone, the log prior."""
SUMMARY_KEYS = ("rounds", "grasps", "success_rate", "success_rate_ci95", "percent_cleared", "percent_cleared_ci95")


def cut_round(record: dict, score: str, threshold: float) -> RoundLog:
    """The round a policy refusing grasps whose ``info[score]`` is below threshold would have run: the record (a
    run's rounds.jsonl line) cut before its first such grasp, end reason "no grasp" where it cut."""
    attempts = record["attempts"]
    keep = len(attempts)
    for i, attempt in enumerate(attempts):
        value = attempt.get("info", {}).get(score)
        if value is None or value < threshold:
            keep = i
            break
    kept = attempts[:keep]
    cut = keep < len(attempts)
    return RoundLog(round_index=record["round_index"], seed=record["seed"], objects_placed=record["objects_placed"],
                    attempts=kept, objects_cleared=sum(bool(a["success"]) for a in kept),
                    objects_fell_out=0 if cut else record.get("objects_fell_out", 0),
                    end_reason="no grasp" if cut else record.get("end_reason", ""), wall_s=0.0)


def curve(records: list[dict], score: str, thresholds: list[float]) -> list[dict]:
    """Per threshold: the summary of the cut rounds (success, cleared, intervals) and the rounds it ended early."""
    rows = []
    for threshold in thresholds:
        logs = [cut_round(r, score, threshold) for r in records]
        summary = summarize(logs)
        ended = sum(len(log.attempts) < len(r["attempts"]) for log, r in zip(logs, records))
        rows.append({"threshold": threshold, **{k: summary[k] for k in SUMMARY_KEYS}, "rounds_ended_by_threshold":
                     ended})
    return rows


def calibration(records: list[dict], score: str, edges: tuple[float, ...] = CALIBRATION_BINS) -> list[dict]:
    """The executed grasps' success per bin [lo, hi) of their score (the last bin closed), with Wilson intervals
    and the bin's mean score."""
    values, success = [], []
    for r in records:
        for attempt in r["attempts"]:
            value = attempt.get("info", {}).get(score)
            if value is not None:
                values.append(float(value))
                success.append(bool(attempt["success"]))
    v, s = np.asarray(values), np.asarray(success, dtype=bool)
    rows = []
    for i, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
        sel = (v >= lo) & ((v <= hi) if i == len(edges) - 2 else (v < hi))
        n, k = int(sel.sum()), int(s[sel].sum())
        rows.append({"bin": [lo, hi], "grasps": n, "success_rate": k / n if n else None,
                     "success_rate_ci95": list(wilson_interval(k, n)) if n else None,
                     "mean_score": float(v[sel].mean()) if n else None})
    return rows


def score_aucs(records: list[dict], scores: tuple[str, ...] = AUC_SCORES) -> dict[str, dict]:
    """Per score the executed grasps carry: the AUC of telling their successes from their failures by it (0.5:
    chance; below 0.5: a lower score means success) and the grasps it was computed on."""
    out = {}
    for score in scores:
        pairs = [(float(a["info"][score]), bool(a["success"])) for r in records for a in r["attempts"]
                 if score in a.get("info", {})]
        labels = np.array([s for _, s in pairs], dtype=bool)
        if len(pairs) and labels.any() and not labels.all():
            out[score] = {"auc": binary_auc(np.array([v for v, _ in pairs]), labels), "grasps": len(pairs)}
    return out


def load_rounds(dirs: list[Path]) -> tuple[list[dict], dict]:
    """The rounds of one method's run directories by scene seed, and what made them (method, weights fingerprint,
    scene type). ValueError as :func:`sim_bridge.sim.paired_rounds.load_side` refuses them (not a run, another method,
    other weights or scenes, a seed twice)."""
    side = load_side("run", dirs)
    made = {"method": side.method, "weights_fingerprint": side.weights,
            "scene_type": side.scenes.get("scene", {}).get("scene_type", "packed")}
    return [side.rounds[seed] for seed in sorted(side.rounds)], made


def _plot(runs: dict[str, dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 4.5))
    for label, run in runs.items():
        rows = run["curve"]
        cleared = [r["percent_cleared"] for r in rows]
        success = [100.0 * r["success_rate"] for r in rows]
        ax.plot(cleared, success, marker="o", label=label)
        for r, x, y in zip(rows, cleared, success):
            ax.annotate(f"{r['threshold']:g}", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.set_xlabel("percent cleared")
    ax.set_ylabel("success per grasp %")
    ax.set_title("refusing grasps scored below a threshold (labels)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", nargs="+", action="append", required=True, metavar=("LABEL", "DIR"),
                        help="a label and one or more run directories of one method (repeatable)")
    parser.add_argument("--score", default="map_p_success", help="the attempts' info key the threshold reads")
    parser.add_argument("--thresholds", type=float, nargs="+", default=list(DEFAULT_THRESHOLDS))
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--plot", type=Path, default=None, help="PNG of success against cleared per run")
    args = parser.parse_args(argv)
    runs: dict[str, dict] = {}
    for label, *dirs in args.run:
        if not dirs:
            parser.error(f"--run {label}: give at least one run directory")
        try:
            records, config = load_rounds([Path(d) for d in dirs])
        except ValueError as exc:
            print(f"confidence_curve: {exc}", file=sys.stderr)
            return 2
        seeds = [r["seed"] for r in records]
        runs[label] = {"dirs": dirs, "method": config.get("method"), "weights_fingerprint":
                       config.get("weights_fingerprint"), "scene_seeds": [min(seeds), max(seeds)],
                       "scene_type": config["scene_type"],
                       "curve": curve(records, args.score, sorted(args.thresholds)),
                       "calibration": calibration(records, args.score), "auc": score_aucs(records)}
        for row in runs[label]["curve"]:
            print(f"{label:30s} tau {row['threshold']:5.2f}: success {100 * row['success_rate']:5.1f} % "
                  f"cleared {row['percent_cleared']:5.1f} % ({row['grasps']} grasps, "
                  f"{row['rounds_ended_by_threshold']} rounds ended by it)")
    out = {"date": datetime.date.today().isoformat(), "machine": machine_description(), "score": args.score,
           "runs": runs}
    save_json(args.out, out)
    if args.plot is not None:
        _plot(runs, args.plot)
    print(f"wrote {args.out}" + (f" and {args.plot}" if args.plot else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
