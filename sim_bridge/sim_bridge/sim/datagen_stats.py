"""Label statistics of data-engine shards, for the manifest (``sim_bridge.sim.datagen``): trials and successes per
proposal, trials per label path, of one shard or of every shard of a data set."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from sim_bridge.sim.fastlabel import LabelPath
from sim_bridge.sim.proposals import PROPOSALS

__all__ = ["DYNAMIC_TRIAL", "LABEL_PATHS", "summarize_labels", "label_totals"]

DYNAMIC_TRIAL = "dynamic_trial"
LABEL_PATHS = [DYNAMIC_TRIAL] + [p.value for p in LabelPath]
"""How a label was decided: the whole dynamic trial (``--labels dynamic``), or a path of the fast labeller."""


def summarize_labels(arrays: dict[str, np.ndarray]) -> dict:
    """Trials and successes per proposal, trials per label path, of shard arrays (schema 2)."""
    success, proposal, path = arrays["grasp_success"].ravel(), arrays["grasp_proposal"].ravel(), arrays["grasp_label_path"].ravel()
    per_proposal = {name: [int((proposal == k).sum()), int(success[proposal == k].sum())]
                    for k, name in enumerate(PROPOSALS) if (proposal == k).any()}
    return {"per_proposal": per_proposal, "label_paths": {LABEL_PATHS[k]: int(n) for k, n in Counter(path.tolist()).items()}}


def label_totals(out: Path) -> dict:
    """Label statistics over every shard in out (finished ones, whichever run made them)."""
    per_proposal: dict[str, list[int]] = {}
    paths: Counter = Counter()
    trials = successes = 0
    for shard in sorted(out.glob("shard_*.npz")):
        with np.load(shard) as data:
            if "grasp_proposal" not in data.files:
                continue
            stats = summarize_labels({k: data[k] for k in ("grasp_success", "grasp_proposal", "grasp_label_path")})
            trials += int(data["grasp_success"].size)
            successes += int(data["grasp_success"].sum())
        for name, (n, k) in stats["per_proposal"].items():
            acc = per_proposal.setdefault(name, [0, 0])
            acc[0] += n
            acc[1] += k
        paths.update(stats["label_paths"])
    return {"grasp_trials": trials, "positive_fraction": successes / trials if trials else None,
            "per_proposal_success": {n: {"trials": t, "successes": k, "success_rate": k / t if t else None}
                                     for n, (t, k) in per_proposal.items()},
            "label_paths": dict(paths)}
