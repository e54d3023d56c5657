r"""Embedded manifolds with closed-form geodesics, batched in torch.

Points and tangent vectors are stored in the ambient Euclidean space, with shape ``(*, D)`` where ``*`` is any
batch shape and ``D`` the ambient dimension. Every operation works for float32 and float64 and never picks a
device itself.

Maths (Byrne & Girolami 2013, "Geodesic Monte Carlo on embedded manifolds", Sec. 3):

* Euclidean :math:`\mathbb{R}^n`: :math:`\pi_h(v) = v`, geodesic :math:`\gamma(t) = h + t v`,
  :math:`\dot\gamma(t) = v`. With a box support :math:`[l, u]` the flow is the billiard flow: the straight line
  folded back into the box, each velocity component flipped at each wall it hits. Folding is an isometry of the
  phase space, so the flow stays volume preserving and reversible (reflective HMC, Afshar & Domke 2015).
* Sphere :math:`\mathbb{S}^n \subset \mathbb{R}^{n+1}`: :math:`\pi_h(v) = v - (h^\top v) h` and, with
  :math:`\alpha = \lVert v \rVert`,

  .. math::
     \gamma(t) = h \cos(\alpha t) + \frac{v}{\alpha} \sin(\alpha t), \qquad
     \dot\gamma(t) = -\alpha h \sin(\alpha t) + v \cos(\alpha t).

  The unit circle :math:`\mathbb{S}^1` holds the planar rotation :math:`q = (\cos\theta, \sin\theta)` of the paper
  (a unit complex number); :math:`\mathbb{S}^3` holds unit quaternions ``(w, x, y, z)``.
  Geodesic distance :math:`d(a, b) = \arccos(a^\top b)`, computed as
  :math:`2\,\mathrm{atan2}(\lVert a - b\rVert, \lVert a + b\rVert)` which is accurate near 0 and :math:`\pi`.
* Products :math:`\mathcal{M}_1 \times \mathcal{M}_2`: every operation acts factor-wise on consecutive slices of
  the last axis; the factors' flows run independently ("in parallel"), only a target density couples them.

The Riemannian gradient of a function with Euclidean (ambient) gradient :math:`g` is :math:`\pi_h(g)`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence

import torch
from torch import Tensor

__all__ = [
    "Manifold",
    "Euclidean",
    "Sphere",
    "Product",
    "grasp_manifold",
    "angle_to_circle",
    "circle_to_angle",
    "circle_mul",
]

_EPS_NORM = 1e-12


def _as_bound(value: Sequence[float] | Tensor | None, n: int, name: str) -> Tensor | None:
    """A box bound as a float64 tensor of shape (n,), or None."""
    if value is None:
        return None
    bound = torch.as_tensor(value, dtype=torch.float64).reshape(-1)
    if bound.numel() == 1:
        bound = bound.expand(n).clone()
    if bound.numel() != n:
        raise ValueError(f"{name} has {bound.numel()} entries, expected {n}")
    if not torch.isfinite(bound).all():
        raise ValueError(f"{name} must be finite, got {bound.tolist()}")
    return bound


class Manifold(ABC):
    """A Riemannian manifold embedded in R^D, with closed-form geodesics.

    Attributes:
        ambient_dim: D, the size of the last axis of points and tangent vectors.
        dim: the intrinsic dimension.
    """

    ambient_dim: int
    dim: int

    @abstractmethod
    def proj(self, h: Tensor, v: Tensor) -> Tensor:
        """Orthogonal projection pi_h(v) of ambient vectors v (*, D) onto the tangent space at h (*, D)."""

    @abstractmethod
    def flow(self, h: Tensor, v: Tensor, t: float | Tensor) -> tuple[Tensor, Tensor]:
        """Geodesic flow: (gamma(t), gamma'(t)) with gamma(0) = h, gamma'(0) = v; shapes (*, D) each."""

    @abstractmethod
    def retr(self, h: Tensor, v: Tensor) -> Tensor:
        """A first-order retraction R_h(v) (*, D): cheap, lands exactly on the manifold."""

    @abstractmethod
    def log(self, h: Tensor, g: Tensor) -> Tensor:
        """Riemannian logarithm: the tangent vector at h (*, D) whose exponential is g (*, D)."""

    @abstractmethod
    def dist(self, a: Tensor, b: Tensor) -> Tensor:
        """Geodesic distance between a (*, D) and b (*, D); shape (*,)."""

    @abstractmethod
    def random_uniform(
        self,
        *shape: int,
        generator: torch.Generator | None = None,
        dtype: torch.dtype = torch.float32,
        device: torch.device | str | None = None,
    ) -> Tensor:
        """Points drawn uniformly (w.r.t. the Riemannian volume), shape (*shape, D)."""

    @abstractmethod
    def log_volume(self) -> float:
        """log of the manifold's total volume: -log_volume() is the log density of the uniform distribution."""

    @abstractmethod
    def project_point(self, h: Tensor) -> Tensor:
        """The nearest point of the manifold to ambient points h (*, D) (removes round-off drift)."""

    @abstractmethod
    def contains(self, h: Tensor, atol: float = 1e-5) -> Tensor:
        """Boolean (*,): whether h (*, D) lies on the manifold within atol."""

    def exp(self, h: Tensor, v: Tensor) -> Tensor:
        """Riemannian exponential Exp_h(v) = gamma(1), shape (*, D)."""
        return self.flow(h, v, 1.0)[0]

    def egrad2rgrad(self, h: Tensor, egrad: Tensor) -> Tensor:
        """Riemannian gradient (*, D) from the Euclidean gradient egrad (*, D) of an ambient extension."""
        return self.proj(h, egrad)

    def feasible_direction(self, h: Tensor, v: Tensor) -> Tensor:
        """v (*, D) without the components that push out of a boundary h lies on (identity without boundary).

        Projected-gradient ascent in a box uses it so that a constrained optimum has a zero step direction.
        """
        return v

    def _check(self, h: Tensor) -> None:
        if h.shape[-1] != self.ambient_dim:
            raise ValueError(f"{type(self).__name__} expects a last axis of {self.ambient_dim}, got {tuple(h.shape)}")


class Euclidean(Manifold):
    """R^n, optionally restricted to the box [lower, upper] (the flow then reflects on the walls).

    Args:
        n: dimension.
        lower: lower corner of the box, shape (n,) or a scalar; None for an unbounded space.
        upper: upper corner of the box, shape (n,) or a scalar; None for an unbounded space.
    """

    def __init__(
        self,
        n: int,
        lower: Sequence[float] | Tensor | None = None,
        upper: Sequence[float] | Tensor | None = None,
    ) -> None:
        if n < 1:
            raise ValueError(f"dimension must be >= 1, got {n}")
        if (lower is None) != (upper is None):
            raise ValueError("give both lower and upper for a box, or neither")
        self.ambient_dim = n
        self.dim = n
        self.lower = _as_bound(lower, n, "lower")
        self.upper = _as_bound(upper, n, "upper")
        if self.lower is not None and self.upper is not None and not bool((self.upper > self.lower).all()):
            raise ValueError(f"box needs upper > lower, got lower={self.lower.tolist()} upper={self.upper.tolist()}")

    @property
    def bounded(self) -> bool:
        """True when the space is a box."""
        return self.lower is not None

    def _bounds_like(self, h: Tensor) -> tuple[Tensor, Tensor]:
        assert self.lower is not None and self.upper is not None
        return self.lower.to(h), self.upper.to(h)

    def proj(self, h: Tensor, v: Tensor) -> Tensor:
        self._check(h)
        return v

    def flow(self, h: Tensor, v: Tensor, t: float | Tensor) -> tuple[Tensor, Tensor]:
        self._check(h)
        y = h + t * v
        if not self.bounded:
            return y, v
        lo, hi = self._bounds_like(h)
        width = hi - lo
        # Fold the free motion into the box: period 2*width, mirrored on the second half.
        u = torch.remainder(y - lo, 2.0 * width)
        mirrored = u > width
        position = torch.where(mirrored, lo + 2.0 * width - u, lo + u)
        velocity = torch.where(mirrored, -v, v)
        return position, velocity

    def retr(self, h: Tensor, v: Tensor) -> Tensor:
        return self.project_point(h + v)

    def feasible_direction(self, h: Tensor, v: Tensor) -> Tensor:
        self._check(h)
        if not self.bounded:
            return v
        lo, hi = self._bounds_like(h)
        blocked = ((h <= lo) & (v < 0)) | ((h >= hi) & (v > 0))
        return torch.where(blocked, torch.zeros_like(v), v)

    def log(self, h: Tensor, g: Tensor) -> Tensor:
        self._check(h)
        return g - h

    def dist(self, a: Tensor, b: Tensor) -> Tensor:
        self._check(a)
        return torch.linalg.vector_norm(a - b, dim=-1)

    def random_uniform(
        self,
        *shape: int,
        generator: torch.Generator | None = None,
        dtype: torch.dtype = torch.float32,
        device: torch.device | str | None = None,
    ) -> Tensor:
        if not self.bounded:
            raise ValueError("no uniform distribution on an unbounded Euclidean space: give lower and upper")
        u = torch.rand(*shape, self.ambient_dim, generator=generator, dtype=dtype, device=device)
        lo, hi = self._bounds_like(u)
        return lo + (hi - lo) * u

    def log_volume(self) -> float:
        if not self.bounded:
            return math.inf
        assert self.lower is not None and self.upper is not None
        return float(torch.log(self.upper - self.lower).sum())

    def project_point(self, h: Tensor) -> Tensor:
        self._check(h)
        if not self.bounded:
            return h
        lo, hi = self._bounds_like(h)
        return torch.maximum(torch.minimum(h, hi), lo)

    def contains(self, h: Tensor, atol: float = 1e-5) -> Tensor:
        self._check(h)
        finite = torch.isfinite(h).all(dim=-1)
        if not self.bounded:
            return finite
        lo, hi = self._bounds_like(h)
        return finite & ((h >= lo - atol) & (h <= hi + atol)).all(dim=-1)

    def __repr__(self) -> str:
        if not self.bounded:
            return f"Euclidean({self.dim})"
        assert self.lower is not None and self.upper is not None
        return f"Euclidean({self.dim}, lower={self.lower.tolist()}, upper={self.upper.tolist()})"


class Sphere(Manifold):
    """The unit sphere S^n in R^(n+1): n = 1 is the circle of planar rotations, n = 3 unit quaternions."""

    def __init__(self, n: int) -> None:
        if n < 1:
            raise ValueError(f"sphere dimension must be >= 1, got {n}")
        self.dim = n
        self.ambient_dim = n + 1

    def proj(self, h: Tensor, v: Tensor) -> Tensor:
        self._check(h)
        return v - (h * v).sum(dim=-1, keepdim=True) * h

    def flow(self, h: Tensor, v: Tensor, t: float | Tensor) -> tuple[Tensor, Tensor]:
        self._check(h)
        alpha = torch.linalg.vector_norm(v, dim=-1, keepdim=True)
        angle = alpha * t
        cos, sin = torch.cos(angle), torch.sin(angle)
        # sin(alpha t) / alpha = t * sinc(alpha t / pi): finite and exact as alpha -> 0.
        sin_over_alpha = t * torch.sinc(angle / math.pi)
        position = h * cos + v * sin_over_alpha
        velocity = -h * (alpha * sin) + v * cos
        return position, velocity

    def retr(self, h: Tensor, v: Tensor) -> Tensor:
        return self.project_point(h + v)

    def log(self, h: Tensor, g: Tensor) -> Tensor:
        self._check(h)
        u = self.proj(h, g - h)
        norm_u = torch.linalg.vector_norm(u, dim=-1, keepdim=True)
        theta = self.dist(h, g).unsqueeze(-1)
        return u * (theta / norm_u.clamp_min(_EPS_NORM))

    def dist(self, a: Tensor, b: Tensor) -> Tensor:
        self._check(a)
        return 2.0 * torch.atan2(
            torch.linalg.vector_norm(a - b, dim=-1), torch.linalg.vector_norm(a + b, dim=-1)
        )

    def random_uniform(
        self,
        *shape: int,
        generator: torch.Generator | None = None,
        dtype: torch.dtype = torch.float32,
        device: torch.device | str | None = None,
    ) -> Tensor:
        z = torch.randn(*shape, self.ambient_dim, generator=generator, dtype=dtype, device=device)
        return self.project_point(z)

    def log_volume(self) -> float:
        k = self.ambient_dim
        return math.log(2.0) + 0.5 * k * math.log(math.pi) - math.lgamma(0.5 * k)

    def project_point(self, h: Tensor) -> Tensor:
        self._check(h)
        return h / torch.linalg.vector_norm(h, dim=-1, keepdim=True).clamp_min(_EPS_NORM)

    def contains(self, h: Tensor, atol: float = 1e-5) -> Tensor:
        self._check(h)
        return (torch.linalg.vector_norm(h, dim=-1) - 1.0).abs() <= atol

    def __repr__(self) -> str:
        return f"Sphere({self.dim})"


class Product(Manifold):
    """The product M_1 x ... x M_k; a point concatenates the factors' ambient coordinates on the last axis."""

    def __init__(self, factors: Sequence[Manifold]) -> None:
        if len(factors) == 0:
            raise ValueError("a product needs at least one factor")
        self.factors = list(factors)
        self.sizes = [m.ambient_dim for m in self.factors]
        self.ambient_dim = sum(self.sizes)
        self.dim = sum(m.dim for m in self.factors)

    def split(self, h: Tensor) -> list[Tensor]:
        """The factors' slices of h (*, D): a list of (*, D_i)."""
        self._check(h)
        return list(torch.split(h, self.sizes, dim=-1))

    def _map(self, fn_name: str, *tensors: Tensor) -> list[Tensor]:
        parts = [self.split(x) for x in tensors]
        return [getattr(m, fn_name)(*args) for m, args in zip(self.factors, zip(*parts))]

    def proj(self, h: Tensor, v: Tensor) -> Tensor:
        return torch.cat(self._map("proj", h, v), dim=-1)

    def flow(self, h: Tensor, v: Tensor, t: float | Tensor) -> tuple[Tensor, Tensor]:
        flows = [m.flow(hi, vi, t) for m, hi, vi in zip(self.factors, self.split(h), self.split(v))]
        return torch.cat([f[0] for f in flows], dim=-1), torch.cat([f[1] for f in flows], dim=-1)

    def retr(self, h: Tensor, v: Tensor) -> Tensor:
        return torch.cat(self._map("retr", h, v), dim=-1)

    def feasible_direction(self, h: Tensor, v: Tensor) -> Tensor:
        return torch.cat(self._map("feasible_direction", h, v), dim=-1)

    def log(self, h: Tensor, g: Tensor) -> Tensor:
        return torch.cat(self._map("log", h, g), dim=-1)

    def dist(self, a: Tensor, b: Tensor) -> Tensor:
        squared = [d.square() for d in self._map("dist", a, b)]
        return torch.stack(squared, dim=-1).sum(dim=-1).sqrt()

    def random_uniform(
        self,
        *shape: int,
        generator: torch.Generator | None = None,
        dtype: torch.dtype = torch.float32,
        device: torch.device | str | None = None,
    ) -> Tensor:
        parts = [m.random_uniform(*shape, generator=generator, dtype=dtype, device=device) for m in self.factors]
        return torch.cat(parts, dim=-1)

    def log_volume(self) -> float:
        return sum(m.log_volume() for m in self.factors)

    def project_point(self, h: Tensor) -> Tensor:
        return torch.cat(self._map("project_point", h), dim=-1)

    def contains(self, h: Tensor, atol: float = 1e-5) -> Tensor:
        inside = [m.contains(x, atol) for m, x in zip(self.factors, self.split(h))]
        return torch.stack(inside, dim=-1).all(dim=-1)

    def __repr__(self) -> str:
        return " x ".join(repr(m) for m in self.factors)


def grasp_manifold(
    lower_S: Sequence[float] | Tensor | None = None,
    upper_S: Sequence[float] | Tensor | None = None,
    rotation: str = "S1",
) -> Product:
    """The hand-configuration space h = (x, q): R^3 (optionally the workspace box, metres in frame S) x S^1 or S^3.

    Args:
        lower_S: lower corner of the position box in the workspace frame S, metres, shape (3,).
        upper_S: upper corner of the position box in S, metres, shape (3,).
        rotation: "S1" for a yaw q = (cos, sin) (4-DoF grasps) or "S3" for a unit quaternion (w, x, y, z).
    """
    spheres = {"S1": 1, "S3": 3}
    if rotation not in spheres:
        raise ValueError(f"rotation must be one of {sorted(spheres)}, got {rotation!r}")
    return Product([Euclidean(3, lower_S, upper_S), Sphere(spheres[rotation])])


def angle_to_circle(theta_rad: Tensor) -> Tensor:
    """Yaw angles theta (*,) in radians -> unit complex numbers q = (cos theta, sin theta), shape (*, 2)."""
    return torch.stack([torch.cos(theta_rad), torch.sin(theta_rad)], dim=-1)


def circle_to_angle(q: Tensor) -> Tensor:
    """Unit complex numbers q (*, 2) -> yaw angles (*,) in radians, in (-pi, pi]."""
    return torch.atan2(q[..., 1], q[..., 0])


def circle_mul(a: Tensor, b: Tensor) -> Tensor:
    """Complex product a * b of planar rotations (*, 2): the rotation by theta_a + theta_b."""
    real = a[..., 0] * b[..., 0] - a[..., 1] * b[..., 1]
    imag = a[..., 0] * b[..., 1] + a[..., 1] * b[..., 0]
    return torch.stack([real, imag], dim=-1)
