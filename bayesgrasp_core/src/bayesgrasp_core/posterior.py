r"""The grasp posterior of one observation and ``plan()``: depth frame -> MAP grasp, posterior samples, scores.

Following the seed paper (Eqs. 3-4, Sec. III and "Grasp inference pipeline"):

.. math::
   \log \hat p(h \mid S{=}1, o{=}1, P) = \underbrace{\tfrac1K \textstyle\sum_k \log r_k(S{=}1 \mid h, P)}_{\text{ratio ensemble}}
   + \underbrace{\log \sigma(f_{occ}(x, P))}_{\log p(o=1 \mid x, P)} + \text{const},

with :math:`p(x)` uniform on the workspace box and :math:`q` uniform on :math:`\mathbb{S}^1` (constants).

* Prior samples: :math:`x \sim p(x \mid o{=}1, P) \propto p(o{=}1 \mid x, P)\,\mathbb{1}_{box}(x)` by HMC in the box
  (:func:`bayesgrasp_core.samplers.hmc_box`), chains started uniformly in the cloud's bounding box; :math:`q`
  uniform.
* Posterior samples: likelihood-free geodesic HMC (Algorithm 1) on :math:`\mathbb{R}^3 \times \mathbb{S}^1`
  started from prior samples; kicks use the ratio's gradient (and, by ``prior_in_kicks``, the prior's).
* MAP: Riemannian gradient ascent, multi-start from the best prior samples (it needs no gHMC, so the frame-to-MAP
  path is segmentation, cloud, encoding, prior sampling and the ascent; the gHMC samples come after it).

The occupancy planes are computed once per observation and reused by every evaluation; the ratio ensemble's heads
run fused (:mod:`bayesgrasp_core.fused_ensemble`), and log r and log p(o=1) share one pass where both are needed.
:func:`plan_points` is :func:`plan` from an object cloud already in S (segmentation_node's).

Candidates (the MAP, the gHMC samples, the prior samples) carry the occupancy of the hand's swept volume, which ranks
them beyond the paper when ``PlanConfig.approach_weight`` > 0 (:mod:`bayesgrasp_core.plan_types`,
:mod:`bayesgrasp_core.candidates`).

The trained parts and their weight files are :mod:`bayesgrasp_core.grasp_models` (re-exported here).

Ablations (``PlanConfig.prior = "uniform"``, ``PlanConfig.use_ratio = False``) replace a term by a constant and keep
everything else, so the benchmark compares like with like; ``posterior_chains = 0`` skips the gHMC samples.
"""

from __future__ import annotations

import math
import time

import numpy as np
import torch
from torch import Tensor
from torch.nn import functional as F

from bayesgrasp_core.approach import UnseenSideCheck
from bayesgrasp_core.approach_occupancy import candidate_occupancies
from bayesgrasp_core.density_grad import PosteriorGradient
from bayesgrasp_core.frames import camera_centre_S
from bayesgrasp_core.fused_ensemble import ensemble_log_ratio
from bayesgrasp_core.grasp_models import (DEFAULT_WEIGHTS_DIR, DIGEST_OMITS_DEFAULTS, GraspModels, Segmenter,
                                          SegmenterConfig, WeightsError)
from bayesgrasp_core.manifolds import Euclidean, grasp_manifold
from bayesgrasp_core.models.convonet import Planes
from bayesgrasp_core.models.depth_view import DepthView
from bayesgrasp_core.odds_ascent import AscendedCandidates, ascend_odds, mean_margins, success_margins
from bayesgrasp_core.optim import riemannian_gradient_ascent
from bayesgrasp_core.perception import EmptyMaskError, depth_to_cloud_S
from bayesgrasp_core.plan_types import SAMPLED_ODDS_CHOICES, PlanConfig, PlanResult, PRIORS
from bayesgrasp_core.samplers import DensityWithGradient, LogDensity, geodesic_hmc, hmc_box

__all__ = ["SegmenterConfig", "Segmenter", "GraspModels", "PlanConfig", "PlanResult", "GraspPosterior", "plan",
           "plan_points", "camera_centre_S", "chain_starts", "stopwatch", "DIGEST_OMITS_DEFAULTS",
           "WeightsError", "DEFAULT_WEIGHTS_DIR", "PRIORS"]  # the models: grasp_models; PlanConfig ...: plan_types

class GraspPosterior:
    """log p^(h | S=1, o=1, P) for one cloud, with its gradient on R^3 x S^1 (planes cached)."""

    def __init__(self, models: GraspModels, points_S: np.ndarray | Tensor, config: PlanConfig | None = None,
                 viewpoint_S: np.ndarray | Tensor | None = None, depth: DepthView | None = None,
                 ray_origins_S: np.ndarray | Tensor | None = None) -> None:
        """points_S (N, 3) in S, metres; viewpoint_S (3,), where the cloud was seen from (the camera's optical
        centre in S), needed by weights that read the view (:attr:`GraspModels.reads_view`); depth, the frame it
        came from (:meth:`GraspModels.depth_view`), needed by weights that read it (:attr:`GraspModels.reads_depth`);
        ray_origins_S (N, 3), each point's camera centre when the cloud was fused from several views
        (:mod:`bayesgrasp_core.multiview`; viewpoint_S is then the first view's)."""
        self.models = models
        self.config = cfg = config if config is not None else PlanConfig()
        self.dtype = next(models.occupancy.parameters()).dtype
        pts = torch.as_tensor(points_S, dtype=self.dtype)[None]
        self.points_S = pts[0]
        if viewpoint_S is None and models.reads_view:
            raise ValueError("these weights read the view (view_inputs): give the cloud's viewpoint_S (plan() takes "
                             "it from T_WC)")
        if depth is None and models.reads_depth:
            raise ValueError("these weights read the depth frame (depth_inputs): plan() on the frame, or give the "
                             "frame's view (GraspModels.depth_view)")
        view = None if viewpoint_S is None else torch.as_tensor(viewpoint_S, dtype=self.dtype).reshape(1, 3)
        with torch.no_grad():
            origins = None if ray_origins_S is None else torch.as_tensor(ray_origins_S, dtype=self.dtype)[None]
            self.planes: Planes = models.occupancy.encode(pts, view, origins).with_depth(depth)
        size = models.occupancy.config.workspace_size_m
        self.lower = torch.tensor([0.0, 0.0, cfg.table_height_m + cfg.min_height_above_table_m], dtype=self.dtype)
        self.upper = torch.full((3,), size, dtype=self.dtype)
        self.manifold = grasp_manifold(self.lower, self.upper, "S1")
        self.scale = cfg.position_scale_m
        self.scaled_manifold = grasp_manifold(self.lower / self.scale, self.upper / self.scale, "S1")
        self.gradient = PosteriorGradient.of(models, self.planes) if cfg.analytic_gradients else None
        """The hand-written gradient (:mod:`bayesgrasp_core.density_grad`), None: autograd."""

    def to_scaled(self, h: Tensor) -> Tensor:
        """h (..., 5) -> h' = (x / scale, q)."""
        return torch.cat([h[..., :3] / self.scale, h[..., 3:]], dim=-1)

    def from_scaled(self, h_scaled: Tensor) -> Tensor:
        """h' (..., 5) -> h = (scale x', q)."""
        return torch.cat([h_scaled[..., :3] * self.scale, h_scaled[..., 3:]], dim=-1)

    def _batch(self, x: Tensor) -> Tensor:
        return x.reshape(1, -1, x.shape[-1])

    @staticmethod
    def _zero(h: Tensor) -> Tensor:
        """A constant 0 of shape h.shape[:-1] that keeps h's autograd graph (the ablations' constant terms)."""
        return 0.0 * h[..., 0]

    def log_prior(self, h: Tensor) -> Tensor:
        """log p(o=1 | x, P) for h (..., 5) or x (..., 3) (0 with the uniform prior); shape (...)."""
        x = h[..., :3]
        if self.config.prior == "uniform":
            return self._zero(x)
        logits = self.models.occupancy.decode(self.planes, self._batch(x))
        return F.logsigmoid(logits).reshape(x.shape[:-1])

    def log_ratio(self, h: Tensor) -> Tensor:
        """Ensemble log r(S=1 | h, P) for h (..., 5) (0 without the ratio); shape (...)."""
        if not self.config.use_ratio:
            return self._zero(h)
        hb = self._batch(h)
        psi = self.models.occupancy.point_features(self.planes, hb[..., :3])
        return ensemble_log_ratio(self.models.ratio, self.planes, psi, hb).reshape(h.shape[:-1])

    def log_terms(self, h: Tensor) -> tuple[Tensor, Tensor]:
        """(log r, log p(o=1 | x, P)) for h (..., 5) in one pass (the terms share the point features); each (...)."""
        if self.config.prior == "uniform" or not self.config.use_ratio:
            return self.log_ratio(h), self.log_prior(h)
        hb = self._batch(h)
        psi = self.models.occupancy.point_features(self.planes, hb[..., :3])
        log_r = ensemble_log_ratio(self.models.ratio, self.planes, psi, hb)
        log_p = F.logsigmoid(self.models.occupancy.decode(self.planes, hb[..., :3], psi))
        return log_r.reshape(h.shape[:-1]), log_p.reshape(h.shape[:-1])

    def member_logits(self, h: Tensor) -> Tensor:
        """Every ratio member's (f_0, f_1) = (log r(S=0 | h, P), log r(S=1 | h, P)) for h (..., 5): (K, ..., 2);
        (0, ..., 2) without the ratio (the ablation ``use_ratio = False``)."""
        if not self.config.use_ratio:
            return torch.zeros((0, *h.shape[:-1], 2), dtype=self.dtype)
        hb = self._batch(h)
        psi = self.models.occupancy.point_features(self.planes, hb[..., :3])
        f = self.models.ratio.member_logits(self.planes, psi, hb)
        return f.reshape(f.shape[0], *h.shape[:-1], 2)

    def log_posterior(self, h: Tensor) -> Tensor:
        """log p^ up to a constant for h (..., 5); shape (...)."""
        log_r, log_p = self.log_terms(h)
        return log_r + log_p

    def prior_density(self) -> LogDensity:
        """log p(o=1 | x, P) of positions (C, 3) for the prior's HMC, with the hand-written gradient where there is
        one."""
        if self.gradient is None or self.config.prior == "uniform":
            return self.log_prior
        return DensityWithGradient(self.log_prior, self.gradient.log_prior)

    def scaled_posterior_density(self) -> LogDensity:
        """log p^ on the scaled coordinates h' (C, 5) (gHMC and the MAP ascent), with the hand-written gradient
        where there is one: d/dx' = scale d/dx."""
        def log_density(h_scaled: Tensor) -> Tensor:
            return self.log_posterior(self.from_scaled(h_scaled))

        cfg = self.config
        if self.gradient is None or not self.gradient.covers_posterior or cfg.prior == "uniform" or not cfg.use_ratio:
            return log_density

        def value_and_grad(h_scaled: Tensor) -> tuple[Tensor, Tensor]:
            value, grad = self.gradient.log_posterior(self.from_scaled(h_scaled))
            return value, torch.cat([grad[..., :3] * self.scale, grad[..., 3:]], dim=-1)

        return DensityWithGradient(log_density, value_and_grad)

    def sample_prior(self, num_chains: int, generator: torch.Generator) -> Tensor:
        """Prior samples h (num_chains, 5): x by box HMC on the occupancy (uniform in the box with the uniform
        prior), q uniform."""
        cfg = self.config
        if cfg.prior == "uniform":
            x = Euclidean(3, self.lower, self.upper).random_uniform(num_chains, generator=generator, dtype=self.dtype)
        else:
            lo = torch.maximum(self.points_S.min(0).values, self.lower)
            hi = torch.minimum(self.points_S.max(0).values, self.upper)
            hi = torch.maximum(hi, lo + 1e-3)
            x0 = Euclidean(3, lo, hi).random_uniform(num_chains, generator=generator, dtype=self.dtype)
            x = hmc_box(x0, self.prior_density(), self.lower, self.upper, cfg.prior_hmc, generator).final
        theta = 2.0 * math.pi * torch.rand(num_chains, generator=generator, dtype=self.dtype)
        return torch.cat([x, torch.cos(theta)[:, None], torch.sin(theta)[:, None]], dim=-1)

    def sample_posterior(self, h0: Tensor, generator: torch.Generator) -> tuple[Tensor, Tensor, float]:
        """gHMC (on the scaled coordinates) from h0 (C, 5): kept samples (S*C, 5), their log posteriors, acceptance."""
        cfg = self.config
        if cfg.posterior_hmc.prior_in_kicks:  # kicks and test both on log r + log p: one pass shares the features
            res = geodesic_hmc(self.scaled_manifold, self.to_scaled(h0), self.scaled_posterior_density(), None,
                               cfg.posterior_hmc, generator)
        else:
            res = geodesic_hmc(self.scaled_manifold, self.to_scaled(h0),
                               lambda hs: self.log_ratio(self.from_scaled(hs)),
                               lambda hs: self.log_prior(self.from_scaled(hs)), cfg.posterior_hmc, generator)
        return self.from_scaled(res.flat()), res.log_target.reshape(-1), float(res.acceptance_rate.mean())

    def map_estimate(self, starts: Tensor) -> tuple[Tensor, float]:
        """Riemannian gradient ascent (scaled coordinates) from starts (C, 5): the MAP h (5,) and its log posterior."""
        modes, log_post = self.map_modes(starts)
        return modes[0], float(log_post[0])

    def map_modes(self, starts: Tensor) -> tuple[Tensor, Tensor]:
        """Riemannian gradient ascent (scaled coordinates) from starts (C, 5): every start's end point (C, 5), best
        first (the first is the MAP; a start whose density is not finite comes last), and their log posteriors (C,)."""
        res = riemannian_gradient_ascent(self.scaled_manifold, self.to_scaled(starts),
                                         self.scaled_posterior_density(), self.config.map)
        value = torch.where(torch.isfinite(res.log_density), res.log_density, torch.full_like(res.log_density,
                                                                                             -torch.inf))
        order = torch.argsort(value, descending=True, stable=True)
        return self.from_scaled(res.h[order]).detach(), value[order].detach()


def stopwatch(timings: dict[str, float]):  # noqa: ANN202 - lap(name): the ms since the previous lap into timings
    last = [time.perf_counter()]

    def lap(name: str) -> None:
        now = time.perf_counter()
        timings[name], last[0] = 1000.0 * (now - last[0]), now

    return lap


def chain_starts(h_prior: Tensor, chains: int) -> Tensor:
    """The first `chains` prior samples (cycled when there are fewer), (chains, 5)."""
    index = torch.arange(chains) % len(h_prior)
    return h_prior[index]


def plan(depth_m: np.ndarray, K: np.ndarray, T_WC: np.ndarray, T_WS: np.ndarray, models: GraspModels,
         config: PlanConfig | None = None, mask: np.ndarray | None = None) -> PlanResult:
    """Depth frame -> MAP grasp and posterior samples (see the module docstring).

    Args:
        depth_m: (H, W) metric depth (0 / NaN = no reading).
        K: (3, 3) intrinsics; T_WC: (4, 4) camera pose in W; T_WS: (4, 4) workspace pose in W.
        models: the trained models.
        config: inference settings.
        mask: an object mask (H, W) to use instead of the segmenter's (tests, ablations).

    Raises:
        EmptyMaskError: no object in the workspace; InsufficientPointsError, InvalidFrameError: a bad frame.
    """
    cfg = config if config is not None else PlanConfig()
    timings: dict[str, float] = {}
    lap = stopwatch(timings)

    if mask is None:
        mask = models.segmenter.mask(depth_m)
    lap("segmentation")
    if not mask.any():
        raise EmptyMaskError("the segmentation found no object (empty workspace)")
    points, n_valid = depth_to_cloud_S(depth_m, mask, K, T_WC, T_WS, cfg.cloud)
    lap("cloud")
    return plan_points(points, models, cfg, n_valid, timings, camera_centre_S(T_WC, T_WS),
                       models.depth_view(depth_m, K, T_WC, T_WS))


def plan_points(points_S: np.ndarray, models: GraspModels, config: PlanConfig | None = None,
                num_object_points: int | None = None, timings: dict[str, float] | None = None,
                viewpoint_S: np.ndarray | None = None, depth: DepthView | None = None,
                ray_origins_S: np.ndarray | None = None) -> PlanResult:
    """Object cloud -> MAP grasp and posterior samples: :func:`plan` after its cloud stage (for a cloud already in
    S, e.g. segmentation_node's ``/bayesgrasp/object_points``).

    Args:
        points_S: (N, 3) object points in the workspace frame, metres (N >= 1; plan() passes cfg.cloud.num_points).
        num_object_points: the valid object points the cloud came from (N when None).
        timings: stages already timed (ms), continued here.
        viewpoint_S: (3,) the camera's optical centre in S (metres), for weights that read the view and for the
            unseen-side check (``hidden_side``: a ValueError without it).
        depth: the frame the cloud came from (:meth:`GraspModels.depth_view`), for weights that read it.
        ray_origins_S: (N, 3) each point's camera centre in S, for a cloud fused from several views
            (:func:`bayesgrasp_core.multiview.plan_frames`).
    """
    cfg = config if config is not None else PlanConfig()
    timings = {} if timings is None else timings
    lap = stopwatch(timings)

    if cfg.hidden_side is not None and viewpoint_S is None:
        raise ValueError("the unseen-side check (PlanConfig.hidden_side) needs the camera's optical centre "
                         "(viewpoint_S)")
    n_valid = len(points_S) if num_object_points is None else num_object_points
    post = GraspPosterior(models, points_S, cfg, viewpoint_S, depth, ray_origins_S)
    lap("encoding")
    g = torch.Generator().manual_seed(cfg.seed)
    h_prior = post.sample_prior(cfg.prior_chains, g)
    with torch.no_grad():
        prior_log_ratio, prior_log_prior = post.log_terms(h_prior)
        prior_log_post = prior_log_ratio + prior_log_prior
    lap("prior_sampling")
    starts = h_prior[torch.argsort(prior_log_post, descending=True)[: cfg.map_starts]]
    map_modes, map_mode_log_post = post.map_modes(starts)
    h_map, lp_map = map_modes[0], float(map_mode_log_post[0])
    lap("map")
    timings["frame_to_map"] = sum(timings.values())
    if cfg.posterior_chains > 0:
        samples, log_post, acceptance = post.sample_posterior(chain_starts(h_prior, cfg.posterior_chains), g)
    else:
        samples, log_post, acceptance = h_prior[:0], prior_log_post[:0], float("nan")
    lap("posterior_sampling")
    order = torch.argsort(log_post, descending=True)
    samples = samples[order]
    n, n_prior = len(samples), len(h_prior)
    with torch.no_grad():  # the samples' and the ascent's end points' terms in one batch; the MAP is end point 0
        log_r, log_p = post.log_terms(torch.cat([samples, map_modes]))
        mode_member_logits = post.member_logits(map_modes)
        sampled_margins = torch.zeros(0)
        if cfg.choose_by in SAMPLED_ODDS_CHOICES:  # the heads at the candidates ranked_rows takes after the modes
            sampled_margins = success_margins(post, samples if n > 0 else h_prior)
    ascended = None
    if cfg.choose_by == "success_odds_ascended":  # the odds climbed from the best of the end points and the samples
        ascended = ascend_odds(post, torch.cat([map_modes, samples if n > 0 else h_prior]),
                               torch.cat([mean_margins(mode_member_logits), sampled_margins]), cfg.odds_ascent)
        lap("odds_ascent")
    lr_map, lpr_map, sample_log_ratio = float(log_r[n]), float(log_p[n]), log_r[:n]
    h_all = torch.cat([samples, h_prior, map_modes]).detach().numpy().astype(np.float64)
    occ, closing = candidate_occupancies(models.occupancy, post.planes, h_all, cfg.table_height_m, cfg.approach_check,
                                         approach=cfg.checks_approach, closing=cfg.miss_weight > 0.0)
    modes = slice(n + n_prior, None)
    hidden_check = (None if cfg.hidden_side is None else
                    UnseenSideCheck.of_cloud(points_S, viewpoint_S, cfg.table_height_m, cfg.hidden_side, cfg.hand))
    lap("approach_check")
    return PlanResult(
        h_map=h_map.numpy().astype(np.float64), log_posterior_map=lp_map, log_ratio_map=lr_map,
        log_prior_map=lpr_map, samples=samples.numpy(), sample_log_posterior=log_post[order].numpy(),
        sample_log_ratio=sample_log_ratio.numpy(),
        prior_samples=h_prior.numpy(), prior_log_posterior=prior_log_post.numpy(),
        prior_log_ratio=prior_log_ratio.numpy(), num_object_points=n_valid, timings_ms=timings,
        acceptance_rate=acceptance, approach_weight=cfg.approach_weight, approach_occupancy_map=float(occ[modes][0]),
        sample_approach_occupancy=occ[:n], prior_approach_occupancy=occ[n:modes.start],
        miss_weight=cfg.miss_weight, closing_occupancy_map=float(closing[modes][0]), sample_closing_occupancy=closing[:n],
        prior_closing_occupancy=closing[n:modes.start], approach_gate=cfg.approach_gate,
        map_modes=map_modes.numpy().astype(np.float64), map_mode_log_posterior=map_mode_log_post.numpy(),
        map_mode_log_ratio=log_r[n:].numpy(), map_mode_approach_occupancy=occ[modes],
        map_mode_closing_occupancy=closing[modes], hidden_check=hidden_check,
        map_mode_member_logits=mode_member_logits.numpy().astype(np.float64), choose_by=cfg.choose_by,
        sampled_success_margins=sampled_margins.numpy().astype(np.float64),
        **({} if ascended is None else _ascended_fields(ascended)))


def _ascended_fields(ascended: AscendedCandidates) -> dict[str, np.ndarray]:
    """PlanResult's fields of the odds ascent's points."""
    return {"ascended": ascended.h.numpy().astype(np.float64),
            "ascended_log_posterior": ascended.log_posterior.numpy().astype(np.float64),
            "ascended_log_ratio": ascended.log_ratio.numpy().astype(np.float64),
            "ascended_success_margins": ascended.success_margins.numpy().astype(np.float64)}
