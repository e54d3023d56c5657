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
    _fine_tune_from(weights, common, tmp_path)
    _segmenter_for(weights, common, tmp_path)


def _segmenter_for(weights: Path, common: list[str], tmp_path: Path) -> None:
    """The U-Net fine-tuned from exported weights (--init-from, its architecture kept) and exported with their
    occupancy network and members (--occupancy-from, --ratio-from: scripts/train_segmenter.sh's steps)."""
    import torch

    from bayesgrasp_core.posterior import GraspModels

    runs, out = tmp_path / "seg_runs", tmp_path / "seg_weights"
    _run("bayesgrasp_core.train.segmentation", *common[:4], "--out", str(runs), "--init-from", str(weights),
         "--steps", "2", "--learning-rate", "1e-4")
    assert json.loads((runs / "segmenter.config.json").read_text())["init_from"] == str(weights)
    _run("bayesgrasp_core.train.export", "--runs", str(runs), "--to", str(out), "--occupancy-from", str(weights),
         "--ratio-from", str(weights), "--train-data", common[1], "--test-data", common[3])
    base, new = GraspModels.load(weights), GraspModels.load(out)
    kept = base.ratio.members[1].state_dict()
    assert len(new.ratio.members) == 2 and all(torch.equal(t, kept[k])
                                               for k, t in new.ratio.members[1].state_dict().items())
    moved = base.segmenter.state_dict()
    gap = max(float((t - moved[k]).abs().max()) for k, t in new.segmenter.state_dict().items())
    assert 0.0 < gap < 0.01  # two small steps from the exported U-Net
    bad = subprocess.run([sys.executable, "-m", "bayesgrasp_core.train.segmentation", *common[:4], "--out",
                          str(tmp_path / "none"), "--init-from", str(tmp_path / "nowhere")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "no readable segmenter" in bad.stderr


def _fine_tune_from(weights: Path, common: list[str], tmp_path: Path) -> None:
    """A sequential round fine-tunes the exported members (--init-from) over their own occupancy network and exports
    them with it (--occupancy-from); capacity options beside --init-from are refused."""
    import torch

    from bayesgrasp_core.posterior import GraspModels

    data = Path(common[1]).parent
    ft = tmp_path / "ft_runs"
    split = common[:4]  # --train DIR --test DIR
    _run("bayesgrasp_core.train.ratio", *split, "--out", str(ft), "--init-from", str(weights), "--members", "2",
         "--steps", "2", "--learning-rate", "1e-4")
    config = json.loads((ft / "ratio_seed1.config.json").read_text())
    assert config["init_from"] == str(weights) and config["learning_rate"] == 1e-4
    start = torch.load(ft / "ratio_seed0.pt", weights_only=True)["model"]
    shipped = GraspModels.load(weights).ratio.members[0].state_dict()
    # two small steps from the shipped member: close to it, not a fresh initialisation, and not unchanged
    gap = max(float((start[k] - shipped[k]).abs().max()) for k in shipped)
    assert 0.0 < gap < 0.01
    tuned = tmp_path / "tuned"
    _run("bayesgrasp_core.train.export", "--runs", str(ft), "--to", str(tuned), "--members", "2", "--segmenter-from",
         str(weights), "--occupancy-from", str(weights), "--train-data", str(data / "train"), "--test-data",
         str(data / "test"))
    models = GraspModels.load(tuned)
    same = GraspModels.load(weights).occupancy.state_dict()
    assert all(torch.equal(t, same[k]) for k, t in models.occupancy.state_dict().items())
    assert "fine-tuned from the members of" in (tuned / "MODEL_CARD.md").read_text()
    # the trials of one proposal only (here the informed one; a round's posterior trials in use)
    out = _run("bayesgrasp_core.train.ratio", *split, "--out", str(tmp_path / "informed"), "--init-from", str(weights),
               "--members", "1", "--steps", "1", "--trial-proposals", "informed", "--pose-jitter", "0.005", "0.1")
    assert "--trial-proposals informed: (2, " in out and "ratio ensemble (1)" in out
    jitter = json.loads((tmp_path / "informed" / "ratio_seed0.config.json").read_text())["jitter"]
    assert jitter == {"position_m": 0.005, "yaw_rad": 0.1}
    bad = subprocess.run([sys.executable, "-m", "bayesgrasp_core.train.ratio", *split, "--out", str(tmp_path / "j"),
                          "--init-from", str(weights), "--pose-jitter", "-0.01", "0"], capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 2 and "position_m must be finite and >= 0" in bad.stderr
    bad = subprocess.run([sys.executable, "-m", "bayesgrasp_core.train.ratio", *split, "--out", str(tmp_path / "w"),
                          "--init-from", str(weights), "--trial-proposals", "posterior"], capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 2 and "no scene has a trial of ['posterior']" in bad.stderr
    bad = subprocess.run([sys.executable, "-m", "bayesgrasp_core.train.ratio", *split, "--out", str(tmp_path / "z"),
                          "--init-from", str(weights), "--hidden-dim", "8"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "drop --hidden-dim" in bad.stderr
    bad = subprocess.run([sys.executable, "-m", "bayesgrasp_core.train.ratio", *split, "--out", str(tmp_path / "z"),
                          "--init-from", str(weights), "--occupancy-inputs"], capture_output=True, text=True,
                         timeout=120)  # these members read the xy crop: no gripper grid to carry the channel
    assert bad.returncode == 2 and "--occupancy-inputs needs gripper-grid members" in bad.stderr
    bad = subprocess.run([sys.executable, "-m", "bayesgrasp_core.train.ratio", *split, "--out", str(tmp_path / "z"),
                          "--init-from", str(tmp_path / "nothing")], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "not a bayesgrasp weights directory" in bad.stderr


def test_fine_tuned_occupancy_and_a_ratio_that_reads_it(tmp_path: Path) -> None:
    """--init-from starts the occupancy network from a checkpoint; --occupancy-inputs members export and load."""
    from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels

    data = tmp_path / "data"
    for split, seed, objects in (("train", 5, "train"), ("test", 0, "test")):
        _run("sim_bridge.sim.datagen", "--out", str(data / split), "--scenes", "1", "--workers", "1", "--seed", str(seed),
             "--objects", objects, "--grasps-per-scene", "8", "--queries", "512", "--scenes-per-shard", "1")
    base, ft = tmp_path / "base", tmp_path / "ft"
    split = ["--train", str(data / "train"), "--test", str(data / "test")]
    _run("bayesgrasp_core.train.occupancy", *split, "--out", str(base), "--steps", "2")
    _run("bayesgrasp_core.train.occupancy", *split, "--out", str(ft), "--steps", "2", "--init-from",
         str(base / "occupancy.pt"), "--learning-rate", "3e-4", "--batch-size", "2")
    assert json.loads((ft / "occupancy.config.json").read_text())["init_from"] == str(base / "occupancy.pt")
    out = _run("bayesgrasp_core.train.ratio", *split, "--out", str(ft), "--occupancy", str(ft / "occupancy.pt"),
               "--members", "1", "--steps", "2", "--crop-kind", "gripper", "--occupancy-inputs")
    assert "ratio ensemble (1)" in out
    weights = tmp_path / "weights"
    _run("bayesgrasp_core.train.export", "--runs", str(ft), "--to", str(weights), "--members", "1",
         "--segmenter-from", str(DEFAULT_WEIGHTS_DIR), "--train-data", str(data / "train"), "--test-data",
         str(data / "test"))
    assert GraspModels.load(weights).ratio.members[0].config.occupancy_inputs
    card = (weights / "MODEL_CARD.md").read_text()
    assert "steps of batch 2 x 1024 queries, starting from" in card and "(fine-tuning" in card
    bad = subprocess.run([sys.executable, "-m", "bayesgrasp_core.train.occupancy", *split, "--out", str(tmp_path / "x"),
                          "--init-from", str(tmp_path / "missing.pt")], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "no such checkpoint" in bad.stderr
    # the decoder alone, with the hidden queries weighted: the encoder (the planes the ratio reads) stays the start's
    dec = tmp_path / "dec"
    _run("bayesgrasp_core.train.occupancy", *split, "--out", str(dec), "--steps", "2", "--init-from",
         str(base / "occupancy.pt"), "--decoder-only", "--occluded-weight", "4")
    import torch

    start, tuned = (torch.load(d / "occupancy.pt", weights_only=True)["model"] for d in (base, dec))
    assert all(torch.equal(start[k], tuned[k]) for k in start if not k.startswith("dec_"))
    assert any(not torch.equal(start[k], tuned[k]) for k in start if k.startswith("dec_"))
    metrics = json.loads((dec / "occupancy_metrics.json").read_text())
    assert 0.0 <= metrics["iou_hidden_queries"] <= 1.0 and 0.0 <= metrics["iou_seen_queries"] <= 1.0
    bad = subprocess.run([sys.executable, "-m", "bayesgrasp_core.train.occupancy", *split, "--out", str(tmp_path / "y"),
                          "--decoder-only"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "decoder_only needs init_from" in bad.stderr
    _view_inputs(split, tmp_path, weights, json.loads((ft / "occupancy_metrics.json").read_text()))


def _view_inputs(split: list[str], tmp_path: Path, weights: Path, start_metrics: dict) -> None:
    """--view-inputs from a weights directory without them: the widened network computes what the start did (zero
    weights on the viewing ray), members train over it on the scenes' viewpoints, and the exported weights read the
    view."""
    from bayesgrasp_core.posterior import GraspModels

    untrained, view = tmp_path / "view0", tmp_path / "view"
    _run("bayesgrasp_core.train.occupancy", *split, "--out", str(untrained), "--steps", "0", "--init-from",
         str(weights), "--view-inputs")
    metrics = json.loads((untrained / "occupancy_metrics.json").read_text())
    assert metrics["iou_all_queries"] == start_metrics["iou_all_queries"]
    _run("bayesgrasp_core.train.occupancy", *split, "--out", str(view), "--steps", "1", "--init-from", str(weights),
         "--view-inputs")
    _run("bayesgrasp_core.train.ratio", *split, "--out", str(view), "--occupancy", str(view / "occupancy.pt"),
         "--members", "1", "--steps", "2", "--view-inputs")
    exported = tmp_path / "view_weights"
    _run("bayesgrasp_core.train.export", "--runs", str(view), "--to", str(exported), "--members", "1",
         "--segmenter-from", str(weights), "--train-data", split[1], "--test-data", split[3])
    models = GraspModels.load(exported)
    assert models.occupancy.config.view_inputs and models.ratio.members[0].config.view_inputs and models.reads_view
    _joint(split, tmp_path, exported)


def _joint(split: list[str], tmp_path: Path, weights: Path) -> None:
    """train.joint moves the occupancy network by both losses from a weights directory's network and members, writes it
    in train.occupancy's format, and train.ratio and train.export take it from there."""
    import torch

    from bayesgrasp_core.posterior import GraspModels
    from bayesgrasp_core.train.occupancy import load_occupancy_checkpoint

    runs = tmp_path / "joint"
    out = _run("bayesgrasp_core.train.joint", *split, "--out", str(runs), "--init-from", str(weights), "--heads", "1",
               "--steps", "2")
    assert "joint: test IoU" in out and "heads' test AUC" in out
    tuned = load_occupancy_checkpoint(runs / "occupancy.pt")
    start = GraspModels.load(weights).occupancy.state_dict()
    assert tuned.config.view_inputs
    assert any(not torch.equal(t, start[k]) for k, t in tuned.state_dict().items() if not k.startswith("dec_"))
    metrics = json.loads((runs / "occupancy_metrics.json").read_text())
    assert metrics["steps"] == 2 and len(metrics["head_auc"]) == 1 and (runs / "joint_losses.png").is_file()
    _run("bayesgrasp_core.train.ratio", *split, "--out", str(runs), "--occupancy", str(runs / "occupancy.pt"),
         "--init-from", str(weights), "--members", "1", "--steps", "1")
    exported = tmp_path / "joint_weights"
    _run("bayesgrasp_core.train.export", "--runs", str(runs), "--to", str(exported), "--members", "1",
         "--segmenter-from", str(weights), "--train-data", split[1], "--test-data", split[3])
    assert f"starting from `{weights}`" in (exported / "MODEL_CARD.md").read_text()
    models = GraspModels.load(exported)
    assert all(torch.equal(t, tuned.state_dict()[k]) for k, t in models.occupancy.state_dict().items())
    for argv, reason in ((["--heads", "3"], "has 1 members; 3 heads asked"),
                         (["--ratio-weight", "-1"], "ratio_weight >= 0")):
        bad = subprocess.run([sys.executable, "-m", "bayesgrasp_core.train.joint", *split, "--out",
                              str(tmp_path / "joint_bad"), "--init-from", str(weights), *argv], capture_output=True,
                             text=True, timeout=120)
        assert bad.returncode == 2 and reason in bad.stderr, bad.stderr[-500:]
