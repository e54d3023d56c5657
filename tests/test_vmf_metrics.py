"""Exact vMF sampling (Wood) and the sample-set metrics used by the toy problem."""

from __future__ import annotations

import math

import pytest
import torch
from scipy.special import ive

from bayesgrasp_core.manifolds import Sphere
from bayesgrasp_core.metrics import frechet_mean, median_bandwidth, mmd_squared
from bayesgrasp_core.vmf import sample_vmf, vmf_log_density, vmf_log_normalizer


@pytest.mark.parametrize("p", [2, 3, 4])
@pytest.mark.parametrize("kappa", [0.5, 20.0, 200.0])
def test_wood_sampler_matches_the_mean_resultant_length(p: int, kappa: float) -> None:
    mu = Sphere(p - 1).project_point(torch.arange(1.0, p + 1.0, dtype=torch.float64))
    x = sample_vmf(mu, kappa, 100_000, generator=torch.Generator().manual_seed(p))
    assert x.shape == (100_000, p)
    torch.testing.assert_close(x.norm(dim=-1), torch.ones(100_000, dtype=torch.float64))
    expected = float(ive(p / 2, kappa) / ive(p / 2 - 1, kappa))
    torch.testing.assert_close(x.mean(0), expected * mu, atol=0.006, rtol=0)


def test_batched_means_and_normaliser() -> None:
    mus = Sphere(1).random_uniform(4, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    x = sample_vmf(mus, 20.0, 5000, generator=torch.Generator().manual_seed(1))
    assert x.shape == (4, 5000, 2)
    assert float((x.mean(1) * mus).sum(-1).min()) > 0.95
    # the density integrates to one on S^1
    theta = torch.linspace(-math.pi, math.pi, 20001, dtype=torch.float64)
    pts = torch.stack([torch.cos(theta), torch.sin(theta)], -1)
    dens = torch.exp(vmf_log_density(pts, mus[0], 20.0))
    assert float(torch.trapezoid(dens, theta)) == pytest.approx(1.0, abs=1e-6)
    assert vmf_log_normalizer(20.0, 2) == pytest.approx(-math.log(2 * math.pi * float(ive(0, 20.0))) - 20.0)
    with pytest.raises(ValueError):
        sample_vmf(mus[0], 0.0, 3)


def test_mmd_floor_and_sensitivity() -> None:
    g = torch.Generator().manual_seed(5)
    mu = torch.tensor([1.0, 0.0], dtype=torch.float64)
    a = sample_vmf(mu, 20.0, 1000, generator=g)
    b = sample_vmf(mu, 20.0, 1000, generator=g)
    shifted = sample_vmf(Sphere(1).project_point(torch.tensor([1.0, 0.2], dtype=torch.float64)), 20.0, 1000, generator=g)
    bw = median_bandwidth(a)
    floor = mmd_squared(a, b, bw)
    assert 0.0 <= floor < 5e-3
    assert mmd_squared(a, a, bw) == pytest.approx(0.0, abs=1e-12)
    assert mmd_squared(a, shifted, bw) > 5 * floor


def test_frechet_mean_on_the_sphere() -> None:
    s = Sphere(3)
    mu = s.project_point(torch.tensor([1.0, -2.0, 0.5, 1.0], dtype=torch.float64))
    x = sample_vmf(mu, 50.0, 20_000, generator=torch.Generator().manual_seed(6))
    assert float(s.dist(frechet_mean(s, x), mu)) < 0.01
