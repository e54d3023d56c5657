r"""Sample-set comparisons: maximum mean discrepancy and Fréchet (geodesic) means on a manifold.

Also the Wilson score interval used by the benchmarks' success rates.

MMD (Gretton et al. 2012), the biased V-statistic with a Gaussian RBF kernel on ambient coordinates,

.. math::  \widehat{\mathrm{MMD}}^2_b(X, Y) = \frac{1}{n^2}\sum_{i,j} k(x_i, x_j) + \frac{1}{m^2}\sum_{i,j} k(y_i, y_j)
           - \frac{2}{nm}\sum_{i,j} k(x_i, y_j), \qquad k(a, b) = \exp\!\Big(-\frac{\lVert a - b\rVert^2}{2\sigma^2}\Big).

It is >= 0, and its expectation for two independent samples of one distribution (the "floor") is
:math:`\approx (1/n + 1/m)(1 - \mathbb{E}\,k(x, x'))`, so sampler error shows as an excess over that floor.

Fréchet mean: :math:`\mu^* = \arg\min_\mu \sum_i d(\mu, x_i)^2`, found by the fixed point
:math:`\mu \leftarrow \mathrm{Exp}_\mu(\frac{1}{n}\sum_i \mathrm{Log}_\mu(x_i))` (Karcher 1977).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from bayesgrasp_core.manifolds import Manifold

__all__ = ["median_bandwidth", "mmd_squared", "frechet_mean", "wilson_interval"]


def median_bandwidth(x: Tensor) -> float:
    """The median heuristic: the median pairwise Euclidean distance of x (n, D) (off-diagonal pairs)."""
    d = torch.cdist(x, x)
    n = x.shape[0]
    off = d[~torch.eye(n, dtype=torch.bool, device=x.device)]
    return float(off.median())


def mmd_squared(x: Tensor, y: Tensor, bandwidth: float) -> float:
    """Biased MMD^2 between samples x (n, D) and y (m, D) with a Gaussian RBF kernel of width bandwidth."""
    if bandwidth <= 0.0:
        raise ValueError(f"bandwidth must be > 0, got {bandwidth}")
    x = x.to(torch.float64)
    y = y.to(torch.float64)
    gamma = 1.0 / (2.0 * bandwidth**2)
    k_xx = torch.exp(-gamma * torch.cdist(x, x).square()).mean()
    k_yy = torch.exp(-gamma * torch.cdist(y, y).square()).mean()
    k_xy = torch.exp(-gamma * torch.cdist(x, y).square()).mean()
    return float(k_xx + k_yy - 2.0 * k_xy)


def frechet_mean(manifold: Manifold, x: Tensor, max_iters: int = 100, tol: float = 1e-10) -> Tensor:
    """The Fréchet mean (D,) of points x (n, D) on the manifold, started at the projected ambient mean."""
    mu = manifold.project_point(x.mean(dim=0))
    for _ in range(max_iters):
        step = manifold.log(mu.expand_as(x), x).mean(dim=0)
        mu = manifold.project_point(manifold.exp(mu, step))
        if float(step.square().sum()) < tol:
            break
    return mu


def wilson_interval(successes: int, trials: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95 % (z = 1.96) Wilson score interval of a binomial proportion, as fractions; (0, 1) without trials."""
    if trials == 0:
        return (0.0, 1.0)
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    lo = 0.0 if successes == 0 else max(0.0, centre - half)  # exact ends (no rounding past the estimate)
    hi = 1.0 if successes == trials else min(1.0, centre + half)
    return (lo, hi)
