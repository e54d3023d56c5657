r"""The toy problem end to end: train the ratio, sample with gHMC, compare with exact posteriors (Appendix B).

``python -m bayesgrasp_core.toy.run [--out runs/toy] [--quick]``

For each sphere S^d (d = 1, 3) and each of 10 observations :math:`q_x`, four sample sets of equal size are
compared with exact draws A from the posterior vMF(q_x, kappa) (Wood's algorithm):

* gHMC with the learned ratio (Algorithm 1, 100 chains, 2000 transitions, burn-in 1000, eps = 0.01, L = 20,
  chains thinned to 1000 samples);
* gHMC with the exact log-likelihood :math:`\kappa q_x^\top q_\theta` (the sampler alone);
* a second independent exact set B: the floor.

Metrics, mean ± std over observations: biased MMD^2 with a Gaussian RBF kernel on ambient coordinates, bandwidth by
the median heuristic on A (see :mod:`bayesgrasp_core.metrics`); the geodesic distance between the Fréchet means of
the two sets. Writes ``toy_results.json``, ``toy_table.md`` and ``toy_posterior_S1.png`` to the output directory,
and prints the table. Trained ratios are checkpointed there, so a re-run resumes or only samples.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch
from torch import Tensor

from bayesgrasp_core.manifolds import Sphere
from bayesgrasp_core.metrics import frechet_mean, median_bandwidth, mmd_squared
from bayesgrasp_core.samplers import GHMCConfig, geodesic_hmc
from bayesgrasp_core.toy.problem import NREConfig, RatioMLP, train_ratio
from bayesgrasp_core.vmf import sample_vmf, vmf_log_density

__all__ = ["ToyConfig", "run_toy", "main"]

PAPER_MMD = {1: "0.0028 ± 5.84e-6", 3: "0.01 ± 3e-5"}
"""The seed paper's reported MMD (Appendix B), "an identity kernel between the two geodesic means"."""


@dataclass
class ToyConfig:
    """The whole toy experiment (defaults: the paper's Appendix B)."""

    sphere_dims: tuple[int, ...] = (1, 3)
    """Spheres S^d to run."""
    nre: NREConfig = field(default_factory=NREConfig)
    """Ratio training (its sphere_dim is set per sphere)."""
    sampler: GHMCConfig = field(default_factory=GHMCConfig)
    """gHMC settings (thin is derived from samples_per_observation)."""
    num_observations: int = 10
    """Observations q_x, each with its own posterior."""
    chains_per_observation: int = 100
    """gHMC chains per observation (all observations' chains run as one batch)."""
    samples_per_observation: int = 1000
    """Samples compared per observation on each side (chains thinned to this)."""
    seed: int = 1
    """Seed of observations, chains and exact draws (the ratio has its own in nre.seed)."""

    def thin(self) -> int:
        """Thinning that leaves at least samples_per_observation post-burn-in states per observation."""
        kept = self.sampler.num_transitions - self.sampler.burn_in
        return max(1, (kept * self.chains_per_observation) // self.samples_per_observation)


def _quick_config() -> ToyConfig:
    """A reduced run for tests and CI (minutes -> seconds); never the reported configuration."""
    return ToyConfig(
        nre=NREConfig(num_pairs=40_000, batch_size=2000, epochs=3),
        sampler=GHMCConfig(num_transitions=300, burn_in=100),
        num_observations=3,
        chains_per_observation=20,
        samples_per_observation=200,
    )


def _ghmc_samples(
    log_ratio_fn: "torch.nn.Module | None",
    x_obs: Tensor,
    kappa: float,
    sphere: Sphere,
    cfg: ToyConfig,
    generator: torch.Generator,
) -> tuple[Tensor, Tensor, float]:
    """gHMC draws (O, N, p) for every observation x_obs (O, p), their acceptance (O,), wall seconds.

    log_ratio_fn None means the exact log-likelihood kappa x^T theta.
    """
    num_obs, p = x_obs.shape
    chains = cfg.chains_per_observation
    x_rep = x_obs.repeat_interleave(chains, dim=0)  # (O * C, p): chain c of obs o is row o * C + c

    def log_ratio(theta: Tensor) -> Tensor:
        if log_ratio_fn is None:
            return kappa * (theta * x_rep).sum(dim=-1)
        return log_ratio_fn(theta, x_rep)

    sampler_cfg = GHMCConfig(**{**asdict(cfg.sampler), "thin": cfg.thin()})
    h0 = sphere.random_uniform(num_obs * chains, generator=generator, dtype=torch.float32)
    t0 = time.perf_counter()
    result = geodesic_hmc(sphere, h0, log_ratio, None, sampler_cfg, generator)
    wall = time.perf_counter() - t0
    # samples (S, O*C, p) -> (O, S*C, p), then the first N of each observation
    per_obs = result.samples.reshape(result.samples.shape[0], num_obs, chains, p).permute(1, 0, 2, 3)
    per_obs = per_obs.reshape(num_obs, -1, p)[:, : cfg.samples_per_observation]
    acceptance = result.acceptance_rate.reshape(num_obs, chains).mean(dim=1)
    return per_obs, acceptance, wall


def _mean_std(values: list[float]) -> dict[str, float]:
    return {"mean": statistics.fmean(values), "std": statistics.pstdev(values) if len(values) > 1 else 0.0}


def run_sphere(d: int, cfg: ToyConfig, out_dir: Path, show_progress: bool) -> dict:
    """Train, sample and compare on S^d; returns the JSON-ready record of that sphere."""
    sphere = Sphere(d)
    nre_cfg = NREConfig(**{**asdict(cfg.nre), "sphere_dim": d})
    model, train_summary = train_ratio(nre_cfg, out_dir / f"ratio_S{d}.pt", show_progress=show_progress)
    generator = torch.Generator().manual_seed(cfg.seed * 1000 + d)
    kappa = nre_cfg.kappa
    # Observations from the forward model: theta* uniform, q_x ~ vMF(theta*, kappa).
    theta_true = sphere.random_uniform(cfg.num_observations, generator=generator, dtype=torch.float64)
    x_obs = sample_vmf(theta_true, kappa, 1, generator=generator)[:, 0].float()

    learned, acc_learned, wall_learned = _ghmc_samples(model, x_obs, kappa, sphere, cfg, generator)
    exact_lik, acc_exact, wall_exact = _ghmc_samples(None, x_obs, kappa, sphere, cfg, generator)
    n = cfg.samples_per_observation
    ref_a = sample_vmf(x_obs.double(), kappa, n, generator=generator).float()
    ref_b = sample_vmf(x_obs.double(), kappa, n, generator=generator).float()

    rows: dict[str, dict[str, list[float]]] = {
        name: {"mmd2": [], "frechet_dist": []} for name in ("ghmc_learned_ratio", "ghmc_exact_likelihood", "exact_floor")
    }
    bandwidths: list[float] = []
    for o in range(cfg.num_observations):
        bw = median_bandwidth(ref_a[o])
        bandwidths.append(bw)
        mean_a = frechet_mean(sphere, ref_a[o].double())
        for name, samples in (("ghmc_learned_ratio", learned[o]), ("ghmc_exact_likelihood", exact_lik[o]),
                              ("exact_floor", ref_b[o])):
            rows[name]["mmd2"].append(mmd_squared(samples, ref_a[o], bw))
            rows[name]["frechet_dist"].append(float(sphere.dist(frechet_mean(sphere, samples.double()), mean_a)))

    # Accuracy of the learned log ratio where the posterior lives, up to its constant: std of the error.
    with torch.no_grad():
        err = model(ref_a, x_obs[:, None, :]) - (vmf_log_density(ref_a, x_obs[:, None, :], kappa)
                                                 + sphere.log_volume())
    return {
        "sphere": f"S^{d}",
        "kappa": kappa,
        "samples_per_side": n,
        "kernel": "Gaussian RBF on ambient coordinates, bandwidth = median pairwise distance of the exact set A",
        "bandwidth_mean": statistics.fmean(bandwidths),
        "metrics": {name: {k: _mean_std(v) for k, v in vals.items()} for name, vals in rows.items()},
        "per_observation": rows,
        "acceptance_rate": {"ghmc_learned_ratio": float(acc_learned.mean()), "ghmc_exact_likelihood": float(acc_exact.mean())},
        "sampling_wall_s": {"ghmc_learned_ratio": wall_learned, "ghmc_exact_likelihood": wall_exact},
        "log_ratio_error_on_posterior": {"mean": float(err.mean()), "std_within_observation": float(err.std(dim=1).mean())},
        "ratio_training": train_summary,
        "paper_mmd": PAPER_MMD.get(d),
        "_samples": {"x_obs": x_obs, "learned": learned, "exact_lik": exact_lik},
    }


def format_table(records: list[dict]) -> str:
    """The markdown table of the toy results (MMD^2 and Fréchet-mean distance, mean ± std)."""
    header = ("| sphere | set compared with exact draws | MMD² (RBF, median bw) | Fréchet-mean dist. (rad) | "
              "paper's MMD |\n|---|---|---|---|---|")
    labels = {"ghmc_learned_ratio": "gHMC, learned ratio", "ghmc_exact_likelihood": "gHMC, exact likelihood",
              "exact_floor": "independent exact (floor)"}
    lines = [header]
    for rec in records:
        for key, label in labels.items():
            m = rec["metrics"][key]
            paper = rec["paper_mmd"] if key == "ghmc_learned_ratio" else ""
            lines.append(
                f"| {rec['sphere']} | {label} | {m['mmd2']['mean']:.2e} ± {m['mmd2']['std']:.1e} | "
                f"{m['frechet_dist']['mean']:.2e} ± {m['frechet_dist']['std']:.1e} | {paper} |"
            )
    return "\n".join(lines)


def plot_s1(record: dict, path: Path, kappa: float) -> None:
    """Histogram of gHMC (learned ratio) angles against the exact posterior density, one panel per observation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    samples = record["_samples"]
    x_obs, learned = samples["x_obs"], samples["learned"]
    num = x_obs.shape[0]
    cols = min(5, num)
    rows = math.ceil(num / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.6 * rows), squeeze=False)
    grid = torch.linspace(-math.pi, math.pi, 721, dtype=torch.float64)
    log_c = -math.log(2 * math.pi) - math.log(float(torch.special.i0e(torch.tensor(kappa, dtype=torch.float64)))) - kappa
    for o in range(num):
        ax = axes[o // cols][o % cols]
        mu = math.atan2(float(x_obs[o, 1]), float(x_obs[o, 0]))
        angles = torch.atan2(learned[o, :, 1], learned[o, :, 0])
        ax.hist(angles.numpy(), bins=72, range=(-math.pi, math.pi), density=True, color="tab:blue", alpha=0.7,
                label="gHMC + learned ratio")
        density = torch.exp(kappa * torch.cos(grid - mu) + log_c)
        ax.plot(grid.numpy(), density.numpy(), color="0.4", lw=1.5, label="exact posterior")
        ax.set_xlim(-math.pi, math.pi)
        ax.set_title(f"obs {o}: q_x at {math.degrees(mu):.0f}°", fontsize=9)
        ax.set_xlabel("θ (rad)", fontsize=8)
    for o in range(num, rows * cols):
        axes[o // cols][o % cols].axis("off")
    axes[0][0].legend(fontsize=7, loc="upper left")
    fig.suptitle(f"Posterior on S¹ (κ = {kappa:g}): gHMC with the NRE ratio (blue) vs exact vMF (grey)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_toy(cfg: ToyConfig, out_dir: Path, show_progress: bool = True) -> list[dict]:
    """Run every sphere, write JSON, markdown and the S^1 figure; return the records (without raw samples)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    records = []
    for d in cfg.sphere_dims:
        rec = run_sphere(d, cfg, out_dir, show_progress)
        if d == 1:
            plot_s1(rec, out_dir / "toy_posterior_S1.png", cfg.nre.kappa)
        rec.pop("_samples")
        records.append(rec)
    table = format_table(records)
    (out_dir / "toy_table.md").write_text(table + "\n")
    (out_dir / "toy_results.json").write_text(json.dumps({"config": asdict(cfg), "results": records}, indent=2))
    return records


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description="The seed paper's toy problem: NRE + gHMC on S^1 and S^3.")
    parser.add_argument("--out", type=Path, default=Path("runs/toy"), help="output directory (checkpoints, results)")
    parser.add_argument("--quick", action="store_true", help="a reduced run (seconds) for smoke tests, not the reported one")
    parser.add_argument("--no-progress", action="store_true", help="hide progress bars")
    args = parser.parse_args(argv)
    cfg = _quick_config() if args.quick else ToyConfig()
    torch.set_num_threads(max(1, torch.get_num_threads()))
    t0 = time.perf_counter()
    records = run_toy(cfg, args.out, show_progress=not args.no_progress)
    print(format_table(records))
    for rec in records:
        acc = rec["acceptance_rate"]
        print(f"{rec['sphere']}: acceptance learned {acc['ghmc_learned_ratio']:.3f}, exact {acc['ghmc_exact_likelihood']:.3f}; "
              f"sampling {rec['sampling_wall_s']['ghmc_learned_ratio']:.1f} s / {rec['sampling_wall_s']['ghmc_exact_likelihood']:.1f} s; "
              f"ratio training {rec['ratio_training']['train_wall_s']:.0f} s")
    print(f"wrote {args.out}/toy_results.json, toy_table.md, toy_posterior_S1.png in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
