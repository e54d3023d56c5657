"""Fine-tune the occupancy network by the grasp outcomes as well as by occupancy (beyond the paper); write its
checkpoint for :mod:`bayesgrasp_core.train.ratio`.

``python -m bayesgrasp_core.train.joint --init-from WEIGHTS --train data/round8 ... --test data/test --out runs/joint``

The paper trains the Convolutional Occupancy Network on occupancy alone and the ratio estimators over its frozen
planes. Here the planes also learn what the grasp outcomes need: one network and K ratio heads (started from the
weights directory's network and first K members) are trained together on

    L = BCE(o(x_q, P), y_q)  +  lambda * (1/K) sum_k L_NRE(r_k(S | h, P))

where the first term is :mod:`bayesgrasp_core.train.occupancy`'s loss on the batch's labelled queries (Eq. 3's
prior p(o = 1 | x, P) keeps its meaning) and the second is the neural ratio estimation loss of
:func:`~bayesgrasp_core.models.ratio.nre_loss_within_scene` on the same scenes' trials, its gradient flowing through
psi(P, x) and the crops into the encoder. Each step draws ``scenes_per_batch`` scenes (``directory_shares`` as in
``train.ratio``) and encodes their clouds once for both terms. The heads are scaffolding: the members shipped over
the new planes are then fine-tuned by ``train.ratio --occupancy OUT/occupancy.pt`` (frozen planes, as always), so the
posterior's parts and their loading do not change. Checkpoints every ``checkpoint_every`` steps; re-running resumes.
Writes ``occupancy.pt``, ``occupancy.config.json`` and ``occupancy_metrics.json`` in the format of
``train.occupancy`` (so ``train.ratio --occupancy`` and ``train.export`` read them; the metrics add the heads' test
AUC) and the two loss terms' curves as PNG.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from bayesgrasp_core.models.convonet import ConvONet
from bayesgrasp_core.models.ratio import RatioNet, nre_loss_within_scene
from bayesgrasp_core.train.common import (add_data_arguments, Checkpoint, load_scenes, run_steps, save_json,
                                          scene_probabilities, scene_viewpoints_S, SOURCE_KEY, VIEW_KEYS)
from bayesgrasp_core.train.occupancy import occupancy_iou, query_batch, run_figures

__all__ = ["JointTrainConfig", "JointModel", "train_joint", "main"]


@dataclass
class JointTrainConfig:
    init_from: str
    """weights directory whose occupancy network and first ``heads`` members start the training"""
    heads: int = 6
    steps: int = 2000
    scenes_per_batch: int = 8
    queries_per_scene: int = 1024
    learning_rate: float = 1e-4
    """of the occupancy network (encoder and decoder)"""
    head_learning_rate: float = 3e-4
    ratio_weight: float = 1.0
    """lambda: the NRE term's weight against the occupancy BCE"""
    directory_shares: tuple[float, ...] | None = None
    seed: int = 0
    checkpoint_every: int = 50

    def __post_init__(self) -> None:
        if self.heads < 1 or self.steps < 0 or self.scenes_per_batch < 1 or self.queries_per_scene < 1:
            raise ValueError("heads, scenes_per_batch and queries_per_scene must be >= 1 and steps >= 0")
        if not (self.learning_rate > 0 and self.head_learning_rate > 0 and self.ratio_weight >= 0):
            raise ValueError("learning rates must be > 0 and ratio_weight >= 0")


class JointModel(nn.Module):
    """The occupancy network and the ratio heads trained with it (one module, so one checkpoint)."""

    def __init__(self, occupancy: ConvONet, heads: list[RatioNet]) -> None:
        super().__init__()
        self.occupancy = occupancy
        self.heads = nn.ModuleList(heads)
        for head in heads:
            head.bind_occupancy(occupancy)

    def losses(self, points_S: torch.Tensor, viewpoint_S: torch.Tensor | None, queries_S: torch.Tensor,
               labels: torch.Tensor, grasp_h: torch.Tensor, success: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(occupancy BCE, mean NRE loss of the heads) for clouds (B, N, 3), queries (B, Q, 3) with labels (B, Q) and
        trials grasp_h (B, M, 5) with outcomes success (B, M); one encoding serves both."""
        planes = self.occupancy.encode(points_S, viewpoint_S)
        bce = F.binary_cross_entropy_with_logits(self.occupancy.decode(planes, queries_S), labels)
        psi = self.occupancy.point_features(planes, grasp_h[..., :3])
        nre = torch.stack([nre_loss_within_scene(head(planes, psi, grasp_h), success) for head in self.heads]).mean()
        return bce, nre


def _start(cfg: JointTrainConfig) -> JointModel:
    """Trainable copies of the start weights' occupancy network and first ``cfg.heads`` members."""
    from bayesgrasp_core.posterior import GraspModels

    start = GraspModels.load(cfg.init_from)
    if cfg.heads > len(start.ratio.members):
        raise ValueError(f"{cfg.init_from} has {len(start.ratio.members)} members; {cfg.heads} heads asked")
    occupancy = ConvONet(start.occupancy.config)
    occupancy.load_state_dict(start.occupancy.state_dict())
    heads = []
    for member in start.ratio.members[:cfg.heads]:
        head = RatioNet(member.config)
        head.load_state_dict(member.state_dict())
        heads.append(head)
    model = JointModel(occupancy, heads)
    for p in model.parameters():
        p.requires_grad_(True)
    return model


def _batch(data: dict[str, np.ndarray], view: np.ndarray | None, scenes: np.ndarray, q: np.ndarray) -> list:
    """The tensors of :meth:`JointModel.losses` for the drawn scenes (B,) and query indices (B, Q)."""
    return [torch.from_numpy(data["points_S"][scenes]), None if view is None else torch.from_numpy(view[scenes]),
            *query_batch(data, scenes, q),
            torch.from_numpy(data["grasp_h"][scenes]), torch.from_numpy(data["grasp_success"][scenes])]


def _keys(model: JointModel) -> list[str]:
    view = model.occupancy.config.view_inputs or any(h.config.view_inputs for h in model.heads)
    return ["points_S", "occ_points_S", "occ_labels", "grasp_h", "grasp_success"] + (VIEW_KEYS if view else [])


def _viewpoints(data: dict[str, np.ndarray]) -> np.ndarray | None:
    return scene_viewpoints_S(data["T_WC"], data["T_WS"]) if "T_WC" in data else None


def evaluate_joint(model: JointModel, test: dict[str, np.ndarray], test_dir: Path) -> dict:
    """Test IoU (all, uniform, hidden and seen queries) and each head's AUC of log r(S = 1 | h, P) over the test
    trials (``train.ratio``'s evaluation of members over frozen planes)."""
    from bayesgrasp_core.train.ratio import encode_scenes, evaluate_ratios
    from bayesgrasp_core.train.visibility import occluded_queries_of

    metrics = occupancy_iou(model.occupancy, test["points_S"], test["occ_points_S"], test["occ_labels"],
                            occluded_queries_of([test_dir]), viewpoints=_viewpoints(test))
    planes = encode_scenes(model.occupancy, test["points_S"], T_WC=test.get("T_WC"), T_WS=test.get("T_WS"))
    base_rate = (float(test["grasp_success"].sum()) + 1.0) / (test["grasp_success"].size + 2.0)  # AUC ignores it
    heads = evaluate_ratios(model.occupancy, list(model.heads), planes, test["grasp_h"], test["grasp_success"],
                            base_rate)
    metrics["head_auc"] = [row["auc"] for row in heads["members"]]
    return metrics


def train_joint(train_dirs: list[Path], test_dir: Path, out: Path, cfg: JointTrainConfig,
                show_progress: bool = True) -> tuple[JointModel, dict]:
    torch.manual_seed(cfg.seed)
    model = _start(cfg)
    data = load_scenes(train_dirs, _keys(model))
    view = _viewpoints(data)
    probability = scene_probabilities(data[SOURCE_KEY], cfg.directory_shares)
    n_scenes, n_queries = data["occ_labels"].shape
    opt = torch.optim.Adam([{"params": model.occupancy.parameters(), "lr": cfg.learning_rate},
                            {"params": model.heads.parameters(), "lr": cfg.head_learning_rate}])
    curve: list[tuple[float, float]] = []

    def loss_fn(rng: np.random.Generator) -> torch.Tensor:
        scenes = rng.choice(n_scenes, cfg.scenes_per_batch, p=probability)
        q = rng.integers(0, n_queries, (cfg.scenes_per_batch, cfg.queries_per_scene))
        bce, nre = model.losses(*_batch(data, view, scenes, q))
        curve.append((bce.item(), nre.item()))
        return bce + cfg.ratio_weight * nre

    step, wall = run_steps("joint", model, opt, Checkpoint(out / "joint.pt", cfg), cfg.steps, cfg.checkpoint_every,
                           loss_fn, cfg.seed, show_progress)
    model.eval()
    _save_occupancy(model.occupancy, out, cfg)
    test = load_scenes(test_dir, _keys(model))
    metrics = evaluate_joint(model, test, test_dir)
    metrics.update(run_figures(model.occupancy, len(test["points_S"]), n_scenes, step, wall))
    save_json(out / "occupancy_metrics.json", metrics)
    if curve:
        _plot_curve(curve, out / "joint_losses.png")
    return model, metrics


def _save_occupancy(occupancy: ConvONet, out: Path, cfg: JointTrainConfig) -> None:
    """occupancy.pt + occupancy.config.json in the format of train.occupancy's checkpoint (its loader reads them; the
    model card reads the batch and the start), the joint configuration beside."""
    tmp = out / "occupancy.tmp"
    torch.save({"model": occupancy.state_dict()}, tmp)
    tmp.replace(out / "occupancy.pt")
    config = {"model": asdict(occupancy.config), "init_from": cfg.init_from, "batch_size": cfg.scenes_per_batch,
              "queries_per_scene": cfg.queries_per_scene, "learning_rate": cfg.learning_rate, "steps": cfg.steps,
              "joint": asdict(cfg)}
    (out / "occupancy.config.json").write_text(json.dumps(config, indent=2))


def _plot_curve(curve: list[tuple[float, float]], path: Path, window: int = 50) -> None:
    """The two loss terms of the steps this process ran, as running means over ``window`` steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    values = np.asarray(curve)
    kernel = np.ones(min(window, len(values))) / min(window, len(values))
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for col, name in enumerate(["occupancy BCE", "NRE (mean of heads)"]):
        ax.plot(np.convolve(values[:, col], kernel, mode="valid"), label=name)
    ax.set_xlabel("step (this run)")
    ax.set_ylabel("loss")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_data_arguments(parser)
    parser.add_argument("--init-from", type=Path, required=True,
                        help="weights directory: its occupancy network and members start the training")
    parser.add_argument("--heads", type=int, default=JointTrainConfig.heads)
    parser.add_argument("--steps", type=int, default=JointTrainConfig.steps)
    parser.add_argument("--scenes-per-batch", type=int, default=JointTrainConfig.scenes_per_batch)
    parser.add_argument("--learning-rate", type=float, default=JointTrainConfig.learning_rate)
    parser.add_argument("--head-learning-rate", type=float, default=JointTrainConfig.head_learning_rate)
    parser.add_argument("--ratio-weight", type=float, default=JointTrainConfig.ratio_weight)
    parser.add_argument("--train-shares", type=float, nargs="+", default=None,
                        help="share of the drawn scenes per --train directory, in its order")
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    args = parser.parse_args(argv)
    if not (args.init_from / "configs.json").is_file():
        parser.error(f"--init-from {args.init_from}: not a weights directory (no configs.json)")
    if args.train_shares is not None and len(args.train_shares) != len(args.train):
        parser.error(f"--train-shares: {len(args.train_shares)} shares for {len(args.train)} --train directories")
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    try:
        cfg = JointTrainConfig(init_from=str(args.init_from), heads=args.heads, steps=args.steps,
                               scenes_per_batch=args.scenes_per_batch, learning_rate=args.learning_rate,
                               head_learning_rate=args.head_learning_rate, ratio_weight=args.ratio_weight,
                               directory_shares=None if args.train_shares is None else tuple(args.train_shares))
        _, m = train_joint(args.train, args.test, args.out, cfg)
    except ValueError as err:
        parser.error(str(err))
    print(f"joint: test IoU {m['iou_uniform_queries']:.3f} (uniform queries); heads' test AUC "
          + ", ".join(f"{a:.3f}" for a in m["head_auc"]) + f" ({m['steps']} steps, {m['train_wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
