"""Committed figures that cannot go stale: the generated sections of the committed docs equal what their JSON says."""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_report_carries_the_committed_reliability_and_heldout_figures() -> None:
    from sim_bridge.report import INCLUDED_SECTIONS, _markers

    report = json.loads((ROOT / "docs" / "report" / "report.json").read_text())
    text = (ROOT / "docs" / "report" / "report.md").read_text()
    assert set(INCLUDED_SECTIONS) == {"reliability", "heldout"}
    for key, render in INCLUDED_SECTIONS.items():
        committed = json.loads((ROOT / "docs" / "benchmarks" / f"{key}.json").read_text())
        begin, end = _markers(key)
        section = text.split(begin)[1].split(end)[0]
        assert section.strip() == "\n".join(render(committed)).strip(), key
        assert report[key] == committed, key
    reliability = report["reliability"]
    assert reliability["requests_lost"] == 0 and reliability["double_executions"] == 0
