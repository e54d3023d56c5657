"""Assemble trained checkpoints into a shippable weights directory (safetensors + configs + metrics).

``python -m bayesgrasp_core.train.export --runs runs/train --to bayesgrasp_core/src/bayesgrasp_core/weights/default``

Reads ``segmenter.pt``, ``occupancy.pt`` and ``ratio_seed{k}.pt`` (k = 0..members-1) with their configs, writes
``GraspModels.save`` output and copies the metrics JSONs beside it (the model card cites them).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import torch

from bayesgrasp_core.models.ratio import RatioConfig, RatioEnsemble, RatioNet
from bayesgrasp_core.posterior import GraspModels, Segmenter, SegmenterConfig
from bayesgrasp_core.train.occupancy import load_occupancy_checkpoint

__all__ = ["SEGMENTER_FILES", "OCCUPANCY_FILES", "export", "main"]

SEGMENTER_FILES = ("segmenter_metrics.json", "train_segmenter.config.json")
OCCUPANCY_FILES = ("occupancy_metrics.json", "train_occupancy.config.json")
"""A weights directory's test metrics and training config of its segmenter, of its occupancy network: they travel
with the network when other weights keep it (``--segmenter-from``, ``--occupancy-from``, ``train.combine``)."""


def _config(path: Path) -> dict:
    return json.loads(path.with_suffix(".config.json").read_text())


def export(runs: Path, to: Path, members: int, segmenter_from: Path | None = None,
           occupancy_from: Path | None = None, ratio_from: Path | None = None) -> GraspModels:
    """Build GraspModels from the checkpoints in runs and save them into to; with segmenter_from, the segmenter of
    that weights directory instead of runs/segmenter.pt (ratio and occupancy runs that keep the shipped U-Net); with
    occupancy_from, that directory's occupancy network instead of runs/occupancy.pt (a ratio fine-tuned over it:
    ``train.ratio --init-from``); with ratio_from, that directory's ensemble instead of runs/ratio_seed*.pt (a
    segmenter trained for weights that keep their occupancy network and members)."""
    loaded = {d: GraspModels.load(d) for d in {segmenter_from, occupancy_from, ratio_from} if d is not None}
    if segmenter_from is not None:
        segmenter = loaded[segmenter_from].segmenter
    else:
        seg_cfg = _config(runs / "segmenter.pt")["model"]
        segmenter = Segmenter(SegmenterConfig(**seg_cfg))
        segmenter.load_state_dict(torch.load(runs / "segmenter.pt", weights_only=True)["model"])
    occupancy = (loaded[occupancy_from].occupancy if occupancy_from is not None
                 else load_occupancy_checkpoint(runs / "occupancy.pt"))
    ratio_members = [] if ratio_from is None else list(loaded[ratio_from].ratio.members)
    for k in range(members if ratio_from is None else 0):
        path = runs / f"ratio_seed{k}.pt"
        member = RatioNet(RatioConfig(**_config(path)["model"]))
        member.load_state_dict(torch.load(path, weights_only=True)["model"])
        ratio_members.append(member)
    models = GraspModels(segmenter, occupancy, RatioEnsemble(ratio_members))
    models.save(to)
    for name in ("segmenter_metrics.json", "occupancy_metrics.json", "ratio_metrics.json", "ratio_reliability.png"):
        if (runs / name).exists():
            shutil.copy(runs / name, to / name)
    for name in ("segmenter", "occupancy", "ratio_seed0"):
        if (runs / f"{name}.config.json").exists():
            shutil.copy(runs / f"{name}.config.json", to / f"train_{name}.config.json")
    for source, names in ((segmenter_from, SEGMENTER_FILES), (occupancy_from, OCCUPANCY_FILES),
                          (ratio_from, ("ratio_metrics.json", "ratio_reliability.png", "train_ratio_seed0.config.json"))):
        for name in names if source is not None else ():
            if (source / name).exists() and not (to / name).exists():
                shutil.copy(source / name, to / name)
    return models


def _data_line(name: str, directory: Path) -> str:
    """One model-card line describing a data directory from its manifest (scenes, trials, objects, proposals)."""
    path = directory / "manifest.json"
    if not path.exists():
        return f"- {name}: `{directory}` (no manifest.json)"
    m = json.loads(path.read_text())
    cfg = m.get("config", {})
    totals = m.get("totals", {})
    mix = {k: v for k, v in cfg.get("proposals", {}).items() if k in ("near_surface", "informed", "posterior", "uniform") and v}
    trials = totals.get("grasp_trials", m.get("num_scenes", 0) * cfg.get("grasps_per_scene", 0))
    positives = f"{100 * totals['positive_fraction']:.1f} % successes" if "positive_fraction" in totals else "successes ?"
    return (f"- {name}: `{directory}`: {m.get('num_scenes', '?')} {cfg.get('scene', {}).get('scene_type', '?')} scenes of "
            f"{cfg.get('scene', {}).get('num_objects', '?')} `{cfg.get('scene', {}).get('object_set', '?')}` objects, "
            f"{trials} trials ({positives}), scene seeds from {cfg.get('seed', '?')}, "
            f"labels `{cfg.get('labels', 'dynamic')}`, proposal mix {json.dumps(mix)}"
            + (f" (posterior of `{cfg['proposals']['posterior_weights']}`)" if mix.get("posterior") else "")
            + f", schema {m.get('schema_version', '?')}" + _generation_time(m.get("this_run", {})) + ".")


def _generation_time(run: dict) -> str:
    """How long the data set's (last) datagen run took, from its manifest ("" where not recorded)."""
    if "wall_s" not in run or not run.get("scenes"):  # not recorded, or a resume that found every shard made
        return ""
    return (f"; generated in {run['wall_s'] / 60:.0f} min ({run.get('grasp_trials', '?')} trials by that run, "
            f"{run.get('workers', '?')} workers, engine `{run.get('engine', '?')}`, "
            f"{run.get('grasp_trials_per_s', 0):.0f} trials/s)")


def write_model_card(to: Path, train_dir: Path | list[Path], test_dir: Path, notes: list[str] | None = None,
                     recipe: Path | None = None) -> str:
    """MODEL_CARD.md from the metrics and configs in `to`, the data manifests and, when given, the recipe (the shell
    script whose commands made these weights, embedded verbatim): what, how, how good."""
    import platform

    def load(name: str) -> dict:
        path = to / name
        return json.loads(path.read_text()) if path.exists() else {}

    seg, occ, ratio = load("segmenter_metrics.json"), load("occupancy_metrics.json"), load("ratio_metrics.json")
    cfgs = load("configs.json")
    occ_train = load("train_occupancy.config.json")  # the occupancy run's training config, when the runs kept it
    occ_start = (f", starting from `{occ_train['init_from']}` (fine-tuning; see the recipe)"
                 if occ_train.get("init_from") else "")
    ratio_train = load("train_ratio_seed0.config.json")
    ratio_start = (f", fine-tuned from the members of `{ratio_train['init_from']}` (see the recipe)"
                   if ratio_train.get("init_from") else "")
    train_dirs = [train_dir] if isinstance(train_dir, Path) else list(train_dir)
    ratio_wall = sum(r["train_wall_s"] for r in ratio.get("training", []))
    members = ratio.get("members", [])
    if recipe is not None:
        how = [f"Made by `{recipe}` on this machine's CPU; nothing was downloaded. Load with",
               "`bayesgrasp_core.posterior.GraspModels.load()` (safetensors, no pickle). The recipe, verbatim:", "",
               "```bash", recipe.read_text().rstrip(), "```"]
    else:
        how = [
            "Trained by `scripts/train_pipeline.sh` on data this project generated in its own pybullet cell; nothing was",
            "downloaded. Load with `bayesgrasp_core.posterior.GraspModels.load()` (safetensors, no pickle). The steps:",
            "",
            "```bash",
            "python -m sim_bridge.sim.datagen --out data/train --scenes 320 --workers 2 --seed 100000 --objects train",
            "python -m sim_bridge.sim.datagen --out data/test --scenes 40 --workers 2 --seed 0 --objects test",
            f"python -m bayesgrasp_core.train.segmentation --out RUNS --steps {seg.get('steps', '?')}",
            f"python -m bayesgrasp_core.train.occupancy --out RUNS --steps {occ.get('steps', '?')}",
            f"python -m bayesgrasp_core.train.ratio --out RUNS --occupancy RUNS/occupancy.pt --members {cfgs.get('ratio_members', '?')}"
            f" --steps {ratio.get('training', [{}])[0].get('steps', '?')}",
            "python -m bayesgrasp_core.train.export --runs RUNS --to bayesgrasp_core/src/bayesgrasp_core/weights/default",
            "```",
        ]
    lines = [
        "# Model card: bayesgrasp default weights",
        "",
        *how,
        "",
        "## Data (the ratio's training data; the segmenter and the occupancy network may come from earlier weights,",
        "see the recipe)",
        *[_data_line("train" if i == 0 else f"train, part {i + 1}", d) for i, d in enumerate(train_dirs)],
        _data_line("test", test_dir),
        f"- ratio training trials: {ratio.get('train_trials', '?')}; test trials {ratio.get('test_trials', '?')}"
        f" ({ratio.get('test_successes', '?')} successes). One noisy depth frame per scene from a random viewpoint;"
        " the trial proposals and labels: `sim_bridge/sim/proposals.py`, `fastlabel.py`, `docs/data_engine.md`.",
        "",
        "## Models and training",
        f"- segmenter: U-Net on depth at 1/{cfgs.get('segmenter', {}).get('downsample', '?')} resolution, "
        f"{seg.get('params', '?')} parameters, {seg.get('steps', '?')} steps of batch 8, {seg.get('train_wall_s', 0):.0f} s.",
        f"- occupancy: ConvONet {json.dumps(cfgs.get('occupancy', {}))}, {occ.get('params', '?')} parameters,"
        f" {occ.get('steps', '?')} steps of batch {occ_train.get('batch_size', 4)} x"
        f" {occ_train.get('queries_per_scene', 1024)} queries{occ_start}, {occ.get('train_wall_s', 0):.0f} s"
        f" ({occ.get('seconds_per_step', 0) * 1000:.0f} ms per step). The paper used resolution 128, feature dimension 32,"
        " 120k iterations at batch 32 (GPU).",
        f"- ratio: {cfgs.get('ratio_members', '?')} members {json.dumps(cfgs.get('ratio', {}))}, NRE with outcomes rolled"
        f" within each scene, frozen occupancy planes, {ratio.get('training', [{}])[0].get('steps', '?')} steps of 8 scenes each"
        f"{ratio_start}, {ratio_wall:.0f} s for all members; ensemble = mean of log ratios.",
        f"- machine: {platform.machine()}, {__import__('os').cpu_count()} CPU cores, torch {torch.__version__}, no GPU.",
        "",
        "## Metrics (test split)",
        f"- segmentation IoU: {seg.get('test_iou', float('nan')):.3f}",
        f"- occupancy IoU: {occ.get('iou_uniform_queries', float('nan')):.3f} on uniform queries,"
        f" {occ.get('iou_all_queries', float('nan')):.3f} on all (half near surfaces); accuracy {occ.get('accuracy', float('nan')):.3f}",
        "- ratio AUC / ECE per member: " + ", ".join(f"{m['auc']:.3f} / {m['ece']:.3f}" for m in members),
        f"- ratio ensemble: AUC {ratio.get('ensemble', {}).get('auc', float('nan')):.3f},"
        f" ECE {ratio.get('ensemble', {}).get('ece', float('nan')):.3f} (reliability diagram: `ratio_reliability.png`)",
        "",
        "## Limits",
        "- Trained on simulated random_urdfs blocks with a single noisy view and a free-floating Franka hand; not validated"
        " on real objects or cameras. Small CPU configuration (see above), far from the paper's training budget.",
    ]
    if notes:
        lines += ["", "## Provenance notes"] + [f"- {n}" for n in notes]
    text = "\n".join(lines) + "\n"
    (to / "MODEL_CARD.md").write_text(text)
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, default=Path("runs/train"))
    parser.add_argument("--to", type=Path, required=True)
    parser.add_argument("--members", type=int, default=6)
    parser.add_argument("--train-data", type=Path, nargs="+", default=[Path("data/train")])
    parser.add_argument("--test-data", type=Path, default=Path("data/test"))
    parser.add_argument("--note", action="append", default=[], help="a provenance line for the model card")
    parser.add_argument("--segmenter-from", type=Path, default=None, help="take the segmenter from this weights directory")
    parser.add_argument("--occupancy-from", type=Path, default=None,
                        help="take the occupancy network from this weights directory (a fine-tuned ratio over it)")
    parser.add_argument("--ratio-from", type=Path, default=None,
                        help="take the ratio ensemble from this weights directory (a segmenter trained for it)")
    parser.add_argument("--recipe", type=Path, default=None,
                        help="the script that made these weights, embedded verbatim in the model card")
    args = parser.parse_args(argv)
    export(args.runs, args.to, args.members, args.segmenter_from, args.occupancy_from, args.ratio_from)
    write_model_card(args.to, args.train_data, args.test_data, args.note, args.recipe)
    size = sum(p.stat().st_size for p in args.to.glob("*.safetensors"))
    print(f"wrote {args.to} ({size / 1e6:.2f} MB of safetensors)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
