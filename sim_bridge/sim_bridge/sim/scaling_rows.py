"""Rows added to a committed scaling table (``docs/benchmarks/scaling.json``) without its run directories.

``python -m sim_bridge.sim.scaling_rows --table docs/benchmarks/scaling.json --weights DIR LABEL``
``[--relabel OLD NEW] [--out runs/scaling_rows] [--png docs/benchmarks/scaling.png]``

The scaling study (:mod:`sim_bridge.sim.scaling`) builds its table from the run directories that trained each row;
those live on the machine that made them. When weights are promoted on another machine, their row is measured here
from the weights directory alone: its model card's files give the ratio's metrics and configuration
(``ratio_metrics.json``, ``train_ratio_seed0.config.json``) and the occupancy network's (``occupancy_metrics.json``,
``configs.json``), and the first grasp of the full method is run on the table's own development scenes (its
``eval_seeds``, ``--max-attempts 1``, as every other row). ``--relabel OLD NEW`` renames earlier rows (a promotion
turns "shipped: ..." into "previously shipped: ..."). The table is rewritten in place, with the plot beside it
when ``--png`` is given.
"""

from __future__ import annotations

import argparse
import datetime
import json
import shutil
import sys
from pathlib import Path

from bayesgrasp_core.benchmarks.machine import machine_description
from sim_bridge.sim.scaling import first_grasp, plot, table_row

__all__ = ["run_dir_from_weights", "add_rows", "relabel", "main"]

WEIGHT_FILES = {"ratio_metrics.json": "ratio_metrics.json", "train_ratio_seed0.config.json": "ratio_seed0.config.json",
                "occupancy_metrics.json": "occupancy_metrics.json"}
"""A weights directory's files -> the names a scaling run directory gives them."""


def run_dir_from_weights(weights: Path, run: Path) -> Path:
    """A scaling run directory (what :func:`sim_bridge.sim.scaling.table_row` reads) made from a weights directory."""
    missing = [name for name in (*WEIGHT_FILES, "configs.json") if not (weights / name).is_file()]
    if missing:
        raise FileNotFoundError(f"{weights} is not a weights directory with its model card's files: "
                                f"{', '.join(missing)} missing")
    run.mkdir(parents=True, exist_ok=True)
    for name, new_name in WEIGHT_FILES.items():
        shutil.copy(weights / name, run / new_name)
    occupancy = json.loads((weights / "configs.json").read_text())["occupancy"]
    (run / "occupancy.config.json").write_text(json.dumps({"model": occupancy, "from": str(weights)}))
    if not (run / "weights").exists():
        shutil.copytree(weights, run / "weights")
    return run


def relabel(table: dict, renames: list[tuple[str, str]]) -> dict:
    """``table`` with rows renamed; ValueError when an old label is absent or a new one is taken."""
    labels = [r["run"] for r in table["rows"]]
    for old, new in renames:
        if old not in labels:
            raise ValueError(f"no row {old!r} to relabel (rows: {'; '.join(labels)})")
        if new in labels:
            raise ValueError(f"row {new!r} exists already")
        labels[labels.index(old)] = new
    return {**table, "rows": [{**r, "run": label} for r, label in zip(table["rows"], labels)]}


def add_rows(table: dict, rows: list[dict]) -> dict:
    """``table`` with ``rows`` appended, each with the date and machine of its measurement (``measured``; the
    table's own date and machine stay those of the study); ValueError on a label taken."""
    taken = {r["run"] for r in table["rows"]}
    for row in rows:
        if row["run"] in taken:
            raise ValueError(f"row {row['run']!r} exists already")
        taken.add(row["run"])
    measured = {"date": datetime.date.today().isoformat(), "machine": machine_description()}
    return {**table, "rows": [*table["rows"], *({**row, "measured": measured} for row in rows)]}


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--table", type=Path, default=Path("docs/benchmarks/scaling.json"))
    parser.add_argument("--weights", nargs=2, action="append", default=[], metavar=("DIR", "LABEL"),
                        help="a weights directory and its row's label (repeatable)")
    parser.add_argument("--relabel", nargs=2, action="append", default=[], metavar=("OLD", "NEW"))
    parser.add_argument("--out", type=Path, default=Path("runs/scaling_rows"), help="the rows' run directories")
    parser.add_argument("--png", type=Path, default=None, help="rewrite the plot here")
    args = parser.parse_args(argv)
    if not args.table.is_file():
        parser.error(f"--table {args.table} does not exist")
    table = json.loads(args.table.read_text())
    first_seed, last_seed = table["eval_seeds"]
    try:
        table = relabel(table, [tuple(r) for r in args.relabel])
        rows = []
        for k, (weights, label) in enumerate(args.weights):
            run = run_dir_from_weights(Path(weights), args.out / f"row{k}")
            first_grasp(run / "weights", run / "first_grasp", last_seed - first_seed + 1, first_seed, run / "log.txt")
            rows.append(table_row(run, label))
        table = add_rows(table, rows)
    except (ValueError, FileNotFoundError, RuntimeError) as err:
        parser.error(str(err))
    args.table.write_text(json.dumps(table, indent=2))
    if args.png is not None:
        plot(table, args.png)
    for r in rows:
        print(f"{r['run']}: first grasp {100 * r['first_grasp_success']:.1f} % "
              f"[{100 * r['first_grasp_ci95'][0]:.1f}, {100 * r['first_grasp_ci95'][1]:.1f}], AUC {r['test_auc']:.3f}")
    print(f"wrote {args.table}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
