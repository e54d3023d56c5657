"""Benchmark: gHMC throughput in chain-transitions per second (100 chains, L = 20 leapfrog steps).

``python -m bayesgrasp_core.benchmarks.sampler_throughput [--chains 100] [--transitions 200] [--repeats 3]``

Targets, each on its manifold, float32, on this machine's CPU threads:

* ``S1 analytic``: vMF log-likelihood on S^1 (the toy problem's exact sampler; autograd overhead dominates);
* ``S1 MLP``: the toy ratio network (3 x 64 ReLU) on S^1, as in the toy problem;
* ``S3 MLP``: the same on S^3;
* ``R3xS1 MLP``: an MLP of the same size on the 5 coordinates of a grasp h in the workspace box.

Each figure is the median over repeats of chains x transitions / wall seconds; one transition is L = 20 gradient
evaluations of the whole batch plus one Metropolis test. Writes a JSON beside the printout.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch
from torch import Tensor, nn

from bayesgrasp_core.manifolds import Manifold, Sphere, grasp_manifold
from bayesgrasp_core.samplers import GHMCConfig, geodesic_hmc


def _mlp(inputs: int) -> nn.Module:
    torch.manual_seed(0)
    net = nn.Sequential(nn.Linear(inputs, 64), nn.ReLU(), nn.Linear(64, 64), nn.ReLU(), nn.Linear(64, 64), nn.ReLU(),
                        nn.Linear(64, 1))
    for p in net.parameters():
        p.requires_grad_(False)
    return net


def _cases(chains: int) -> dict[str, tuple[Manifold, Callable[[Tensor], Tensor]]]:
    mu1 = torch.tensor([1.0, 0.0])
    s1, s3 = Sphere(1), Sphere(3)
    net_s1, net_s3, net_h = _mlp(4), _mlp(8), _mlp(5)
    x_obs1 = s1.random_uniform(chains, generator=torch.Generator().manual_seed(1))
    x_obs3 = s3.random_uniform(chains, generator=torch.Generator().manual_seed(2))
    return {
        "S1 analytic": (s1, lambda h: 20.0 * (h * mu1).sum(-1)),
        "S1 MLP": (s1, lambda h: net_s1(torch.cat([h, x_obs1], -1)).squeeze(-1)),
        "S3 MLP": (s3, lambda h: net_s3(torch.cat([h, x_obs3], -1)).squeeze(-1)),
        "R3xS1 MLP": (grasp_manifold((0.0, 0.0, 0.0), (0.3, 0.3, 0.3)), lambda h: net_h(h).squeeze(-1)),
    }


def measure(chains: int, transitions: int, repeats: int, num_steps: int = 20) -> list[dict]:
    """Run every case; return one record per case with the median throughput."""
    records = []
    cfg = GHMCConfig(step_size=0.01, num_steps=num_steps, num_transitions=transitions, burn_in=0)
    for name, (manifold, target) in _cases(chains).items():
        rates = []
        for r in range(repeats):
            g = torch.Generator().manual_seed(r)
            h0 = manifold.random_uniform(chains, generator=g)
            t0 = time.perf_counter()
            res = geodesic_hmc(manifold, h0, target, None, cfg, g)
            wall = time.perf_counter() - t0
            rates.append(chains * transitions / wall)
        records.append({
            "case": name, "chains": chains, "leapfrog_steps": num_steps, "transitions": transitions,
            "chain_transitions_per_s": statistics.median(rates), "min": min(rates), "max": max(rates),
            "acceptance_rate": float(res.acceptance_rate.mean()),
        })
    return records


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chains", type=int, default=100)
    parser.add_argument("--transitions", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path("runs/bench/sampler_throughput.json"))
    args = parser.parse_args(argv)
    records = measure(args.chains, args.transitions, args.repeats)
    print(f"gHMC throughput, {args.chains} chains, L = 20, float32, torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads (median of {args.repeats})")
    print(f"{'case':<12} {'chain-transitions/s':>20} {'min':>10} {'max':>10} {'accept':>7}")
    for r in records:
        print(f"{r['case']:<12} {r['chain_transitions_per_s']:>20.0f} {r['min']:>10.0f} {r['max']:>10.0f} "
              f"{r['acceptance_rate']:>7.3f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"torch": torch.__version__, "threads": torch.get_num_threads(),
                                    "results": records}, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
