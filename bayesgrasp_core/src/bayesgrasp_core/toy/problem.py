r"""The seed paper's toy problem (Appendix B, "Sampling the orientation"): NRE + gHMC on S^d.

Forward model: :math:`q_\theta \sim \mathrm{Uniform}(\mathbb{S}^d)`, :math:`\nu = q_\theta`, :math:`\kappa = 20`,
:math:`q_x \sim \mathrm{vMF}(\nu, \kappa)`. The exact posterior is
:math:`p(q_\theta \mid q_x) \propto \exp(\kappa\, q_x^\top q_\theta)`, i.e. :math:`\mathrm{vMF}(q_x, \kappa)`.

The likelihood-to-evidence ratio :math:`r(q_x \mid q_\theta) = p(q_x \mid q_\theta) / p(q_x)` is learned by neural
ratio estimation (Hermans, Begy & Louppe 2020): a classifier :math:`d_\phi(q_\theta, q_x) = \sigma(f_\phi)` separates
joint pairs (label 1) from marginal pairs (label 0, :math:`q_x` taken from another pair of the batch), with the
binary cross-entropy

.. math::  \mathcal{L} = -\mathbb{E}_{p(\theta, x)}[\log d_\phi] - \mathbb{E}_{p(\theta)p(x)}[\log(1 - d_\phi)],

whose optimum is :math:`f_\phi = \log r`. The network is the paper's: 3 hidden layers of 64 ReLU units and a linear
output, on the concatenated ambient coordinates :math:`(q_\theta, q_x) \in \mathbb{R}^{2(d+1)}`.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from torch import Tensor, nn
from tqdm.auto import tqdm

from bayesgrasp_core.manifolds import Sphere
from bayesgrasp_core.vmf import sample_vmf

__all__ = ["RatioMLP", "NREConfig", "simulate_pairs", "nre_loss", "train_ratio", "load_ratio"]


class RatioMLP(nn.Module):
    """log r(x | theta) as an MLP on (theta, x) in R^(2p): hidden layers of ReLU units, linear output.

    Args:
        point_dim: p = d + 1, the ambient dimension of S^d.
        hidden: units per hidden layer.
        layers: number of hidden layers.
    """

    def __init__(self, point_dim: int, hidden: int = 64, layers: int = 3) -> None:
        super().__init__()
        modules: list[nn.Module] = []
        width = 2 * point_dim
        for _ in range(layers):
            modules += [nn.Linear(width, hidden), nn.ReLU()]
            width = hidden
        modules.append(nn.Linear(width, 1))
        self.net = nn.Sequential(*modules)
        self.point_dim = point_dim

    def forward(self, theta: Tensor, x: Tensor) -> Tensor:
        """log r for theta (*, p) and x (*, p) (broadcast); shape (*,)."""
        theta, x = torch.broadcast_tensors(theta, x)
        return self.net(torch.cat([theta, x], dim=-1)).squeeze(-1)


@dataclass
class NREConfig:
    """Training of the toy ratio (defaults: the paper's Appendix B)."""

    sphere_dim: int = 1
    """d of S^d."""
    kappa: float = 20.0
    """vMF concentration of the forward model."""
    num_pairs: int = 1_000_000
    """Simulated (theta, x) pairs."""
    batch_size: int = 8000
    """Joint pairs per batch (as many marginal pairs again)."""
    epochs: int = 50
    """Passes over the pairs."""
    learning_rate: float = 1e-3
    """Adam's initial rate; cosine-annealed to final_learning_rate over all steps."""
    final_learning_rate: float = 1e-5
    """Learning rate at the last step."""
    hidden: int = 64
    """Units per hidden layer."""
    layers: int = 3
    """Hidden layers."""
    seed: int = 0
    """Seed of the simulations, the initialisation and the batch order."""


def simulate_pairs(num: int, sphere_dim: int, kappa: float, generator: torch.Generator) -> tuple[Tensor, Tensor]:
    """num joint pairs theta ~ U(S^d), x ~ vMF(theta, kappa); each of shape (num, d + 1), float32."""
    theta = Sphere(sphere_dim).random_uniform(num, generator=generator, dtype=torch.float64)
    x = sample_vmf(theta, kappa, 1, generator=generator)[:, 0]
    return theta.float(), x.float()


def nre_loss(model: RatioMLP, theta: Tensor, x: Tensor) -> Tensor:
    """NRE binary cross-entropy; marginal pairs pair theta_i with x_(i-1) (the batch rolled by one)."""
    logit_joint = model(theta, x)
    logit_marginal = model(theta, torch.roll(x, shifts=1, dims=0))
    # -log sigmoid(f) = softplus(-f); -log(1 - sigmoid(f)) = softplus(f)
    return nn.functional.softplus(-logit_joint).mean() + nn.functional.softplus(logit_marginal).mean()


def train_ratio(config: NREConfig, checkpoint: Path, show_progress: bool = True) -> tuple[RatioMLP, dict[str, float]]:
    """Train (or resume, or just load) the toy ratio; checkpoint after every epoch.

    The checkpoint holds model, optimiser and scheduler state dicts and the epoch; the config is saved beside it
    as JSON. Re-running with the same config continues where it stopped; a finished run only loads.

    Returns:
        The model (eval mode) and a summary: final loss, wall seconds, steps.
    """
    checkpoint.parent.mkdir(parents=True, exist_ok=True)
    config_path = checkpoint.with_suffix(".json")
    generator = torch.Generator().manual_seed(config.seed)
    torch.manual_seed(config.seed)
    model = RatioMLP(config.sphere_dim + 1, config.hidden, config.layers)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
    steps_per_epoch = max(1, config.num_pairs // config.batch_size)
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(
        optimizer, T_max=steps_per_epoch * config.epochs, eta_min=config.final_learning_rate
    )
    start_epoch, wall, last_loss = 0, 0.0, float("nan")
    if checkpoint.exists():
        saved_config = json.loads(config_path.read_text()) if config_path.exists() else None
        if saved_config != asdict(config):
            raise ValueError(f"{checkpoint} was trained with another config ({config_path}); use another output dir")
        state = torch.load(checkpoint, weights_only=True)
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        start_epoch, wall, last_loss = int(state["epoch"]), float(state["wall_s"]), float(state["loss"])
    else:
        config_path.write_text(json.dumps(asdict(config), indent=2))

    if start_epoch < config.epochs:
        theta, x = simulate_pairs(config.num_pairs, config.sphere_dim, config.kappa, generator)
        bar = tqdm(range(start_epoch, config.epochs), desc=f"NRE S^{config.sphere_dim}", disable=not show_progress,
                   initial=start_epoch, total=config.epochs, unit="epoch")
        for epoch in bar:
            t0 = time.perf_counter()
            order = torch.randperm(config.num_pairs, generator=torch.Generator().manual_seed(config.seed + 1 + epoch))
            total = 0.0
            model.train()
            for step in range(steps_per_epoch):
                idx = order[step * config.batch_size : (step + 1) * config.batch_size]
                loss = nre_loss(model, theta[idx], x[idx])
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
                scheduler.step()
                total += loss.item()
            last_loss = total / steps_per_epoch
            wall += time.perf_counter() - t0
            bar.set_postfix(loss=f"{last_loss:.4f}")
            torch.save(
                {"model": model.state_dict(), "optimizer": optimizer.state_dict(),
                 "scheduler": scheduler.state_dict(), "epoch": epoch + 1, "wall_s": wall, "loss": last_loss},
                checkpoint,
            )
    model.eval()
    for p in model.parameters():
        p.requires_grad_(False)
    return model, {"final_loss": last_loss, "train_wall_s": wall, "steps": steps_per_epoch * config.epochs}


def load_ratio(checkpoint: Path) -> RatioMLP:
    """Load a trained toy ratio from a checkpoint and its JSON config (weights_only, no pickle)."""
    config = NREConfig(**json.loads(checkpoint.with_suffix(".json").read_text()))
    model = RatioMLP(config.sphere_dim + 1, config.hidden, config.layers)
    model.load_state_dict(torch.load(checkpoint, weights_only=True)["model"])
    return model.eval()
