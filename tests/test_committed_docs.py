"""Committed figures that cannot go stale: the generated sections of the committed docs equal what their JSON says."""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_report_carries_the_committed_reliability_figures() -> None:
    from sim_bridge.report import RELIABILITY_BEGIN, RELIABILITY_END, _reliability_section

    reliability = json.loads((ROOT / "docs" / "benchmarks" / "reliability.json").read_text())
    text = (ROOT / "docs" / "report" / "report.md").read_text()
    section = text.split(RELIABILITY_BEGIN)[1].split(RELIABILITY_END)[0]
    assert section.strip() == "\n".join(_reliability_section(reliability)).strip()
    assert json.loads((ROOT / "docs" / "report" / "report.json").read_text())["reliability"] == reliability
    assert reliability["requests_lost"] == 0 and reliability["double_executions"] == 0
