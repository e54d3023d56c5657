"""Scaling evidence before spending: the ratio ensemble trained at several data sizes and capacities, each measured by
test AUC, ECE and the first-grasp success of its MAP on packed test scenes.

``python -m sim_bridge.sim.scaling --train data/train_v2 --test data/test_v2 --out runs/scaling``
``[--scenes 160 800 1600] [--hidden 64 128] [--members 2] [--steps 4000] [--eval-rounds 100] [--eval-seed 3000]``

Steps (each skipped when its output exists, so the study resumes; every step is one of the project's commands):

1. the occupancy network on the training data (``bayesgrasp_core.train.occupancy``), shared by every ratio run
   (or, with ``--occupancy-from``, that of a weights directory: the study then varies the ratio alone);
2. per (scenes, hidden): ``--members`` ratio members on the first ``scenes`` training scenes
   (``bayesgrasp_core.train.ratio --max-scenes --hidden-dim``), their test AUC and ECE;
3. a weights directory of that occupancy network and those members (the shipped segmenter;
   ``bayesgrasp_core.train.export --segmenter-from``);
4. the first grasp of the full method (``--max-attempts 1``) on ``--eval-rounds`` packed scenes of the test objects
   with scene seeds ``eval-seed ..`` (3000-3099 by default: the development range, kept apart from the seeds of
   any committed report), ``sim_bridge.sim.benchmark``; and the shipped weights on the same scenes as the reference.

The table goes to ``<out>/scaling.json`` (and ``--json``), the plot to ``<out>/scaling.png`` (and ``--png``).
"""

from __future__ import annotations

import argparse
import datetime
import json
import shutil
import subprocess
from dataclasses import asdict
import sys
from pathlib import Path

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR

__all__ = ["run_study", "collect", "plot", "occupancy_checkpoint", "first_grasp", "table_row", "main"]


def _run(args: list[str], log: Path) -> None:
    """Run one project command (python -m ...), its output appended to log; raise with its tail on failure."""
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("a") as f:
        f.write(f"$ python -m {' '.join(args)}\n")
        f.flush()
        done = subprocess.run([sys.executable, "-m", *args], stdout=f, stderr=subprocess.STDOUT, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"python -m {' '.join(args)} failed (exit {done.returncode}); see {log}")


def first_grasp(weights: Path, out: Path, rounds: int, seed: int, log: Path) -> None:
    """The full method's first grasp (``--max-attempts 1``) on ``rounds`` packed scenes from ``seed`` into ``out``,
    unless that run is there already."""
    if not (out / "packed" / "full" / "summary.json").exists():
        _run(["sim_bridge.sim.benchmark", "--rounds", str(rounds), "--methods", "full", "--pile-rounds", "0",
              "--efficiency-scenes", "0", "--max-attempts", "1", "--seed", str(seed), "--weights", str(weights),
              "--out", str(out)], log)


def occupancy_checkpoint(weights: Path, occ: Path) -> None:
    """The occupancy network of a weights directory as a training checkpoint (what the ratio command reads)."""
    import torch

    from bayesgrasp_core.posterior import GraspModels

    occ.mkdir(parents=True, exist_ok=True)
    network = GraspModels.load(weights).occupancy
    torch.save({"model": network.state_dict(), "optimizer": {}, "step": 0, "wall_s": 0.0}, occ / "occupancy.pt")
    (occ / "occupancy.config.json").write_text(json.dumps({"model": asdict(network.config), "from": str(weights)}))
    shutil.copy(weights / "occupancy_metrics.json", occ / "occupancy_metrics.json")


def run_study(args: argparse.Namespace) -> None:
    """Steps 1-4 of the module docstring, resuming."""
    out: Path = args.out
    log = out / "study.log"
    occ = out / "occupancy"
    if args.occupancy_from is not None and not (occ / "occupancy_metrics.json").exists():
        occupancy_checkpoint(args.occupancy_from, occ)
    if not (occ / "occupancy_metrics.json").exists():
        _run(["bayesgrasp_core.train.occupancy", "--train", str(args.train), "--test", str(args.test), "--out", str(occ),
              "--steps", str(args.occupancy_steps)], log)
    first_grasp(args.reference, out / "reference" / "first_grasp", args.eval_rounds, args.eval_seed, log)
    for scenes in args.scenes:
        for hidden in args.hidden:
            run = out / f"scenes{scenes}_hidden{hidden}"
            if not (run / "ratio_metrics.json").exists():
                _run(["bayesgrasp_core.train.ratio", "--train", str(args.train), "--test", str(args.test), "--out",
                      str(run), "--occupancy", str(occ / "occupancy.pt"), "--members", str(args.members), "--steps",
                      str(args.steps), "--max-scenes", str(scenes), "--hidden-dim", str(hidden)], log)
            weights = run / "weights"
            if not (weights / "configs.json").exists():
                for name in ("occupancy.pt", "occupancy.config.json", "occupancy_metrics.json"):
                    shutil.copy(occ / name, run / name)
                _run(["bayesgrasp_core.train.export", "--runs", str(run), "--to", str(weights), "--members",
                      str(args.members), "--segmenter-from", str(args.reference), "--train-data", str(args.train),
                      "--test-data", str(args.test)], log)
            first_grasp(weights, run / "first_grasp", args.eval_rounds, args.eval_seed, log)


def _summary(path: Path, method: str = "full") -> dict:
    s = json.loads((path / "packed" / method / "summary.json").read_text())
    return {"first_grasp_success": s["success_rate"], "first_grasp_ci95": s["success_rate_ci95"], "scenes": s["rounds"],
            "grasps": s["grasps"], "first_grasp_outcomes": s.get("outcomes", {})}


def table_row(run: Path, label: str) -> dict:
    """One table row from a run directory: its ratio's metrics and config, weights, first-grasp results (the full
    method's, and the robust decision's where ``first_grasp_robust`` exists)."""
    metrics = json.loads((run / "ratio_metrics.json").read_text())
    config = json.loads((run / "ratio_seed0.config.json").read_text())
    size = sum(p.stat().st_size for p in (run / "weights").glob("*.safetensors"))
    occ_path = run / "occupancy_metrics.json"
    occupancy = json.loads(occ_path.read_text()) if occ_path.exists() else {}
    occ_config = run / "occupancy.config.json"
    occ_model = json.loads(occ_config.read_text())["model"] if occ_config.exists() else {}
    row = {"run": label, "train_scenes": metrics.get("train_scenes"), "train_trials": metrics["train_trials"],
           "hidden_dim": config["model"]["hidden_dim"], "crop_size_m": config["model"]["crop_size_m"],
           "crop_cells": config["model"]["crop_cells"], "crop_kind": config["model"].get("crop_kind", "xy"),
           "gripper_cells": config["model"].get("gripper_cells"), "members": len(metrics["members"]),
           "steps": config["steps"], "occupancy_train_scenes": occupancy.get("train_scenes"),
           "occupancy_steps": occupancy.get("steps"), "occupancy_resolution": occ_model.get("resolution"),
           "occupancy_feature_dim": occ_model.get("feature_dim"),
           "test_auc": metrics["ensemble"]["auc"], "test_ece": metrics["ensemble"]["ece"], "weights_mb": size / 1e6,
           **_summary(run / "first_grasp")}
    robust = run / "first_grasp_robust"
    if (robust / "packed" / "full_robust" / "summary.json").exists():
        s = json.loads((robust / "packed" / "full_robust" / "summary.json").read_text())
        row.update({"robust_first_grasp_success": s["success_rate"], "robust_first_grasp_ci95": s["success_rate_ci95"]})
    return row


def collect(args: argparse.Namespace) -> dict:
    """The study's table from the files the steps wrote (and from the ``--extra`` run directories)."""
    out: Path = args.out
    rows = []
    for scenes in args.scenes:
        for hidden in args.hidden:
            run = out / f"scenes{scenes}_hidden{hidden}"
            if (run / "first_grasp" / "packed" / "full" / "summary.json").exists():
                rows.append({**table_row(run, run.name), "train_scenes": scenes})
    for spec in args.extra:
        path, _, label = str(spec).partition("=")
        run = Path(path)
        if (run / "first_grasp" / "packed" / "full" / "summary.json").exists():
            rows.append(table_row(run, label or run.name))
    occupancy = json.loads((out / "occupancy" / "occupancy_metrics.json").read_text())
    reference = out / "reference" / "first_grasp"
    return {"date": datetime.date.today().isoformat(),
            "machine": machine_description(),
            "train": str(args.train), "test": str(args.test), "eval_seeds": [args.eval_seed, args.eval_seed + args.eval_rounds - 1],
            "occupancy": {k: occupancy.get(k) for k in ("iou_uniform_queries", "iou_all_queries", "accuracy", "steps",
                                                         "train_scenes", "params")},
            "reference_shipped_weights": _summary(reference) if reference.exists() else None,
            "reference_label": args.reference_label, "rows": rows}


def plot(table: dict, path: Path) -> None:
    """First-grasp success and AUC against training trials, one line per capacity."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    extra = sum(1 for r in table["rows"] if not r["run"].startswith("scenes"))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5 + 0.18 * extra))
    study = [r for r in table["rows"] if r["run"].startswith("scenes")]
    for hidden in sorted({r["hidden_dim"] for r in study}):
        rows = sorted((r for r in study if r["hidden_dim"] == hidden), key=lambda r: r["train_trials"])
        x = [r["train_trials"] for r in rows]
        y = [100 * r["first_grasp_success"] for r in rows]
        err = [[100 * (r["first_grasp_success"] - r["first_grasp_ci95"][0]) for r in rows],
               [100 * (r["first_grasp_ci95"][1] - r["first_grasp_success"]) for r in rows]]
        ax1.errorbar(x, y, yerr=err, marker="o", capsize=3, label=f"hidden {hidden}")
        ax2.plot(x, [r["test_auc"] for r in rows], marker="o", label=f"hidden {hidden}")
    extras = [r for r in table["rows"] if not r["run"].startswith("scenes")]  # the extra runs: single points
    colours = plt.get_cmap("tab20")  # 20 distinct colours: the default cycle repeats after 10
    for k, r in enumerate(extras):
        line = ax1.errorbar([r["train_trials"]], [100 * r["first_grasp_success"]], marker="s", capsize=3, ls="none",
                            color=colours(k % colours.N),
                            yerr=[[100 * (r["first_grasp_success"] - r["first_grasp_ci95"][0])],
                                  [100 * (r["first_grasp_ci95"][1] - r["first_grasp_success"])]],
                            label=f"{r['run']} ({r['members']} members, {r['steps']} steps)")
        ax2.plot([r["train_trials"]], [r["test_auc"]], marker="s", ls="none", color=line[0].get_color())
    ref = table.get("reference_shipped_weights")
    if ref:
        ax1.axhline(100 * ref["first_grasp_success"], color="0.5", ls="--",
                    label=table.get("reference_label", "shipped weights"))
    for ax in (ax1, ax2):
        ax.set_xscale("log")
        ax.set_xlabel("training trials")
    handles, labels = ax1.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=7, frameon=False)
    ax1.set_ylabel("first-grasp success of the MAP, % (95 % CI)")
    ax2.set_ylabel("ratio ensemble test AUC")
    ax1.set_title("packed test scenes (development seeds)")
    ax2.set_title("test trials")
    fig.tight_layout(rect=(0, 0.05 + 0.035 * extra, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", type=Path, default=Path("data/train_v2"))
    parser.add_argument("--test", type=Path, default=Path("data/test_v2"))
    parser.add_argument("--out", type=Path, default=Path("runs/scaling"))
    parser.add_argument("--scenes", type=int, nargs="+", default=[160, 800, 1600])
    parser.add_argument("--hidden", type=int, nargs="+", default=[64, 128])
    parser.add_argument("--members", type=int, default=2)
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--occupancy-steps", type=int, default=6000)
    parser.add_argument("--occupancy-from", type=Path, default=None,
                        help="use this weights directory's occupancy network instead of training one")
    parser.add_argument("--eval-rounds", type=int, default=100)
    parser.add_argument("--eval-seed", type=int, default=3000)
    parser.add_argument("--reference", type=Path, default=DEFAULT_WEIGHTS_DIR, help="weights to compare with")
    parser.add_argument("--reference-label", default="the shipped weights (model card)",
                        help="what the reference row is called in the table and the plot")
    parser.add_argument("--json", type=Path, default=None, help="also write the table here")
    parser.add_argument("--png", type=Path, default=None, help="also write the plot here")
    parser.add_argument("--collect-only", action="store_true", help="tabulate what exists, run nothing")
    parser.add_argument("--extra", nargs="*", default=[],
                        help="more run directories to tabulate (ratio_metrics.json, weights/, first_grasp/ in each), "
                             "each DIR or DIR=LABEL")
    args = parser.parse_args(argv)
    if not args.collect_only:
        run_study(args)
    table = collect(args)
    for path in filter(None, (args.out / "scaling.json", args.json)):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(table, indent=2))
    if table["rows"]:
        for path in filter(None, (args.out / "scaling.png", args.png)):
            plot(table, path)
    for r in table["rows"]:
        print(f"{r['run']:22s} ({r['train_trials']:7d} trials, {r['members']} members) hidden {r['hidden_dim']:4d}: AUC "
              f"{r['test_auc']:.3f} ECE {r['test_ece']:.3f} first grasp {100 * r['first_grasp_success']:.1f} % "
              f"[{100 * r['first_grasp_ci95'][0]:.1f}, {100 * r['first_grasp_ci95'][1]:.1f}]")
    ref = table["reference_shipped_weights"]
    if ref:
        print(f"{table['reference_label']}: first grasp {100 * ref['first_grasp_success']:.1f} % on the same scenes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
