"""A report's re-run while it is under way: its finished methods beside the committed report's, on the same scenes.

``python -m sim_bridge.sim.report_progress --sim RUNS/sim [--report docs/report/report.json]``
``[--out docs/benchmarks/report_progress.json] [--archive docs/report/sim_progress.tar.xz]``

The whole report (:mod:`sim_bridge.report`: 200 packed and 100 pile rounds of 18 method rows) takes about 2.5 hours
of this machine's 2 cores, longer than what is left of a session after a promotion. Its simulation resumes from
``<out>/sim`` (one directory per scene type and method, a method's ``summary.json`` written when its rounds are
done), so it can run across sessions; this command says where it stands:

* every method whose run has finished all the report's rounds, on the report's harness (its seed, camera, noise and
  protocol) and with the fingerprint of the weights being measured, is a row beside the committed report's row of
  the same method (the weights that report measured: its ``meta.weights_fingerprint``);
* the methods still running or not started are listed with their rounds done;
* ``--archive`` packs the run records (``rounds.jsonl``, ``run_config.json``, ``summary.json``; tens of kilobytes
  each, compressed) so that a session on another machine resumes the report from them
  (``tar -xJf ARCHIVE -C RUNS/sim``, then the report command with ``--out RUNS``).

``python -m sim_bridge.doc_tables`` renders the JSON (``report_progress``); the renderer is :func:`render`.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import tarfile
from pathlib import Path

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.train.common import save_json
from sim_bridge.doc_tables_ranking import ci_text

__all__ = ["RECORD_FILES", "progress", "archive", "render", "main"]

RECORD_FILES = ("rounds.jsonl", "scenes.jsonl", "run_config.json", "summary.json")
"""The files that resume a run (a method's rounds; the sample-efficiency study's scenes)."""
FIGURES = ("success_rate", "success_rate_ci95", "percent_cleared", "percent_cleared_ci95", "grasps")
"""What the table keeps of a run's summary."""


def _rounds_done(directory: Path) -> int:
    path = directory / "rounds.jsonl"
    return sum(1 for line in path.read_text().splitlines() if line.startswith('{"round')) if path.is_file() else 0


def progress(sim: Path, report: dict) -> dict:
    """The finished and unfinished methods of the re-run under ``sim`` against the committed ``report``.

    ValueError when a run is of other scenes than the report's (its harness seed or scene type differs).
    """
    meta, clutter = report["meta"], report["simulation"]["clutter"]
    expected = {"packed": int(meta["rounds"]), "pile": int(meta["pile_rounds"])}
    rows, running, fingerprints = [], [], set()
    for scene_type, methods in clutter.items():
        for method in methods:
            directory = sim / scene_type / method
            done = _rounds_done(directory)
            config_path = directory / "run_config.json"
            if not config_path.is_file():
                running.append({"scene_type": scene_type, "method": method, "rounds_done": 0})
                continue
            harness = json.loads(config_path.read_text())
            if int(harness["harness"]["seed"]) != int(meta["seed"]) or \
                    harness["harness"]["scene"]["scene_type"] != scene_type:
                raise ValueError(f"{directory}: not the report's scenes (seed {harness['harness']['seed']}, "
                                 f"{harness['harness']['scene']['scene_type']})")
            summary_path = directory / "summary.json"
            summary = json.loads(summary_path.read_text()) if summary_path.is_file() else None
            if summary is None or int(summary["rounds"]) != expected[scene_type]:
                running.append({"scene_type": scene_type, "method": method, "rounds_done": done})
                continue
            if "weights_fingerprint" in harness:
                fingerprints.add(harness["weights_fingerprint"])
            rows.append({"scene_type": scene_type, "method": method,
                         "now": {k: summary[k] for k in FIGURES},
                         "report": {k: methods[method][k] for k in FIGURES}})
    if len(fingerprints) > 1:
        raise ValueError(f"the finished runs under {sim} are of {len(fingerprints)} different weights")
    return {"date": datetime.date.today().isoformat(), "machine": machine_description(),
            "seeds": [int(meta["seed"]), int(meta["seed"]) + expected["packed"] - 1], "rounds": expected,
            "weights_fingerprint": next(iter(fingerprints), None),
            "report_weights_fingerprint": meta.get("weights_fingerprint"), "report_date": meta["date"],
            "rows": rows, "running": running}


def archive(sim: Path, path: Path) -> int:
    """Pack the run records under ``sim`` into ``path`` (tar.xz, paths relative to ``sim``); returns the file count."""
    files = sorted(p for p in sim.rglob("*") if p.is_file() and p.name in RECORD_FILES)
    path.parent.mkdir(parents=True, exist_ok=True)
    with tarfile.open(path, "w:xz") as tar:
        for p in files:
            tar.add(p, arcname=str(p.relative_to(sim)))
    return len(files)


def render(result: dict) -> list[str]:
    """The finished methods beside the previous report's (docs/benchmarks/report_progress.json): the committed
    report while the run is under way, the report it replaced once it is committed."""
    short = (result["weights_fingerprint"] or "?")[:12]
    which = "its finished methods" if result["running"] else "every method"
    lines = [f"Measured {result['date']} on {result['machine']}: the report's run on the weights `{short}...` "
             f"(scene seeds {result['seeds'][0]}-{result['seeds'][1]}, {result['rounds']['packed']} packed / "
             f"{result['rounds']['pile']} pile rounds), {which} beside the previous report's "
             f"(`{(result['report_weights_fingerprint'] or '?')[:12]}...`, {result['report_date']}) on the same "
             f"scenes (`{result.get('path', 'docs/benchmarks/report_progress.json')}`; 95 % Wilson intervals).", "",
             "| scenes | method | success %: now | success %: before | cleared %: now | cleared %: before |",
             "|---|---|---|---|---|---|"]
    for r in result["rows"]:
        now, rep = r["now"], r["report"]
        lines.append(f"| {r['scene_type']} | {r['method']} | "
                     f"{ci_text(now['success_rate'], now['success_rate_ci95'], 100.0)} | "
                     f"{ci_text(rep['success_rate'], rep['success_rate_ci95'], 100.0)} | "
                     f"{ci_text(now['percent_cleared'], now['percent_cleared_ci95'])} | "
                     f"{ci_text(rep['percent_cleared'], rep['percent_cleared_ci95'])} |")
    if result["running"]:
        lines += ["", "Not finished yet (rounds done): " + ", ".join(
            f"{r['scene_type']} {r['method']} ({r['rounds_done']})" for r in result["running"]) + "."]
    return lines


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim", type=Path, required=True, help="the re-run's <out>/sim directory")
    parser.add_argument("--report", type=Path, default=Path("docs/report/report.json"))
    parser.add_argument("--out", type=Path, default=Path("docs/benchmarks/report_progress.json"))
    parser.add_argument("--archive", type=Path, default=None, help="also pack the run records here (.tar.xz)")
    args = parser.parse_args(argv)
    for path, what in ((args.sim, "--sim"), (args.report, "--report")):
        if not path.exists():
            parser.error(f"{what} {path} does not exist")
    try:
        result = {**progress(args.sim, json.loads(args.report.read_text())), "path": str(args.out)}
    except (ValueError, KeyError) as err:
        parser.error(str(err))
    save_json(args.out, result)
    print("\n".join(render(result)))
    if args.archive is not None:
        print(f"packed {archive(args.sim, args.archive)} run records into {args.archive}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
