"""Riemannian MAP: finds known modes, keeps q exactly on the sphere, respects the box, picks the global mode."""

from __future__ import annotations

import torch

from bayesgrasp_core.manifolds import Euclidean, Sphere, grasp_manifold
from bayesgrasp_core.optim import MAPConfig, riemannian_gradient_ascent


def test_map_finds_the_vmf_mode_on_s1_and_s3() -> None:
    for d in (1, 3):
        sphere = Sphere(d)
        mu = sphere.project_point(torch.arange(1.0, d + 2.0, dtype=torch.float64))
        starts = sphere.random_uniform(16, generator=torch.Generator().manual_seed(d), dtype=torch.float64)
        res = riemannian_gradient_ascent(sphere, starts, lambda x: 20.0 * (x @ mu), MAPConfig(max_iters=300))
        assert float(sphere.dist(res.best, mu)) < 1e-5
        assert bool(res.converged.any())
        # every iterate is a unit vector: q never leaves S^d
        assert (res.h.norm(dim=-1) - 1.0).abs().max() < 1e-12


def test_multistart_finds_the_global_mode_of_a_mixture() -> None:
    """Two vMF bumps on S^1: the smaller one traps some starts; the best start is the larger mode."""
    sphere = Sphere(1)
    big = torch.tensor([1.0, 0.0], dtype=torch.float64)
    small = torch.tensor([-1.0, 0.0], dtype=torch.float64)

    def log_density(x: torch.Tensor) -> torch.Tensor:
        return torch.logaddexp(30.0 * (x @ big - 1.0), -1.0 + 30.0 * (x @ small - 1.0))

    angles = torch.linspace(-3.1, 3.1, 12, dtype=torch.float64)
    starts = torch.stack([torch.cos(angles), torch.sin(angles)], dim=-1)
    res = riemannian_gradient_ascent(sphere, starts, log_density)
    ends_near_small = sphere.dist(res.h, small.expand_as(res.h)) < 1e-3
    assert bool(ends_near_small.any())  # the local mode is real and was found by some starts
    assert float(sphere.dist(res.best, big)) < 1e-4


def test_map_on_r3_x_s1_with_a_box_and_a_mode_outside_it() -> None:
    m = grasp_manifold((0.0, 0.0, 0.0), (0.3, 0.3, 0.3))
    target_x = torch.tensor([0.1, 0.2, 0.4], dtype=torch.float64)  # z beyond the box top
    target_q = torch.tensor([0.0, 1.0], dtype=torch.float64)

    def log_density(h: torch.Tensor) -> torch.Tensor:
        return -50.0 * ((h[..., :3] - target_x) ** 2).sum(-1) + 5.0 * (h[..., 3:] @ target_q)

    starts = m.random_uniform(8, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    res = riemannian_gradient_ascent(m, starts, log_density, MAPConfig(max_iters=500))
    torch.testing.assert_close(res.best[:3], torch.tensor([0.1, 0.2, 0.3], dtype=torch.float64), atol=1e-4, rtol=0)
    assert float(Sphere(1).dist(res.best[3:], target_q)) < 1e-4
    assert bool(m.contains(res.h, atol=1e-12).all())


def test_non_finite_starts_do_not_move_or_win() -> None:
    box = Euclidean(1, [-1.0], [1.0])

    def log_density(x: torch.Tensor) -> torch.Tensor:
        value = -(x[..., 0] - 0.5) ** 2
        return torch.where(x[..., 0] < -0.9, torch.full_like(value, -torch.inf), value)

    starts = torch.tensor([[-0.95], [0.0]], dtype=torch.float64)
    res = riemannian_gradient_ascent(box, starts, log_density)
    assert float(res.h[0, 0]) == -0.95
    assert abs(float(res.best[0]) - 0.5) < 1e-4
