"""The training commands run end to end on a tiny generated data set and export loadable weights (a smoke run of
scripts/train_pipeline.sh's steps with a handful of iterations; it checks the plumbing, not the quality)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow


def _run(*args: str) -> str:
    out = subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout


def test_train_commands_end_to_end(tmp_path: Path) -> None:
    from bayesgrasp_core.posterior import GraspModels

    data = tmp_path / "data"
    for split, seed, objects in (("train", 5, "train"), ("test", 0, "test")):
        _run("sim_bridge.sim.datagen", "--out", str(data / split), "--scenes", "2", "--workers", "1", "--seed", str(seed),
             "--objects", objects, "--grasps-per-scene", "8", "--queries", "512", "--scenes-per-shard", "1")
    runs = tmp_path / "runs"
    common = ["--train", str(data / "train"), "--test", str(data / "test"), "--out", str(runs)]
    assert "test IoU" in _run("bayesgrasp_core.train.segmentation", *common, "--steps", "3")
    assert "occupancy: test IoU" in _run("bayesgrasp_core.train.occupancy", *common, "--steps", "3")
    out = _run("bayesgrasp_core.train.ratio", *common, "--occupancy", str(runs / "occupancy.pt"), "--members", "2",
               "--steps", "3")
    assert "ratio ensemble (2)" in out
    # resuming a finished run does no more steps
    assert json.loads((runs / "occupancy_metrics.json").read_text())["steps"] == 3
    _run("bayesgrasp_core.train.occupancy", *common, "--steps", "3")
    weights = tmp_path / "weights"
    _run("bayesgrasp_core.train.export", "--runs", str(runs), "--to", str(weights), "--members", "2",
         "--train-data", str(data / "train"), "--test-data", str(data / "test"))
    models = GraspModels.load(weights)
    assert len(models.ratio.members) == 2
    card = (weights / "MODEL_CARD.md").read_text()
    assert "## Metrics (test split)" in card and "segmentation IoU" in card
