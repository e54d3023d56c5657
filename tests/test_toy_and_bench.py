"""End to end: the toy command writes its table, JSON and figure; the throughput benchmark prints its figures.

These run reduced configurations (seconds): they check that the outputs are produced and well formed, not the
reported numbers (those come from the full run in the README).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow


def test_toy_quick_run_writes_table_json_and_figure(tmp_path: Path) -> None:
    out = subprocess.run([sys.executable, "-m", "bayesgrasp_core.toy.run", "--quick", "--no-progress",
                          "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "| S^1 | gHMC, learned ratio |" in out.stdout and "| S^3 | independent exact (floor) |" in out.stdout
    results = json.loads((tmp_path / "toy_results.json").read_text())["results"]
    assert [r["sphere"] for r in results] == ["S^1", "S^3"]
    for r in results:
        for key in ("ghmc_learned_ratio", "ghmc_exact_likelihood", "exact_floor"):
            m = r["metrics"][key]["mmd2"]
            assert m["mean"] >= 0.0 and len(r["per_observation"][key]["mmd2"]) == 3
        # the sampler with the exact likelihood is already close to the floor in the quick run
        assert r["metrics"]["ghmc_exact_likelihood"]["mmd2"]["mean"] < 5 * r["metrics"]["exact_floor"]["mmd2"]["mean"] + 0.01
    png = (tmp_path / "toy_posterior_S1.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    # a second run resumes from the checkpoints instead of retraining
    again = subprocess.run([sys.executable, "-m", "bayesgrasp_core.toy.run", "--quick", "--no-progress",
                            "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    assert json.loads((tmp_path / "toy_results.json").read_text())["results"][0]["ratio_training"] == \
        results[0]["ratio_training"]


def test_throughput_benchmark_prints_figures(tmp_path: Path) -> None:
    out_json = tmp_path / "bench.json"
    out = subprocess.run([sys.executable, "-m", "bayesgrasp_core.benchmarks.sampler_throughput", "--chains", "10",
                          "--transitions", "5", "--repeats", "1", "--out", str(out_json)],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    records = json.loads(out_json.read_text())["results"]
    assert {r["case"] for r in records} == {"S1 analytic", "S1 MLP", "S3 MLP", "R3xS1 MLP"}
    assert all(r["chain_transitions_per_s"] > 0 for r in records)
    assert "chain-transitions/s" in out.stdout
