"""Manifold operations: projection, geodesic flow, exp/log, retraction, distances, uniform sampling."""

from __future__ import annotations

import math

import pytest
import torch

from bayesgrasp_core.manifolds import (
    Euclidean,
    Manifold,
    Product,
    Sphere,
    angle_to_circle,
    circle_mul,
    circle_to_angle,
    grasp_manifold,
)

BOX_LO = (0.0, 0.0, 0.0)
BOX_HI = (0.3, 0.3, 0.3)

MANIFOLDS = {
    "R3": lambda: Euclidean(3),
    "R3box": lambda: Euclidean(3, BOX_LO, BOX_HI),
    "S1": lambda: Sphere(1),
    "S3": lambda: Sphere(3),
    "R3xS1": lambda: grasp_manifold(BOX_LO, BOX_HI, "S1"),
    "R3xS3": lambda: grasp_manifold(BOX_LO, BOX_HI, "S3"),
    "R3xS1free": lambda: grasp_manifold(rotation="S1"),
}
DTYPES = [torch.float32, torch.float64]
SHAPES = [(), (5,), (2, 3)]


def _tol(dtype: torch.dtype) -> float:
    return 1e-5 if dtype == torch.float32 else 1e-11


def _points(m: Manifold, shape: tuple[int, ...], dtype: torch.dtype, seed: int = 0) -> torch.Tensor:
    """Points of m: uniform where m has a uniform distribution, Gaussian on unbounded Euclidean factors."""
    if isinstance(m, Product):
        return torch.cat([_points(f, shape, dtype, seed + i) for i, f in enumerate(m.factors)], dim=-1)
    g = torch.Generator().manual_seed(seed)
    if isinstance(m, Euclidean) and not m.bounded:
        return torch.randn(*shape, m.ambient_dim, generator=g, dtype=dtype)
    return m.random_uniform(*shape, generator=g, dtype=dtype)


def _ambient(m: Manifold, shape: tuple[int, ...], dtype: torch.dtype, seed: int = 1) -> torch.Tensor:
    return torch.randn(*shape, m.ambient_dim, generator=torch.Generator().manual_seed(seed), dtype=dtype)


def _spheres_of(m: Manifold) -> list[tuple[int, int]]:
    """(start, stop) slices of the sphere factors of m."""
    if isinstance(m, Sphere):
        return [(0, m.ambient_dim)]
    if isinstance(m, Product):
        out, start = [], 0
        for f in m.factors:
            if isinstance(f, Sphere):
                out.append((start, start + f.ambient_dim))
            start += f.ambient_dim
        return out
    return []


@pytest.mark.parametrize("name", MANIFOLDS)
@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", SHAPES)
def test_projection_idempotent_and_orthogonal(name: str, dtype: torch.dtype, shape: tuple[int, ...]) -> None:
    m = MANIFOLDS[name]()
    h = _points(m, shape, dtype)
    v = _ambient(m, shape, dtype)
    pv = m.proj(h, v)
    assert pv.shape == v.shape and pv.dtype == dtype
    torch.testing.assert_close(m.proj(h, pv), pv, atol=_tol(dtype), rtol=0)
    # the residual v - pi(v) is orthogonal to every tangent vector
    w = m.proj(h, _ambient(m, shape, dtype, seed=2))
    inner = ((v - pv) * w).sum(-1)
    assert inner.abs().max() <= 10 * _tol(dtype)
    for a, b in _spheres_of(m):
        assert (pv[..., a:b] * h[..., a:b]).sum(-1).abs().max() <= 10 * _tol(dtype)


@pytest.mark.parametrize("name", MANIFOLDS)
@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", SHAPES)
def test_flow_stays_on_manifold_and_keeps_speed(name: str, dtype: torch.dtype, shape: tuple[int, ...]) -> None:
    m = MANIFOLDS[name]()
    h = _points(m, shape, dtype)
    v = m.proj(h, _ambient(m, shape, dtype))
    for t in (1e-3, 0.1, 1.0, 7.5):
        ht, vt = m.flow(h, v, t)
        assert bool(m.contains(ht, atol=100 * _tol(dtype)).all())
        torch.testing.assert_close(vt.norm(dim=-1), v.norm(dim=-1), atol=100 * _tol(dtype), rtol=100 * _tol(dtype))
        # the velocity stays tangent
        torch.testing.assert_close(m.proj(ht, vt), vt, atol=100 * _tol(dtype), rtol=0)


@pytest.mark.parametrize("name", MANIFOLDS)
def test_flow_is_a_reversible_one_parameter_group(name: str) -> None:
    m = MANIFOLDS[name]()
    dtype = torch.float64
    h = _points(m, (64,), dtype)
    v = m.proj(h, _ambient(m, (64,), dtype))
    h1, v1 = m.flow(h, v, 0.37)
    h2, v2 = m.flow(h1, v1, 0.81)
    h12, v12 = m.flow(h, v, 1.18)
    torch.testing.assert_close(h2, h12, atol=1e-10, rtol=0)
    torch.testing.assert_close(v2, v12, atol=1e-10, rtol=0)
    hb, vb = m.flow(h12, -v12, 1.18)  # back along the reversed velocity
    torch.testing.assert_close(hb, h, atol=1e-10, rtol=0)
    torch.testing.assert_close(-vb, v, atol=1e-10, rtol=0)


@pytest.mark.parametrize("d", [1, 2, 3])
def test_sphere_geodesic_is_the_great_circle(d: int) -> None:
    s = Sphere(d)
    h = s.random_uniform(32, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    v = s.proj(h, torch.randn(32, d + 1, dtype=torch.float64, generator=torch.Generator().manual_seed(4)))
    t = 0.6
    ht, _ = s.flow(h, v, t)
    # distance travelled = speed * t (while below pi), along the plane spanned by h and v
    speed = v.norm(dim=-1)
    expected = torch.remainder(speed * t, 2 * math.pi)
    expected = torch.where(expected > math.pi, 2 * math.pi - expected, expected)
    torch.testing.assert_close(s.dist(h, ht), expected, atol=1e-9, rtol=0)
    # zero velocity: no motion, no NaN
    h0, v0 = s.flow(h, torch.zeros_like(h), t)
    torch.testing.assert_close(h0, h)
    assert torch.isfinite(v0).all()


@pytest.mark.parametrize("name", ["R3", "S1", "S3", "R3xS1free"])
@pytest.mark.parametrize("dtype", DTYPES)
def test_exp_log_are_inverse(name: str, dtype: torch.dtype) -> None:
    """On unbounded factors (a box's exp reflects on the walls and has no global inverse)."""
    m = MANIFOLDS[name]()
    h = _points(m, (50,), dtype)
    v = 0.5 * m.proj(h, _ambient(m, (50,), dtype))  # speed well below pi: inside the injectivity radius
    g = m.exp(h, v)
    atol = 1e-4 if dtype == torch.float32 else 1e-9
    torch.testing.assert_close(m.log(h, g), v, atol=atol, rtol=0)
    torch.testing.assert_close(m.dist(h, g), v.norm(dim=-1), atol=atol, rtol=0)
    torch.testing.assert_close(m.exp(h, m.log(h, g)), g, atol=atol, rtol=0)


@pytest.mark.parametrize("name", MANIFOLDS)
def test_retraction_lands_on_manifold_and_is_first_order(name: str) -> None:
    m = MANIFOLDS[name]()
    dtype = torch.float64
    h = _points(m, (40,), dtype)
    if isinstance(m, (Product,)) or (isinstance(m, Euclidean) and m.bounded):
        # keep the Euclidean factor away from the walls, where clipping is not first order
        h = m.project_point(h.clone())
        h[..., :3] = 0.1 + 0.1 * torch.rand(40, 3, generator=torch.Generator().manual_seed(9), dtype=dtype)
    v = m.proj(h, _ambient(m, (40,), dtype))
    for t in (1e-2, 1e-3):
        r = m.retr(h, t * v)
        assert bool(m.contains(r, atol=1e-12).all())
        assert (r - m.exp(h, t * v)).norm(dim=-1).max() <= 10 * (t * v.norm(dim=-1).max()) ** 2


@pytest.mark.parametrize("name", ["S1", "S3", "R3xS1"])
def test_riemannian_gradient_gives_directional_derivatives(name: str) -> None:
    m = MANIFOLDS[name]()
    dtype = torch.float64
    h = _points(m, (16,), dtype)
    a = _ambient(m, (16,), dtype, seed=5)

    def f(x: torch.Tensor) -> torch.Tensor:
        return (a * x).sum(-1) + 0.5 * (x**2).sum(-1) * (a[..., :1] * x[..., :1]).sum(-1)

    x = h.clone().requires_grad_(True)
    (egrad,) = torch.autograd.grad(f(x).sum(), x)
    rgrad = m.egrad2rgrad(h, egrad)
    xi = m.proj(h, _ambient(m, (16,), dtype, seed=6))
    t = 1e-6
    fd = (f(m.exp(h, t * xi)) - f(m.exp(h, -t * xi))) / (2 * t)
    torch.testing.assert_close((rgrad * xi).sum(-1), fd, atol=1e-6, rtol=1e-6)


@pytest.mark.parametrize("d", [1, 2, 3])
def test_uniform_sphere_moments(d: int) -> None:
    s = Sphere(d)
    x = s.random_uniform(200_000, generator=torch.Generator().manual_seed(7), dtype=torch.float64)
    torch.testing.assert_close(x.mean(0), torch.zeros(d + 1, dtype=torch.float64), atol=0.01, rtol=0)
    torch.testing.assert_close((x**2).mean(0), torch.full((d + 1,), 1 / (d + 1), dtype=torch.float64), atol=0.01, rtol=0)
    # log volume: S^1 = 2 pi, S^2 = 4 pi, S^3 = 2 pi^2
    assert s.log_volume() == pytest.approx(math.log({1: 2 * math.pi, 2: 4 * math.pi, 3: 2 * math.pi**2}[d]))


def test_box_flow_reflects_and_uniform_fills_the_box() -> None:
    box = Euclidean(3, BOX_LO, BOX_HI)
    h = torch.tensor([[0.29, 0.01, 0.15]], dtype=torch.float64)
    v = torch.tensor([[1.0, -1.0, 0.0]], dtype=torch.float64)
    ht, vt = box.flow(h, v, 0.05)
    torch.testing.assert_close(ht, torch.tensor([[0.26, 0.04, 0.15]], dtype=torch.float64))
    torch.testing.assert_close(vt, torch.tensor([[-1.0, 1.0, 0.0]], dtype=torch.float64))
    u = box.random_uniform(100_000, generator=torch.Generator().manual_seed(8), dtype=torch.float64)
    assert bool(box.contains(u, atol=0.0).all())
    torch.testing.assert_close(u.mean(0), torch.full((3,), 0.15, dtype=torch.float64), atol=2e-3, rtol=0)
    assert box.log_volume() == pytest.approx(3 * math.log(0.3))
    with pytest.raises(ValueError, match="unbounded"):
        Euclidean(3).random_uniform(4)
    with pytest.raises(ValueError, match="upper > lower"):
        Euclidean(2, (0.0, 1.0), (1.0, 1.0))


def test_product_splits_factors_and_composes_distance() -> None:
    m = grasp_manifold(BOX_LO, BOX_HI)
    assert (m.ambient_dim, m.dim) == (5, 4)
    a = m.random_uniform(10, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    b = m.random_uniform(10, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    d_pos = (a[:, :3] - b[:, :3]).norm(dim=-1)
    d_rot = Sphere(1).dist(a[:, 3:], b[:, 3:])
    torch.testing.assert_close(m.dist(a, b), torch.sqrt(d_pos**2 + d_rot**2))
    with pytest.raises(ValueError, match="last axis"):
        m.proj(a[:, :4], a[:, :4])
    with pytest.raises(ValueError, match="rotation"):
        grasp_manifold(rotation="SO3")


def test_circle_helpers_are_complex_numbers() -> None:
    theta = torch.linspace(-3.0, 3.0, 13, dtype=torch.float64)
    q = angle_to_circle(theta)
    torch.testing.assert_close(circle_to_angle(q), theta)
    prod = circle_mul(q, angle_to_circle(torch.full_like(theta, 0.5)))
    expected = torch.atan2(torch.sin(theta + 0.5), torch.cos(theta + 0.5))
    torch.testing.assert_close(circle_to_angle(prod), expected)
    # geodesic distance on S^1 is the wrapped angle difference
    torch.testing.assert_close(Sphere(1).dist(q, angle_to_circle(theta + 0.25)), torch.full_like(theta, 0.25))
