"""Train the depth segmentation U-Net on simulated (noisy) depth and ground-truth masks; report test IoU.

``python -m bayesgrasp_core.train.segmentation --train data/train --test data/test --out runs/train/segmenter``

Loss: binary cross-entropy per pixel at the network's resolution (the mask subsampled like the input,
every d-th pixel), Adam. Augmentation: a random horizontal flip. Metric: IoU of the thresholded full-resolution mask
against the ground truth over the test scenes (pixel counts summed). Checkpoints every 50 steps; re-running
resumes.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from bayesgrasp_core.posterior import Segmenter, SegmenterConfig
from bayesgrasp_core.train.common import add_data_arguments, Checkpoint, load_scenes, run_steps, save_json

__all__ = ["SegTrainConfig", "train_segmenter", "segmentation_iou", "load_segmenter_weights"]


@dataclass
class SegTrainConfig:
    model: SegmenterConfig = field(default_factory=SegmenterConfig)
    steps: int = 1500
    batch_size: int = 8
    learning_rate: float = 2e-3
    seed: int = 0
    checkpoint_every: int = 50
    init_from: str | None = None
    """A weights directory whose U-Net the training starts from (fine-tuning; its configuration is the model's)."""


def load_segmenter_weights(directory: Path) -> tuple[SegmenterConfig, dict[str, torch.Tensor]]:
    """The U-Net configuration and state of a weights directory (configs.json, segmenter.safetensors: safe to load);
    ValueError naming the file when one is missing or unreadable."""
    from safetensors.torch import load_file

    try:
        config = SegmenterConfig(**json.loads((directory / "configs.json").read_text())["segmenter"])
        return config, load_file(str(directory / "segmenter.safetensors"))
    except (OSError, KeyError, TypeError, ValueError) as err:
        raise ValueError(f"{directory}: no readable segmenter ({err})") from err


def _depth_batch(depth_mm: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(depth_mm.astype(np.float32) / 1000.0)


def segmentation_iou(model: Segmenter, depth_mm: np.ndarray, masks: np.ndarray, batch: int = 8) -> float:
    """IoU of the model's masks with the ground truth over all scenes (pooled pixel counts)."""
    inter = union = 0
    with torch.no_grad():
        for i in range(0, len(depth_mm), batch):
            depth = _depth_batch(depth_mm[i:i + batch])
            pred = (torch.sigmoid(model(depth)) > model.config.threshold).numpy() & (depth.numpy() > 0)
            gt = masks[i:i + batch]
            inter += int((pred & gt).sum())
            union += int((pred | gt).sum())
    return inter / max(union, 1)


def train_segmenter(train_dir: Path | list[Path], test_dir: Path, out: Path, cfg: SegTrainConfig, show_progress: bool = True) -> dict:
    """Train (resumably) and evaluate; returns the metrics written to out/segmenter_metrics.json."""
    torch.manual_seed(cfg.seed)
    data = load_scenes(train_dir, ["depth_mm", "mask"])
    model = Segmenter(cfg.model)
    if cfg.init_from is not None:
        config, state = load_segmenter_weights(Path(cfg.init_from))
        if config != cfg.model:
            raise ValueError(f"{cfg.init_from}: its segmenter is {config}, the training's {cfg.model}")
        model.load_state_dict(state)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.learning_rate)
    d = cfg.model.downsample

    def loss_fn(rng: np.random.Generator) -> torch.Tensor:
        idx = rng.integers(0, len(data["depth_mm"]), cfg.batch_size)
        depth = _depth_batch(data["depth_mm"][idx])
        target = torch.from_numpy(data["mask"][idx][:, ::d, ::d].astype(np.float32))
        if rng.random() < 0.5:
            depth, target = depth.flip(-1), target.flip(-1)
        return F.binary_cross_entropy_with_logits(model.net(model.inputs(depth)).squeeze(1), target)

    step, wall = run_steps("segmenter", model, opt, Checkpoint(out / "segmenter.pt", cfg), cfg.steps,
                           cfg.checkpoint_every, loss_fn, cfg.seed, show_progress)
    test = load_scenes(test_dir, ["depth_mm", "mask"])
    metrics = {"test_iou": segmentation_iou(model, test["depth_mm"], test["mask"]), "test_scenes": len(test["mask"]),
               "train_scenes": len(data["mask"]), "steps": step, "train_wall_s": wall,
               "params": sum(p.numel() for p in model.parameters())}
    save_json(out / "segmenter_metrics.json", metrics)
    return metrics


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_data_arguments(parser)
    defaults, model = SegTrainConfig(), SegmenterConfig()
    parser.add_argument("--steps", type=int, default=defaults.steps)
    parser.add_argument("--batch-size", type=int, default=defaults.batch_size)
    parser.add_argument("--learning-rate", type=float, default=defaults.learning_rate)
    parser.add_argument("--base", type=int, default=model.base, help="channels of the U-Net's first level")
    parser.add_argument("--levels", type=int, default=model.depth, help="the U-Net's levels")
    parser.add_argument("--downsample", type=int, default=model.downsample, help="the input is depth[::d, ::d]")
    parser.add_argument("--init-from", type=Path, default=None,
                        help="a weights directory: fine-tune its U-Net (its configuration replaces --base, --levels, "
                             "--downsample)")
    args = parser.parse_args(argv)
    if min(args.steps, args.batch_size, args.base, args.levels, args.downsample) < 1 or not args.learning_rate > 0:
        parser.error("--steps, --batch-size, --base, --levels and --downsample must be >= 1, --learning-rate > 0")
    model = SegmenterConfig(downsample=args.downsample, base=args.base, depth=args.levels)
    if args.init_from is not None:
        try:
            model = load_segmenter_weights(args.init_from)[0]
        except ValueError as err:
            parser.error(str(err))
    cfg = SegTrainConfig(model=model, steps=args.steps, batch_size=args.batch_size, learning_rate=args.learning_rate,
                         init_from=None if args.init_from is None else str(args.init_from))
    metrics = train_segmenter(args.train, args.test, args.out, cfg)
    print(f"segmenter: test IoU {metrics['test_iou']:.3f} on {metrics['test_scenes']} scenes "
          f"({metrics['steps']} steps, {metrics['train_wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
