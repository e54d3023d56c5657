"""Train the Convolutional Occupancy Network on the simulated occupancy samples; report test IoU.

``python -m bayesgrasp_core.train.occupancy --train data/train --test data/test --out runs/train``

Each step: ``batch_size`` scenes, their clouds P (2048 points from the noisy depth under the true mask) and
``queries_per_scene`` of their labelled queries (drawn at random from the 8192: half uniform, half near surfaces);
binary cross-entropy on the occupancy logits; Adam. Metric: IoU of {p(o=1 | x, P) > 0.5} with the true occupancy
over all test queries, and the same restricted to the uniform half (the volumetric IoU of VGN/GIGA). Checkpoints
every 50 steps; re-running resumes.

Where the view hides the shape: ``--occluded-weight W`` multiplies the loss of the queries the scene's frame did not
see (behind the observed surface, :mod:`bayesgrasp_core.train.visibility`) by W (the weights are normalised to mean 1
in each batch). ``--decoder-only`` trains the decoder alone and keeps the encoder, hence the planes the ratio reads,
as the start checkpoint left them: the grasp prior p(o = 1 | x, P) changes and a ratio trained over the start
checkpoint stays valid.

Fine-tuning: ``--init-from CHECKPOINT`` (an ``occupancy.pt``, or a weights directory: its ``occupancy.safetensors``)
starts from another run's weights (same architecture) with a fresh optimiser,
usually with a lower ``--learning-rate`` and a larger ``--batch-size`` (``scripts/train_scaled.sh`` step 6). A
resumed run continues from its own checkpoint, not from the start weights. ``--view-inputs`` gives every point its
viewing ray (:class:`~bayesgrasp_core.models.convonet.ConvONetConfig`); from a checkpoint without it, the new inputs
start at zero weight (:func:`widen_occupancy_state`), so the fine-tune starts from that network's exact function.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from bayesgrasp_core.models.convonet import ConvONet, ConvONetConfig
from bayesgrasp_core.train.common import (add_data_arguments, Checkpoint, load_scenes, run_steps, save_json,
                                          RAY_FILL, RAY_ORIGINS_KEY, scene_viewpoints_S, VIEW_KEYS)
from bayesgrasp_core.train.visibility import occluded_queries_of

__all__ = ["OccTrainConfig", "train_occupancy", "occupancy_iou", "start_state", "widen_occupancy_state",
           "query_batch", "run_figures"]


@dataclass
class OccTrainConfig:
    model: ConvONetConfig = field(default_factory=ConvONetConfig)
    steps: int = 6000
    batch_size: int = 4
    queries_per_scene: int = 1024
    learning_rate: float = 1e-3
    seed: int = 0
    checkpoint_every: int = 50
    init_from: str | None = None
    """an occupancy checkpoint (occupancy.pt) or weights directory of the same architecture to start from
    (fine-tuning); None: random"""
    occluded_weight: float = 1.0
    """loss weight of the queries the scene's frame did not see, against 1 for the others (1: unweighted)"""
    decoder_only: bool = False
    """train the decoder (``dec_*`` parameters) alone; the encoder stays as init_from left it"""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.occluded_weight) and self.occluded_weight > 0):
            raise ValueError(f"occluded_weight must be finite and > 0, got {self.occluded_weight}")
        if self.decoder_only and self.init_from is None:
            raise ValueError("decoder_only needs init_from: a random encoder would be frozen")


def start_state(path: Path | str) -> dict[str, torch.Tensor]:
    """The occupancy state dict of a checkpoint file (``occupancy.pt``, weights_only) or of a weights directory
    (its ``occupancy.safetensors``)."""
    path = Path(path)
    if path.is_dir():
        from safetensors.torch import load_file

        return load_file(str(path / "occupancy.safetensors"))
    return torch.load(path, weights_only=True)["model"]


def widen_occupancy_state(state: dict[str, torch.Tensor], model: ConvONetConfig) -> dict[str, torch.Tensor]:
    """An occupancy state dict without the viewing ray's inputs, for a network ``model`` with them: ``point_in``
    gets zero weights on the new inputs. A state that fits is returned as it is; load_state_dict refuses the rest."""
    key = "point_in.weight"
    weight = state.get(key)
    missing = model.point_inputs() - (weight.shape[1] if weight is not None else model.point_inputs())
    if missing <= 0 or not model.view_inputs:
        return state
    return {**state, key: torch.cat([weight, weight.new_zeros(weight.shape[0], missing)], dim=1)}


def occupancy_iou(model: ConvONet, points: np.ndarray, queries: np.ndarray, labels: np.ndarray,
                  hidden: np.ndarray | None = None, viewpoints: np.ndarray | None = None,
                  ray_origins: np.ndarray | None = None) -> dict[str, float]:
    """IoU over all queries and over the uniform half (the first half of each scene's queries); with hidden (S, Q)
    bool (the queries the frames did not see, :mod:`bayesgrasp_core.train.visibility`), also over the hidden and the
    seen queries apart. viewpoints (S, 3): the clouds' camera centres in S (a network with view_inputs needs them);
    ray_origins (S, N, 3): each point's camera centre, for clouds pooled from several cameras."""
    preds = []
    with torch.no_grad():
        for i in range(len(points)):
            view = None if viewpoints is None else torch.from_numpy(viewpoints[i:i + 1])
            rays = None if ray_origins is None else torch.from_numpy(ray_origins[i:i + 1])
            logits = model(torch.from_numpy(points[i:i + 1]), torch.from_numpy(queries[i:i + 1]), view, rays)
            preds.append(logits[0].numpy() > 0.0)
    pred = np.stack(preds)
    half = queries.shape[1] // 2

    def iou(p: np.ndarray, g: np.ndarray) -> float:
        return float((p & g).sum() / max((p | g).sum(), 1))

    metrics = {"iou_all_queries": iou(pred, labels), "iou_uniform_queries": iou(pred[:, :half], labels[:, :half]),
               "accuracy": float((pred == labels).mean())}
    if hidden is not None:
        metrics.update({"iou_hidden_queries": iou(pred[hidden], labels[hidden]),
                        "iou_seen_queries": iou(pred[~hidden], labels[~hidden])})
    return metrics


def query_batch(data: dict[str, np.ndarray], scenes: np.ndarray, q: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    """The labelled queries q (B, Q) (indices into each scene's) of the drawn scenes (B,): points (B, Q, 3) in S and
    occupancy labels (B, Q) float32."""
    return (torch.from_numpy(np.take_along_axis(data["occ_points_S"][scenes], q[..., None], axis=1)),
            torch.from_numpy(np.take_along_axis(data["occ_labels"][scenes], q, axis=1).astype(np.float32)))


def run_figures(model: torch.nn.Module, test_scenes: int, train_scenes: int, step: int, wall_s: float) -> dict:
    """What every occupancy run's metrics record beside the test IoU: the scenes, steps, wall time and size."""
    return {"test_scenes": test_scenes, "train_scenes": train_scenes, "steps": step, "train_wall_s": wall_s,
            "params": sum(p.numel() for p in model.parameters()), "seconds_per_step": wall_s / max(step, 1)}


def train_occupancy(train_dir: Path | list[Path], test_dir: Path, out: Path, cfg: OccTrainConfig, show_progress: bool = True) -> tuple[ConvONet, dict]:
    torch.manual_seed(cfg.seed)
    keys = ["points_S", "occ_points_S", "occ_labels"] + (VIEW_KEYS if cfg.model.view_inputs else [])
    fill = RAY_FILL if cfg.model.view_inputs else None  # pooled clouds keep their own rays
    data = load_scenes(train_dir, keys, fill=fill)
    view = scene_viewpoints_S(data["T_WC"], data["T_WS"]) if cfg.model.view_inputs else None
    rays = data.get(RAY_ORIGINS_KEY)
    model = ConvONet(cfg.model)
    if cfg.init_from is not None:  # refused if shapes differ (beyond the view's inputs)
        model.load_state_dict(widen_occupancy_state(start_state(cfg.init_from), cfg.model))
    trained = [p for name, p in model.named_parameters() if name.startswith("dec_") or not cfg.decoder_only]
    for p in set(model.parameters()) - set(trained):
        p.requires_grad_(False)
    opt = torch.optim.Adam(trained, lr=cfg.learning_rate)
    n_scenes, n_queries = data["occ_labels"].shape
    dirs = [train_dir] if isinstance(train_dir, (str, Path)) else list(train_dir)
    hidden = occluded_queries_of(dirs) if cfg.occluded_weight != 1.0 else None

    def loss_fn(rng: np.random.Generator) -> torch.Tensor:
        scenes = rng.integers(0, n_scenes, cfg.batch_size)
        q = rng.integers(0, n_queries, (cfg.batch_size, cfg.queries_per_scene))
        pts = torch.from_numpy(data["points_S"][scenes])
        xq, y = query_batch(data, scenes, q)
        logits = model(pts, xq, None if view is None else torch.from_numpy(view[scenes]),
                       None if rays is None else torch.from_numpy(rays[scenes]))
        if hidden is None:
            return F.binary_cross_entropy_with_logits(logits, y)
        weight = np.where(np.take_along_axis(hidden[scenes], q, axis=1), cfg.occluded_weight, 1.0)
        weight = torch.from_numpy((weight / weight.mean()).astype(np.float32))
        return F.binary_cross_entropy_with_logits(logits, y, weight=weight)

    step, wall = run_steps("occupancy", model, opt, Checkpoint(out / "occupancy.pt", cfg), cfg.steps,
                           cfg.checkpoint_every, loss_fn, cfg.seed, show_progress)
    test = load_scenes(test_dir, keys, fill=fill)
    metrics = occupancy_iou(model, test["points_S"], test["occ_points_S"], test["occ_labels"],
                            occluded_queries_of([test_dir]),
                            scene_viewpoints_S(test["T_WC"], test["T_WS"]) if cfg.model.view_inputs else None,
                            test.get(RAY_ORIGINS_KEY))
    metrics.update(run_figures(model, len(test["points_S"]), n_scenes, step, wall))
    save_json(out / "occupancy_metrics.json", metrics)
    return model, metrics


def load_occupancy_checkpoint(path: Path) -> ConvONet:
    """A trained ConvONet from its checkpoint and the config saved beside it (weights_only load)."""
    import json

    cfg = json.loads(path.with_suffix(".config.json").read_text())
    model = ConvONet(ConvONetConfig(**cfg["model"]))
    model.load_state_dict(torch.load(path, weights_only=True)["model"])
    model.eval()
    for p in model.parameters():
        p.requires_grad_(False)
    return model


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_data_arguments(parser)
    parser.add_argument("--steps", type=int, default=OccTrainConfig.steps)
    parser.add_argument("--resolution", type=int, default=ConvONetConfig.resolution)
    parser.add_argument("--feature-dim", type=int, default=ConvONetConfig.feature_dim)
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    parser.add_argument("--learning-rate", type=float, default=OccTrainConfig.learning_rate)
    parser.add_argument("--batch-size", type=int, default=OccTrainConfig.batch_size, help="scenes per step")
    parser.add_argument("--init-from", type=Path, default=None,
                        help="start from this occupancy checkpoint or weights directory (same --resolution and "
                             "--feature-dim): fine-tuning")
    parser.add_argument("--occluded-weight", type=float, default=OccTrainConfig.occluded_weight,
                        help="loss weight of the queries the frame did not see (1: unweighted)")
    parser.add_argument("--view-inputs", action="store_true",
                        help="feed every point's viewing ray to the encoder (from an --init-from without it: zero "
                             "weights on the new inputs)")
    parser.add_argument("--decoder-only", action="store_true",
                        help="train the decoder alone (needs --init-from; the planes the ratio reads stay)")
    args = parser.parse_args(argv)
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    if args.init_from is not None and not (args.init_from.is_file() or
                                           (args.init_from / "occupancy.safetensors").is_file()):
        parser.error(f"--init-from {args.init_from}: no such checkpoint or weights directory")
    if not (args.learning_rate > 0 and args.batch_size >= 1 and args.steps >= 0):
        parser.error("--learning-rate must be > 0, --batch-size >= 1 and --steps >= 0")
    try:
        cfg = OccTrainConfig(model=ConvONetConfig(resolution=args.resolution, feature_dim=args.feature_dim,
                                                  view_inputs=args.view_inputs),
                             steps=args.steps, learning_rate=args.learning_rate, batch_size=args.batch_size,
                             init_from=None if args.init_from is None else str(args.init_from),
                             occluded_weight=args.occluded_weight, decoder_only=args.decoder_only)
    except ValueError as e:
        parser.error(str(e))
    _, m = train_occupancy(args.train, args.test, args.out, cfg)
    print(f"occupancy: test IoU {m['iou_uniform_queries']:.3f} (uniform queries), {m['iou_all_queries']:.3f} (all), "
          f"accuracy {m['accuracy']:.3f} ({m['steps']} steps, {m['train_wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
