"""Pose jitter for the ratio's training trials: learn the success of a grasp's neighbourhood, not of its exact pose.

A trial (h, s) with h = (x, q), x in R^3 (metres, frame S) and q = (cos psi, sin psi) on S^1, is fed to the member as
h~ = (x + eps_x, R(eps_psi) q) with eps_x ~ N(0, sigma_x^2 I_3) and eps_psi ~ N(0, sigma_psi^2), its outcome s kept.
The classifier's optimum then moves from p(S = 1 | h, P) to

    p~(S = 1 | h~, P) = integral p(S = 1 | h, P) p(h | h~, P) dh,   p(h | h~) ∝ N(h~ - h; 0, Sigma) p(h | P),

the success probability averaged over the poses within a few sigma of h~ (the data's proposal p(h | P) weighting
them). A grasp on the edge of its good region, whose neighbours collide, then scores below one in its middle: the
ratio r = p~(S | h, P) / p(S | P) of the paper's Eq. (4) ranks grasps by their margin to failure, where the exact
ratio is nearly flat over the good region (at most log(0.99 / 0.9) = 0.1 nats between a 90 % and a 99 % grasp: the
bound in docs/training.md). The jitter is a training-time data augmentation only: the posterior, its sampler and
its MAP (Eq. (1)) are the paper's, on whatever the members learned.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from bayesgrasp_core.manifolds import angle_to_circle, circle_mul

__all__ = ["PoseJitter", "jitter_poses"]


@dataclass(frozen=True)
class PoseJitter:
    position_m: float = 0.0
    """standard deviation of the jitter on each of x, y, z (metres); 0: none"""
    yaw_rad: float = 0.0
    """standard deviation of the jitter on the yaw psi (radians); 0: none"""

    def __post_init__(self) -> None:
        for name in ("position_m", "yaw_rad"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0.0:
                raise ValueError(f"pose jitter {name} must be finite and >= 0, got {value}")

    @property
    def active(self) -> bool:
        return self.position_m > 0.0 or self.yaw_rad > 0.0


def jitter_poses(grasp_h: np.ndarray, jitter: PoseJitter, rng: np.random.Generator) -> np.ndarray:
    """grasp_h (..., 5) = (x, y, z, cos psi, sin psi) jittered as the module docstring says; a new float32 array (the
    input untouched). With an inactive jitter the input itself is returned."""
    if not jitter.active:
        return grasp_h
    out = np.array(grasp_h, dtype=np.float32, copy=True)
    out[..., :3] += rng.normal(0.0, jitter.position_m, out[..., :3].shape).astype(np.float32)
    turn = torch.from_numpy(rng.normal(0.0, jitter.yaw_rad, out.shape[:-1]).astype(np.float32))
    out[..., 3:] = circle_mul(torch.from_numpy(out[..., 3:]), angle_to_circle(turn)).numpy()
    return out
