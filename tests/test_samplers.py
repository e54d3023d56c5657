"""gHMC (Algorithm 1) and box HMC recover known targets; the integrator and the acceptance rule are checked.

Tolerances are a few Monte Carlo standard errors of the seeded runs, so a wrong sign anywhere (kick, flow,
Metropolis test, prior term) fails: each such mutation was tried by hand and fails these tests.
"""

from __future__ import annotations

import math

import pytest
import torch
from scipy.special import ive
from scipy.stats import truncnorm

from bayesgrasp_core.manifolds import Euclidean, Sphere, grasp_manifold
from bayesgrasp_core.samplers import GHMCConfig, geodesic_hmc, hmc_box, integrate, value_and_grad
from bayesgrasp_core.vmf import sample_vmf


def _mean_resultant(kappa: float, p: int) -> float:
    """E[mu^T x] under vMF(mu, kappa) on S^(p-1): A_p(kappa) = I_{p/2}(kappa) / I_{p/2-1}(kappa)."""
    return float(ive(p / 2, kappa) / ive(p / 2 - 1, kappa))


def _vmf_log_density(mu: torch.Tensor, kappa: float):
    return lambda x: kappa * (x * mu).sum(-1)


@pytest.mark.parametrize("d", [1, 3])
def test_ghmc_recovers_vmf_on_spheres(d: int) -> None:
    kappa = 5.0
    p = d + 1
    sphere = Sphere(d)
    g = torch.Generator().manual_seed(11)
    mu = sphere.project_point(torch.arange(1.0, p + 1.0, dtype=torch.float64))
    h0 = sphere.random_uniform(400, generator=g, dtype=torch.float64)
    cfg = GHMCConfig(step_size=0.1, num_steps=10, num_transitions=300, burn_in=100, thin=5)
    res = geodesic_hmc(sphere, h0, _vmf_log_density(mu, kappa), None, cfg, g)
    x = res.flat()
    assert bool(sphere.contains(x, atol=1e-9).all())
    # E[x] = A_p(kappa) mu; E[(mu^T x)^2] from the exact sampler
    torch.testing.assert_close(x.mean(0), _mean_resultant(kappa, p) * mu, atol=0.01, rtol=0)
    exact = sample_vmf(mu, kappa, 200_000, generator=torch.Generator().manual_seed(12))
    second = ((exact @ mu) ** 2).mean()
    assert float(((x @ mu) ** 2).mean()) == pytest.approx(float(second), abs=0.01)
    assert res.acceptance_rate.shape == (400,)
    assert float(res.acceptance_rate.mean()) > 0.95  # a wrong kick sign or flow drops this far below


def test_prior_enters_through_the_metropolis_test() -> None:
    """Kicks see only log r (Algorithm 1): the prior's effect on the samples comes from the accept step alone."""
    kappa_r, kappa_p = 4.0, 6.0
    sphere = Sphere(1)
    mu_r = torch.tensor([1.0, 0.0], dtype=torch.float64)
    mu_p = torch.tensor([0.0, 1.0], dtype=torch.float64)
    # r * p is vMF with natural parameter kappa_r mu_r + kappa_p mu_p
    eta = kappa_r * mu_r + kappa_p * mu_p
    kappa_post, mu_post = float(eta.norm()), eta / eta.norm()
    g = torch.Generator().manual_seed(21)
    h0 = sphere.random_uniform(400, generator=g, dtype=torch.float64)
    for prior_in_kicks in (False, True):
        cfg = GHMCConfig(step_size=0.1, num_steps=10, num_transitions=300, burn_in=100, thin=5,
                         prior_in_kicks=prior_in_kicks)
        res = geodesic_hmc(sphere, h0, _vmf_log_density(mu_r, kappa_r), _vmf_log_density(mu_p, kappa_p), cfg, g)
        torch.testing.assert_close(res.flat().mean(0), _mean_resultant(kappa_post, 2) * mu_post, atol=0.015, rtol=0)
        # log_target is log r + log p at the kept states
        x = res.samples
        expected = kappa_r * (x @ mu_r) + kappa_p * (x @ mu_p)
        torch.testing.assert_close(res.log_target, expected)


def test_large_steps_rely_on_a_correct_metropolis_rule() -> None:
    """With a coarse integrator (acceptance well below 1) only an exact accept/reject gives the right moments."""
    kappa = 20.0
    sphere = Sphere(1)
    mu = torch.tensor([0.6, 0.8], dtype=torch.float64)
    g = torch.Generator().manual_seed(31)
    h0 = sphere.random_uniform(600, generator=g, dtype=torch.float64)
    cfg = GHMCConfig(step_size=0.35, num_steps=3, num_transitions=800, burn_in=400, thin=5)
    res = geodesic_hmc(sphere, h0, _vmf_log_density(mu, kappa), None, cfg, g)
    acc = float(res.acceptance_rate.mean())
    assert 0.2 < acc < 0.9, acc
    x = res.flat()
    cos = x @ mu
    torch.testing.assert_close(cos.mean(), torch.tensor(_mean_resultant(kappa, 2), dtype=torch.float64), atol=0.004, rtol=0)
    exact = sample_vmf(mu, kappa, 200_000, generator=torch.Generator().manual_seed(32)) @ mu
    assert float(cos.var()) == pytest.approx(float(exact.var()), rel=0.15)


def test_integrator_is_second_order_and_reversible() -> None:
    """Energy error of the geodesic leapfrog shrinks ~ eps^2; reversing the velocity retraces the path."""
    sphere = Sphere(2)
    kappa = 10.0
    mu = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    log_density = _vmf_log_density(mu, kappa)
    g = torch.Generator().manual_seed(41)
    h = sphere.random_uniform(256, generator=g, dtype=torch.float64)
    v = sphere.proj(h, torch.randn(256, 3, generator=g, dtype=torch.float64))

    def energy_error(eps: float) -> float:
        value0, grad0 = value_and_grad(log_density, h)
        steps = round(1.0 / eps)
        hk, vk, value, _ = integrate(sphere, h, v, grad0, log_density, eps, steps)
        h_start = -value0 + 0.5 * (v**2).sum(-1)
        h_end = -value + 0.5 * (vk**2).sum(-1)
        return float((h_end - h_start).abs().mean())

    e1, e2 = energy_error(0.1), energy_error(0.05)
    assert e1 < 0.2
    assert 3.0 < e1 / e2 < 5.5, (e1, e2)  # second order: halving eps divides the error by ~4

    _, grad0 = value_and_grad(log_density, h)
    hk, vk, _, gk = integrate(sphere, h, v, grad0, log_density, 0.05, 20)
    hb, vb, _, _ = integrate(sphere, hk, -vk, gk, log_density, 0.05, 20)
    torch.testing.assert_close(hb, h, atol=1e-9, rtol=0)
    torch.testing.assert_close(-vb, v, atol=1e-9, rtol=0)


def test_hmc_box_recovers_a_truncated_gaussian() -> None:
    lower = torch.tensor([0.0, 0.0, 0.0], dtype=torch.float64)
    upper = torch.tensor([0.3, 0.3, 0.3], dtype=torch.float64)
    mean = torch.tensor([0.05, 0.15, 0.32], dtype=torch.float64)  # near a wall, centred, beyond a wall
    std = torch.tensor([0.05, 0.04, 0.08], dtype=torch.float64)

    def log_density(x: torch.Tensor) -> torch.Tensor:
        return -0.5 * (((x - mean) / std) ** 2).sum(-1)

    g = torch.Generator().manual_seed(51)
    h0 = Euclidean(3, lower, upper).random_uniform(400, generator=g, dtype=torch.float64)
    cfg = GHMCConfig(step_size=0.01, num_steps=10, num_transitions=400, burn_in=100, thin=5)
    res = hmc_box(h0, log_density, lower, upper, cfg, g)
    x = res.flat()
    assert bool(((x >= lower) & (x <= upper)).all())
    a, b = (lower - mean) / std, (upper - mean) / std
    exact_mean = torch.tensor([truncnorm.mean(a[i], b[i], mean[i], std[i]) for i in range(3)])
    exact_std = torch.tensor([truncnorm.std(a[i], b[i], mean[i], std[i]) for i in range(3)])
    torch.testing.assert_close(x.mean(0), exact_mean.to(x), atol=0.003, rtol=0)
    torch.testing.assert_close(x.std(0), exact_std.to(x), atol=0.003, rtol=0)


def test_ghmc_on_r3_x_s1_samples_a_product_target() -> None:
    """Independent factors: Gaussian in the box x vMF on S^1; the sampler couples nothing itself."""
    m = grasp_manifold((0.0, 0.0, 0.0), (0.3, 0.3, 0.3))
    mean = torch.tensor([0.15, 0.1, 0.2], dtype=torch.float64)
    std = 0.03
    kappa = 8.0
    mu = torch.tensor([0.0, 1.0], dtype=torch.float64)

    def log_r(h: torch.Tensor) -> torch.Tensor:
        return -0.5 * (((h[..., :3] - mean) / std) ** 2).sum(-1) + kappa * (h[..., 3:] * mu).sum(-1)

    g = torch.Generator().manual_seed(61)
    h0 = m.random_uniform(300, generator=g, dtype=torch.float64)
    cfg = GHMCConfig(step_size=0.02, num_steps=10, num_transitions=300, burn_in=100, thin=4)
    res = geodesic_hmc(m, h0, log_r, None, cfg, g)
    x = res.flat()
    assert bool(m.contains(x, atol=1e-9).all())
    torch.testing.assert_close(x[:, :3].mean(0), mean, atol=0.003, rtol=0)
    torch.testing.assert_close(x[:, :3].std(0), torch.full((3,), std, dtype=torch.float64), atol=0.003, rtol=0)
    torch.testing.assert_close(x[:, 3:].mean(0), _mean_resultant(kappa, 2) * mu, atol=0.02, rtol=0)


def test_seeded_runs_repeat_and_bad_inputs_are_refused() -> None:
    sphere = Sphere(1)
    cfg = GHMCConfig(step_size=0.1, num_steps=5, num_transitions=20, burn_in=5)
    target = _vmf_log_density(torch.tensor([1.0, 0.0]), 3.0)
    h0 = sphere.random_uniform(8, generator=torch.Generator().manual_seed(1))
    a = geodesic_hmc(sphere, h0, target, None, cfg, torch.Generator().manual_seed(2))
    b = geodesic_hmc(sphere, h0, target, None, cfg, torch.Generator().manual_seed(2))
    torch.testing.assert_close(a.samples, b.samples, atol=0, rtol=0)
    assert a.samples.shape == (15, 8, 2)
    with pytest.raises(ValueError, match="not on the manifold"):
        geodesic_hmc(sphere, 2.0 * h0, target, None, cfg)
    with pytest.raises(ValueError, match="burn_in"):
        GHMCConfig(num_transitions=10, burn_in=10)
    with pytest.raises(ValueError, match="map"):
        geodesic_hmc(sphere, h0, lambda x: x.sum(-1, keepdim=True), None, cfg)


def test_non_finite_targets_are_rejected_not_propagated() -> None:
    """A proposal into a region where log r is -inf or NaN is never accepted."""
    sphere = Sphere(1)

    def log_r(x: torch.Tensor) -> torch.Tensor:
        value = 3.0 * x[..., 0]
        value = torch.where(x[..., 1] < -0.5, torch.full_like(value, -math.inf), value)
        return torch.where(x[..., 1] > 0.9, torch.full_like(value, math.nan), value)

    g = torch.Generator().manual_seed(71)
    h0 = torch.tensor([[1.0, 0.0]]).repeat(100, 1)
    res = geodesic_hmc(sphere, h0, log_r, None, GHMCConfig(step_size=0.2, num_steps=5, num_transitions=200,
                                                           burn_in=0), g)
    x = res.flat()
    assert bool(torch.isfinite(x).all())
    assert bool((x[:, 1] >= -0.5).all()) and bool((x[:, 1] <= 0.9).all())
    assert bool(torch.isfinite(res.log_target).all())
