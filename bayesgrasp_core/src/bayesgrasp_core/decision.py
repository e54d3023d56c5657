r"""A robust decision among the posterior's candidates: the grasp that stays good under small errors and that the
ratio members agree on (issue 11, "robust decisions"; beyond the paper, which executes the MAP).

The MAP maximises :math:`\log \hat p(h) = \frac1K \sum_k \log r_k(h) + \log p(o{=}1 \mid x)`. A sharp maximum
(one member's overconfident bump, a ridge the camera noise moves by a millimetre) makes the executed grasp flip with
the noise. The robust score of a candidate h averages the ensemble's *lower* estimate over a small neighbourhood
:math:`N(h)` of perturbations the execution and the camera cause:

.. math::
   s(h) = \frac{1}{|N|} \sum_{h' \in N(h)} \Big( \overline{\log r}(h') - \beta\, \mathrm{sd}_k \log r_k(h') \Big)
          + \log p(o{=}1 \mid x, P),

with :math:`\overline{\log r}` and :math:`\mathrm{sd}_k` the mean and standard deviation over the K members, and
:math:`N(h)` = h itself, h moved by :math:`\pm\delta_x` along the closing axis and along the finger axis, and h
turned by :math:`\pm\delta_\theta` (7 points). The candidate of highest s is executed. The candidates are the MAP
and the gHMC samples of one :func:`bayesgrasp_core.posterior.plan` call, so the decision costs one batched
evaluation of the ensemble on ``7 * (1 + samples)`` points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.nn import functional as F

from bayesgrasp_core.posterior import GraspPosterior

__all__ = ["RobustConfig", "neighbourhood", "robust_scores", "robust_choice"]


@dataclass
class RobustConfig:
    """The neighbourhood and the disagreement penalty of the robust score."""

    position_m: float = 0.005
    """delta_x: the TCP moved this far along the closing axis and along the finger axis (metres)."""
    yaw_rad: float = 0.1
    """delta_theta: the yaw turned this much either way (radians)."""
    disagreement_weight: float = 1.0
    """beta: how many member standard deviations of log r are subtracted."""

    def __post_init__(self) -> None:
        if self.position_m < 0 or self.yaw_rad < 0 or self.disagreement_weight < 0:
            raise ValueError("position_m, yaw_rad and disagreement_weight must be >= 0")


def neighbourhood(h: np.ndarray, config: RobustConfig) -> np.ndarray:
    """The 7 perturbed grasps of each h (N, 5) = (x, y, z, cos, sin) in S: shape (N, 7, 5), index 0 = h itself.

    The closing axis of yaw theta is (sin, -cos, 0) in S and the finger axis (cos, sin, 0) (R_SE = Rz Rx(pi)).
    """
    h = np.atleast_2d(np.asarray(h, dtype=np.float64))
    theta = np.arctan2(h[:, 4], h[:, 3])
    closing = np.stack([np.sin(theta), -np.cos(theta), np.zeros_like(theta)], axis=-1)
    finger = np.stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)], axis=-1)
    d = config.position_m
    offsets = [np.zeros_like(closing), d * closing, -d * closing, d * finger, -d * finger]
    out = [np.concatenate([h[:, :3] + o, h[:, 3:]], axis=-1) for o in offsets]
    for turn in (config.yaw_rad, -config.yaw_rad):
        t = theta + turn
        out.append(np.concatenate([h[:, :3], np.cos(t)[:, None], np.sin(t)[:, None]], axis=-1))
    return np.stack(out, axis=1)


def robust_scores(posterior: GraspPosterior, candidates: np.ndarray, config: RobustConfig | None = None) -> np.ndarray:
    """s(h) of the module docstring for candidates (N, 5) in S; shape (N,). Perturbed positions are clipped into the
    posterior's box."""
    cfg = config if config is not None else RobustConfig()
    hood = neighbourhood(candidates, cfg)  # (N, 7, 5)
    n, m, _ = hood.shape
    h = torch.as_tensor(hood.reshape(1, n * m, 5), dtype=posterior.dtype)
    h = torch.cat([torch.maximum(torch.minimum(h[..., :3], posterior.upper), posterior.lower), h[..., 3:]], dim=-1)
    models = posterior.models
    with torch.no_grad():
        psi = models.occupancy.point_features(posterior.planes, h[..., :3])
        members = models.ratio.member_log_ratios(posterior.planes, psi, h)[:, 0]  # (K, N * 7)
        lower = members.mean(0) - cfg.disagreement_weight * (members.std(0) if len(members) > 1 else 0.0)
        centre = h.reshape(n, m, 5)[:, 0][None]
        log_prior = F.logsigmoid(models.occupancy.decode(posterior.planes, centre[..., :3]))[0]
        if posterior.config.prior == "uniform":
            log_prior = torch.zeros_like(log_prior)
    return (lower.reshape(n, m).mean(1) + log_prior).numpy().astype(np.float64)


def robust_choice(posterior: GraspPosterior, candidates: np.ndarray,
                  config: RobustConfig | None = None) -> tuple[int, np.ndarray]:
    """Index of the candidate (N, 5) with the highest robust score, and all scores (N,)."""
    scores = robust_scores(posterior, candidates, config)
    return int(np.argmax(scores)), scores
