r"""Two weights directories' ratio ensembles combined into one (session 27): fine-tuned members beside or averaged
with the members they were fine-tuned from.

``python -m bayesgrasp_core.train.combine --base A --tuned B --to OUT --how soup [--alpha 0.5]``

B's members must have been fine-tuned from A's (``train.ratio --init-from A``: the same configuration and the same
number of members, member k of B started from member k of A), over the same occupancy network and segmenter (B
exported with A's: ``train.export --segmenter-from A --occupancy-from A``), which OUT keeps.

* ``--how soup``: member k's parameters are the interpolation of the two (weight-space ensembling, Wortsman et al.
  2022, "Robust fine-tuning of zero-shot models", WiSE-FT),

  .. math:: \theta_k = (1 - \alpha)\,\theta_k^{A} + \alpha\,\theta_k^{B},

  so OUT keeps A's ensemble size and cost (the posterior's K members, eq. 9's mean of log ratios);
* ``--how members``: OUT's ensemble is A's members followed by B's (2K members; twice the ratio's cost).

OUT's model card names both sources and this command; the members' test metrics are not recomputed here (the card
says so). The test metrics and training configs of A's segmenter and occupancy network, which OUT keeps, are copied
beside it (``export.SEGMENTER_FILES``, ``OCCUPANCY_FILES``), so weights exported later over OUT's networks cite them.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import torch

from bayesgrasp_core.models.ratio import RatioEnsemble, RatioNet
from bayesgrasp_core.posterior import GraspModels, WeightsError
from bayesgrasp_core.train.export import OCCUPANCY_FILES, SEGMENTER_FILES

__all__ = ["COMBINATIONS", "combine", "soup_member", "main"]

COMBINATIONS = ("soup", "members")
"""What --how makes: member-wise interpolated parameters, or both ensembles side by side."""


def soup_member(base: RatioNet, tuned: RatioNet, alpha: float) -> RatioNet:
    """A new member whose floating-point parameters and buffers are (1 - alpha) base + alpha tuned (others: base's)."""
    a, b = base.state_dict(), tuned.state_dict()
    if a.keys() != b.keys() or any(a[k].shape != b[k].shape for k in a):
        raise ValueError("the members differ in their parameters' names or shapes: not a fine-tune of one another")
    member = RatioNet(base.config)
    member.load_state_dict({k: (1.0 - alpha) * a[k] + alpha * b[k] if a[k].is_floating_point() else a[k] for k in a})
    return member


def combine(base: GraspModels, tuned: GraspModels, how: str, alpha: float = 0.5) -> GraspModels:
    """base's segmenter and occupancy network with the combined ensemble. ValueError: an unknown how, alpha outside
    [0, 1], or ensembles that are not a fine-tune of one another (sizes, configurations, the networks they read)."""
    if how not in COMBINATIONS:
        raise ValueError(f"how must be one of {COMBINATIONS}, got {how!r}")
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"alpha must lie in [0, 1], got {alpha}")
    a, b = base.ratio.members, tuned.ratio.members
    if len(a) != len(b) or any(m.config != n.config for m, n in zip(a, b)):
        raise ValueError(f"the ensembles differ ({len(a)} and {len(b)} members, or their configurations)")
    for name in ("segmenter", "occupancy"):
        sa, sb = getattr(base, name).state_dict(), getattr(tuned, name).state_dict()
        if sa.keys() != sb.keys() or any(not torch.equal(sa[k], sb[k]) for k in sa):
            raise ValueError(f"the two weights read different {name} networks: combine members over the same one")
    members = ([soup_member(m, n, alpha) for m, n in zip(a, b)] if how == "soup" else [*a, *b])
    return GraspModels(base.segmenter, base.occupancy, RatioEnsemble(members))


def _card(base: Path, tuned: Path, how: str, alpha: float, models: GraspModels) -> str:
    what = (f"member k = (1 - {alpha}) x member k of `{base}` + {alpha} x member k of `{tuned}` (parameters)"
            if how == "soup" else f"the members of `{base}` followed by those of `{tuned}`")
    return "\n".join([
        "# Model card: bayesgrasp weights combined from two ensembles",
        "",
        f"Made by `python -m bayesgrasp_core.train.combine --base {base} --tuned {tuned} --how {how}"
        + (f" --alpha {alpha}`" if how == "soup" else "`") + " on this machine's CPU; nothing was downloaded.",
        "",
        f"- ratio ensemble: {len(models.ratio.members)} members, {what}.",
        f"- segmenter and occupancy network: those of `{base}` (the same in both).",
        f"- how each source was made, its data and its test metrics: `{base}/MODEL_CARD.md`, `{tuned}/MODEL_CARD.md`"
        " (copied beside this card as SOURCE_BASE.md and SOURCE_TUNED.md). The combination's own test metrics are not"
        " recomputed here; its measurements are in docs/training.md.",
        "",
    ])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", type=Path, required=True, help="the weights the members were fine-tuned from")
    parser.add_argument("--tuned", type=Path, required=True, help="the fine-tuned weights (train.ratio --init-from)")
    parser.add_argument("--to", type=Path, required=True)
    parser.add_argument("--how", choices=COMBINATIONS, default="soup")
    parser.add_argument("--alpha", type=float, default=0.5, help="soup: the fine-tuned members' weight, in [0, 1]")
    args = parser.parse_args(argv)
    try:
        models = combine(GraspModels.load(args.base), GraspModels.load(args.tuned), args.how, args.alpha)
    except (WeightsError, ValueError) as err:
        parser.error(str(err))
    models.save(args.to)
    (args.to / "MODEL_CARD.md").write_text(_card(args.base, args.tuned, args.how, args.alpha, models))
    for source, name in ((args.base, "SOURCE_BASE.md"), (args.tuned, "SOURCE_TUNED.md")):
        if (source / "MODEL_CARD.md").is_file():
            (args.to / name).write_text((source / "MODEL_CARD.md").read_text())
    for name in (*SEGMENTER_FILES, *OCCUPANCY_FILES):  # the networks OUT keeps are A's
        if (args.base / name).is_file():
            shutil.copy(args.base / name, args.to / name)
    (args.to / "combine.json").write_text(json.dumps({"base": str(args.base), "tuned": str(args.tuned),
                                                      "how": args.how, "alpha": args.alpha}, indent=2) + "\n")
    print(f"wrote {args.to}: {len(models.ratio.members)} members ({args.how})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
