"""The held-out shapes' table (``docs/benchmarks/heldout.json``) from benchmark run directories, one row each.

``python -m sim_bridge.sim.heldout_table --row full runs/s9/heldout/packed/full --row "full, session-2 weights"
runs/heldout/packed/full ... --weights TEXT --command TEXT``

Each ``--row LABEL DIR`` is one method's clutter-removal run of :mod:`sim_bridge.sim.benchmark` made with
``--objects heldout`` (its ``summary.json`` and ``run_config.json``). Every row must be of the same scenes (the
harness record, the seeds and the round count), or the table is refused: a held-out figure compares like with like
only on the same rounds. The first row must be ``full`` (the renderer names the round count from it).
``--keep LABEL NEW_LABEL`` carries a row over from an earlier table (``--keep-from``, by default the ``--out`` file
being replaced) under a new label, so rows whose runs were made on another machine survive a re-measurement; it is
refused unless the earlier table is of the same scene seeds and scene type. ``python -m sim_bridge.doc_tables``
renders the JSON into ``docs/benchmarks.md``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from pathlib import Path

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.train.common import save_json

__all__ = ["ROW_KEYS", "heldout_table", "keep_rows", "main"]

ROW_KEYS = ("rounds", "grasps", "successes", "objects_placed", "objects_cleared", "success_rate",
            "success_rate_ci95", "percent_cleared", "percent_cleared_ci95", "outcomes")
"""The figures of a run's summary.json the table keeps."""


def _scenes(directory: Path, summary: dict) -> dict:
    """What makes two runs the same scenes: the harness record (the seed included) and the round count."""
    return {"harness": json.loads((directory / "run_config.json").read_text())["harness"], "rounds": summary["rounds"]}


def heldout_table(rows: list[tuple[str, Path]]) -> dict:
    """label -> the run's figures, with the scenes' seeds; ValueError when the runs are not of the same scenes."""
    if not rows or rows[0][0] != "full":
        raise ValueError("the first row must be labelled 'full'")
    for label, directory in rows:
        for name in ("summary.json", "run_config.json"):
            if not (directory / name).is_file():
                raise FileNotFoundError(f"row {label!r}: {directory / name} does not exist (not a finished run)")
    summaries = {label: json.loads((d / "summary.json").read_text()) for label, d in rows}
    first = _scenes(rows[0][1], summaries[rows[0][0]])
    for label, directory in rows[1:]:
        if _scenes(directory, summaries[label]) != first:
            raise ValueError(f"row {label!r}: {directory} is not of the same scenes as {rows[0][1]}")
    if first["harness"]["scene"]["object_set"] != "heldout":
        raise ValueError(f"{rows[0][1]} was not run on the held-out shapes (--objects heldout)")
    seed = int(first["harness"]["seed"])
    table = {label: {k: summaries[label][k] for k in ROW_KEYS} for label, _ in rows}
    return {"scene_seeds": [seed, seed + first["rounds"] - 1],
            "scene_type": first["harness"]["scene"]["scene_type"], "rows": table}


def keep_rows(table: dict, earlier: dict, keeps: list[tuple[str, str]]) -> dict:
    """``table`` with the rows ``keeps`` names (earlier label, new label) appended from ``earlier``.

    ValueError when the earlier table is of other scenes, lacks a label, or a new label is taken already.
    """
    for key in ("scene_seeds", "scene_type"):
        if earlier.get(key) != table[key]:
            raise ValueError(f"the earlier table's {key} {earlier.get(key)!r} is not {table[key]!r}: other scenes")
    rows = dict(table["rows"])
    for label, new_label in keeps:
        if label not in earlier.get("rows", {}):
            raise ValueError(f"the earlier table has no row {label!r} (it has {', '.join(earlier.get('rows', {}))})")
        if new_label in rows:
            raise ValueError(f"row {new_label!r} is there already")
        rows[new_label] = earlier["rows"][label]
    return {**table, "rows": rows}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--row", nargs=2, action="append", required=True, metavar=("LABEL", "DIR"),
                        help="a row's label and its method's run directory (repeatable; the first is 'full')")
    parser.add_argument("--weights", required=True, help="which weights made which rows (printed above the table)")
    parser.add_argument("--command", required=True, help="the benchmark commands that made the runs")
    parser.add_argument("--keep", nargs=2, action="append", default=[], metavar=("LABEL", "NEW_LABEL"),
                        help="carry the earlier table's row LABEL over as NEW_LABEL (repeatable)")
    parser.add_argument("--keep-from", type=Path, default=None, help="the earlier table (default: --out)")
    parser.add_argument("--out", type=Path, default=Path("docs/benchmarks/heldout.json"))
    args = parser.parse_args(argv)
    try:
        table = heldout_table([(label, Path(d)) for label, d in args.row])
        if args.keep:
            earlier = args.keep_from or args.out
            if not earlier.is_file():
                raise FileNotFoundError(f"--keep: the earlier table {earlier} does not exist")
            table = keep_rows(table, json.loads(earlier.read_text()), [tuple(k) for k in args.keep])
    except (ValueError, FileNotFoundError) as err:
        parser.error(str(err))
    payload = {"date": datetime.date.today().isoformat(), "machine": machine_description(), "command": args.command,
               "objects": "heldout (sim_bridge.sim.shapes.heldout_object_set: 100 compounds, never trained or tuned on)",
               "weights": args.weights, **table}
    save_json(args.out, payload)
    for label, row in table["rows"].items():
        print(f"{label:>32}: success {100 * row['success_rate']:.1f} %, cleared {row['percent_cleared']:.1f} %")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
