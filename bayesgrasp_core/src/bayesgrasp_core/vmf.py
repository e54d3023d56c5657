r"""The von Mises-Fisher distribution on S^d, sampled exactly (Wood 1994).

Density w.r.t. the uniform (Hausdorff) measure on :math:`\mathbb{S}^{d} \subset \mathbb{R}^{p}`, :math:`p = d + 1`:

.. math::  f(x; \mu, \kappa) = C_p(\kappa) \exp(\kappa \mu^\top x), \qquad
           C_p(\kappa) = \frac{\kappa^{p/2 - 1}}{(2\pi)^{p/2} I_{p/2-1}(\kappa)}.

Wood's algorithm draws the cosine :math:`w = \mu^\top x` by rejection from a Beta proposal, with
:math:`b = (-2\kappa + \sqrt{4\kappa^2 + (p-1)^2}) / (p-1)`, :math:`x_0 = (1-b)/(1+b)`,
:math:`c = \kappa x_0 + (p-1)\log(1-x_0^2)`: draw :math:`z \sim \mathrm{Beta}(\tfrac{p-1}{2}, \tfrac{p-1}{2})`,
:math:`w = (1 - (1+b)z) / (1 - (1-b)z)`, accept if :math:`\kappa w + (p-1)\log(1 - x_0 w) - c \ge \log u`.
The direction orthogonal to :math:`\mu` is uniform on :math:`\mathbb{S}^{p-2}`; a Householder reflection maps
:math:`e_1` to :math:`\mu`.
"""

from __future__ import annotations

import math

import torch
from scipy.special import ive
from torch import Tensor

__all__ = ["sample_vmf", "vmf_log_normalizer", "vmf_log_density"]

_MAX_REJECTION_ROUNDS = 1000


def vmf_log_normalizer(kappa: float, p: int) -> float:
    """log C_p(kappa) of the vMF density on S^(p-1) (w.r.t. the Lebesgue measure of the sphere)."""
    nu = 0.5 * p - 1.0
    # I_nu(kappa) = ive(nu, kappa) * exp(kappa), stable for large kappa.
    log_bessel = math.log(float(ive(nu, kappa))) + kappa
    return nu * math.log(kappa) - 0.5 * p * math.log(2.0 * math.pi) - log_bessel


def vmf_log_density(x: Tensor, mu: Tensor, kappa: float) -> Tensor:
    """log f(x; mu, kappa) for x (*, p) and mu (*, p) (broadcast), unit vectors; shape (*,)."""
    return kappa * (x * mu).sum(dim=-1) + vmf_log_normalizer(kappa, x.shape[-1])


def _sample_cosines(n: int, kappa: float, p: int, generator: torch.Generator | None, dtype: torch.dtype) -> Tensor:
    """n draws of w = mu^T x under vMF(mu, kappa) on S^(p-1), by Wood's rejection sampler; shape (n,)."""
    dim = p - 1
    b = dim / (2.0 * kappa + math.sqrt(4.0 * kappa**2 + dim**2))  # = (-2k + sqrt(4k^2 + dim^2)) / dim, stable
    x0 = (1.0 - b) / (1.0 + b)
    c = kappa * x0 + dim * math.log(1.0 - x0**2)
    out = torch.empty(n, dtype=torch.float64)
    todo = torch.arange(n)
    for _ in range(_MAX_REJECTION_ROUNDS):
        m = todo.numel()
        if m == 0:
            break
        z = _beta_sample(m, 0.5 * dim, generator)
        w = (1.0 - (1.0 + b) * z) / (1.0 - (1.0 - b) * z)
        u = torch.rand(m, generator=generator, dtype=torch.float64)
        ok = kappa * w + dim * torch.log(1.0 - x0 * w) - c >= torch.log(u)
        out[todo[ok]] = w[ok]
        todo = todo[~ok]
    if todo.numel() > 0:
        raise RuntimeError("Wood's rejection sampler did not converge (kappa too extreme?)")
    return out.to(dtype)


def _beta_sample(m: int, a: float, generator: torch.Generator | None) -> Tensor:
    """m draws of Beta(a, a) as G1 / (G1 + G2) with Gi ~ Gamma(a) (torch.distributions takes no generator)."""
    g1 = _gamma_sample(m, a, generator)
    g2 = _gamma_sample(m, a, generator)
    return g1 / (g1 + g2)


def _gamma_sample(m: int, a: float, generator: torch.Generator | None) -> Tensor:
    """m draws of Gamma(a, 1), a > 0, by Marsaglia & Tsang (with the a < 1 boost), seeded; shape (m,), float64."""
    boost = a < 1.0
    shape = a + 1.0 if boost else a
    d = shape - 1.0 / 3.0
    c = 1.0 / math.sqrt(9.0 * d)
    out = torch.empty(m, dtype=torch.float64)
    todo = torch.arange(m)
    while todo.numel() > 0:
        k = todo.numel()
        x = torch.randn(k, generator=generator, dtype=torch.float64)
        v = (1.0 + c * x) ** 3
        u = torch.rand(k, generator=generator, dtype=torch.float64)
        ok = (v > 0) & (torch.log(u) < 0.5 * x**2 + d - d * v + d * torch.log(v.clamp_min(1e-300)))
        out[todo[ok]] = (d * v)[ok]
        todo = todo[~ok]
    if boost:
        u = torch.rand(m, generator=generator, dtype=torch.float64)
        out = out * u ** (1.0 / a)
    return out


def sample_vmf(
    mu: Tensor,
    kappa: float,
    n: int,
    generator: torch.Generator | None = None,
) -> Tensor:
    """Exact draws from vMF(mu, kappa) on S^(p-1).

    Args:
        mu: mean direction(s), a unit vector (p,) or a batch (B, p).
        kappa: concentration, > 0.
        n: draws per mean direction.
        generator: torch generator for reproducibility.

    Returns:
        Samples of shape (n, p) for mu (p,), or (B, n, p) for mu (B, p); dtype of mu.
    """
    if kappa <= 0.0:
        raise ValueError(f"kappa must be > 0, got {kappa}")
    single = mu.ndim == 1
    mus = mu[None] if single else mu
    batch, p = mus.shape
    if p < 2:
        raise ValueError("vMF needs p >= 2 (a sphere S^d with d >= 1)")
    dtype = mu.dtype
    w = _sample_cosines(batch * n, kappa, p, generator, torch.float64).reshape(batch, n, 1)
    # Uniform direction in the tangent space of e1: a normalised Gaussian on the last p - 1 coordinates.
    tangent = torch.randn(batch, n, p - 1, generator=generator, dtype=torch.float64)
    tangent = tangent / torch.linalg.vector_norm(tangent, dim=-1, keepdim=True).clamp_min(1e-300)
    x_e1 = torch.cat([w, torch.sqrt((1.0 - w**2).clamp_min(0.0)) * tangent], dim=-1)
    # Householder reflection H = I - 2 u u^T / (u^T u) with u = e1 - mu maps e1 to mu.
    mus64 = mus.to(torch.float64)
    e1 = torch.zeros_like(mus64)
    e1[:, 0] = 1.0
    u = e1 - mus64
    u_sq = (u * u).sum(dim=-1, keepdim=True)
    reflect = u_sq[:, :, None] > 1e-24
    proj = (x_e1 * u[:, None, :]).sum(dim=-1, keepdim=True)
    reflected = x_e1 - 2.0 * proj * u[:, None, :] / u_sq.clamp_min(1e-300)[:, None, :]
    samples = torch.where(reflect, reflected, x_e1)
    samples = samples / torch.linalg.vector_norm(samples, dim=-1, keepdim=True)
    samples = samples.to(dtype)
    return samples[0] if single else samples
