r"""The methods of the clutter-removal benchmark: the learned policies (:func:`bayesgrasp_core.posterior.plan` with one
thing changed), the baselines and the cell's ceiling, by name (:func:`make_policy`).

Methods (the learned ones are :func:`bayesgrasp_core.posterior.plan` with one thing changed):

* ``full``: occupancy prior + ensemble of 6 ratios + MAP by Riemannian ascent (the paper's method; like every
  method but ``full_occupancy``, with ``approach_weight = 0``: the paper's ranking);
* ``full_autograd``: ``full`` with autograd's gradients in HMC and the MAP ascent
  (``PlanConfig.analytic_gradients = False``) instead of :mod:`bayesgrasp_core.density_grad`'s: the same method to
  float rounding, the reference that the hand-written gradient is checked against on the benchmark; a candidate
  method;
* ``uniform_prior``: p(x) uniform on the box instead of p(x | o=1, P) (samples uniform, no occupancy term);
* ``prior_only``: no ratio: the MAP of the occupancy prior alone (yaw stays where its start drew it);
* ``one_ratio``: the first ensemble member instead of the six;
* ``best_sample``: the gHMC sample of highest posterior density instead of the MAP;
* ``full_likeliest``: the full method's candidates (the MAP and the gHMC samples), the one of highest ensemble log
  ratio, the prior left out of the choice (it still drew the candidates); not the paper's, which executes the
  posterior's mode. A candidate method: measured on development seeds (docs/training.md, "Wider planes and wider
  members"), not in the report's default list;
* ``full_robust``: the full method's candidates (the MAP and the gHMC samples), the one of highest robust score
  (the members' lower estimate averaged over small pose errors, :mod:`bayesgrasp_core.decision`); not the paper's;
* ``full_checked``: the full method's candidates (the MAP, then the gHMC samples best first), the first whose
  top-down approach is free in the observed points (:mod:`bayesgrasp_core.approach`; the MAP when none is): what
  the ROS cell's planner does with the arm, not part of the paper's method;
* ``full_hidden``: as ``full_checked``, the swept volume against the object cloud plan() encoded and its
  continuation behind itself, away from the camera (:func:`bayesgrasp_core.approach.continue_behind`: every object
  assumed to extend at least :class:`~bayesgrasp_core.approach.HiddenSide` ``depth_m`` beyond what the view saw); a
  candidate method;
* ``full_hidden_modes``: what infer_node serves with ``hidden_side_m`` > 0 and no posterior samples: plan() with
  the unseen-side check (``PlanConfig.hidden_side``), the best of :func:`bayesgrasp_core.candidates.ranked_rows`
  over ``DEFAULT_MAX_CANDIDATES`` (the MAP ascent's end points, then prior samples, by log posterior; the first whose
  approach is free of the object cloud continued behind itself), so that it needs no posterior sampling (the MAP's
  latency); a candidate method;
* ``full_hidden_margin``: as ``full_hidden_modes`` with the fingers' inner faces ``FINGER_MARGIN_M`` further in for
  the check (``PlanConfig.hand``): a point of the seen or continued cloud that close inside a finger also blocks; a
  candidate method;
* ``full_gated_hidden``: as ``full_hidden_modes`` with the occupancy gate too (``SCREEN_GATE``): the candidates free
  of both first, so the best is the MAP ascent's first end point (by log posterior) whose swept volume's occupancy is
  at most tau and whose approach misses the continued cloud, where one is; infer_node's ``approach_gate`` and
  ``hidden_side_m`` together; a candidate method;
* ``full_gated``: the full method's ranked candidates (the MAP and the gHMC samples by log posterior, the first
  ``GATE_CANDIDATES`` of :func:`bayesgrasp_core.candidates.ranked_rows`), the first whose swept volume's occupancy
  (the occupancy network's maximum over the hand's swept volume, :mod:`bayesgrasp_core.approach_occupancy`) is at
  most :data:`~bayesgrasp_core.plan_types.APPROACH_GATE` (``PlanConfig.approach_gate``; the first of them when none
  is); not the paper's; a candidate method;
* ``full_slid``: the MAP slid away from the camera along its closing axis as far as the seen front allows, when the
  hand closes near the line of sight (:func:`bayesgrasp_core.approach_slide.slide_from_view`, the frame's points);
  a candidate method;
* ``full_memory``: ``full`` that remembers its round's failed grasps (the harness tells it each outcome): the best
  of the MAP ascent's end points, then of the prior samples, by log posterior, farther than ``MEMORY_RADIUS_M`` or
  ``MEMORY_YAW_RAD`` from every grasp that failed earlier in the round (the MAP when none is), so that a view the
  failure left unchanged does not get the same grasp again; a candidate method;
* ``full_margin``: ``full`` choosing among the MAP ascent's end points by both heads of the ratio
  (``PlanConfig.choose_by = "success_odds"``, :func:`bayesgrasp_core.candidates.success_odds_choice`): the one of
  highest mean_k (f_1 - f_0), the ensemble's log odds of success there, log p(h | S=1, P) - log p(h | S=0, P) (the
  prior cancels), instead of the highest log posterior f_1 + log p(o=1 | x, P) (the paper's MAP); the ascent
  maximised f_1, so f_0 is a second opinion it did not optimise; what infer_node served from 2026-12-24 (session 28)
  to 2026-12-24 (session 30), ``choose_by`` ``success_odds``; not the paper's;
* ``full_margin_prior``: ``full_margin`` choosing among the MAP ascent's end points and the prior's samples (the
  occupancy HMC's, yaw uniform), each by its success odds (``PlanConfig.choose_by = "success_odds_sampled"``
  without posterior sampling: the MAP's latency); a candidate method;
* ``full_margin_ghmc``: the same among the end points and the gHMC samples (with posterior sampling, the 320 samples
  the cell asks for); what infer_node served in sessions 30-39, ``choose_by`` ``success_odds_sampled`` (since then
  on corrected clouds); not the paper's;
* ``full_margin_ascent``: ``full_margin_ghmc`` with the points an ascent of the odds climbs to from the best 8 of
  those candidates among them (``choose_by = "success_odds_ascended"``, :mod:`bayesgrasp_core.odds_ascent`); a
  candidate method;
* ``full_true_mask``: NOT a method but a diagnostic that cheats: ``full`` on the simulator's object mask instead of
  the U-Net's (what the models were trained on: the data engine's clouds come from the true mask), so that the
  difference to ``full`` is what the segmentation costs;
* ``full_floor``: ``full`` on an object cloud without the points at most ``FLOOR_MARGIN_M`` above the table (the
  table pixels the U-Net's mask lets through, ``CloudConfig.floor_z_S_m``); a candidate method;
* ``full_occupancy``: the occupancy ranking (what infer_node served until 2026-12-17; it serves ``full``'s ranking
  since): the full method's candidates (the MAP and the gHMC samples) ranked by log posterior minus
  ``OCCUPANCY_RANKING_WEIGHT`` (lambda = 100) x the occupancy network's maximum in the hand's swept volume
  (:mod:`bayesgrasp_core.plan_types`), the first of them; not part of the paper's method;
* ``full_table_scale``, ``full_margin_ghmc_table_scale``, ``uniform_prior_table_scale``, ``prior_only_table_scale``,
  ``one_ratio_table_scale``: each method without the suffix with every frame's depth scale read off the table and
  undone before the cloud is cut (``CloudConfig.table_scale``, :mod:`bayesgrasp_core.depth_scale`): a perception
  step beyond the paper, whose Sec. II-A back-projects the raw depth; the simulator's noise scales each frame's
  depth by ~3 % (docs/benchmarks.md, "The depth scale undone, on the report's scenes");
  ``full_margin_ghmc_table_scale`` is what infer_node serves since 2026-12-25 (session 40);
* ``random``, ``heuristic``: the baselines of :mod:`sim_bridge.sim.policies`;
* ``oracle``: NOT a method but the cell's ceiling, an upper bound that cheats (:mod:`sim_bridge.sim.oracle`: it
  simulates up to 96 proposals on a snapshot of the true state and executes the first that succeeds).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from bayesgrasp_core.approach import HandGeometry, HiddenSide, approach_blocked, continue_behind
from bayesgrasp_core.approach_slide import ViewSlide, slide_from_view
from bayesgrasp_core.candidates import DEFAULT_MAX_CANDIDATES, ranked_rows
from bayesgrasp_core.decision import robust_choice
from bayesgrasp_core.depth_scale import TableScaleConfig
from bayesgrasp_core.models.ratio import RatioEnsemble
from bayesgrasp_core.multiview import CameraFrame, plan_frames
from bayesgrasp_core.perception import CloudConfig, PerceptionError, depth_to_cloud_S
from bayesgrasp_core.posterior import GraspModels, GraspPosterior, PlanConfig, PlanResult, camera_centre_S, plan
from bayesgrasp_core.plan_types import APPROACH_GATE, OCCUPANCY_RANKING_WEIGHT
from sim_bridge.sim.oracle import OracleConfig, OraclePolicy
from sim_bridge.sim.policies import Grasp, HeuristicPolicy, Observation, Policy, RandomPolicy, observation_cloud_S

__all__ = ["CANDIDATE_METHODS", "DEFAULT_METHODS", "FINGER_MARGIN_M", "FLOOR_MARGIN_M", "GATE_CANDIDATES", "METHODS",
           "MODEL_FREE_METHODS", "SCREEN_GATE", "TABLE_SCALE_SUFFIX", "UPPER_BOUNDS", "PosteriorPolicy", "make_policy"]

TABLE_SCALE_SUFFIX = "_table_scale"
"""A method's name with this suffix: the method on clouds with each frame's depth scale undone."""
TABLE_SCALE_BASES = ("full", "full_margin_ghmc", "uniform_prior", "prior_only", "one_ratio")
METHODS = ("full", "full_margin_ghmc", "full_margin", "full_checked", "full_robust", "full_occupancy", "full_likeliest",
           "full_hidden", "full_hidden_modes", "full_hidden_margin", "full_gated_hidden", "full_gated", "full_true_mask",
           "full_floor", "full_slid", "full_memory", "full_margin_prior", "full_margin_ascent", "full_autograd",
           "uniform_prior", "prior_only", "one_ratio", "best_sample",
           *(m + TABLE_SCALE_SUFFIX for m in TABLE_SCALE_BASES), "random", "heuristic", "oracle")
CANDIDATE_METHODS: tuple[str, ...] = ("full_likeliest", "full_hidden", "full_hidden_modes", "full_hidden_margin",
                                      "full_gated_hidden", "full_gated", "full_true_mask", "full_floor", "full_slid",
                                      "full_memory", "full_margin_prior", "full_margin_ascent", "full_autograd")
"""Methods measured on development seeds but not yet on a report's range: runnable by name (``--methods``), left out
of the report's default list until a report has measured them."""
DEFAULT_METHODS = tuple(m for m in METHODS if m not in CANDIDATE_METHODS)
"""The report's and the benchmark's default packed methods."""
MODEL_FREE_METHODS = ("random", "heuristic", "oracle")
"""Methods whose policy does not take the learned models (:func:`make_policy` ignores them): their rounds do not
depend on the weights, so their runs record no fingerprint (:mod:`sim_bridge.sim.run_records`)."""
GATE_CANDIDATES = 10
"""How many of the ranked candidates ``full_gated`` looks at (the offline study's top 10, docs/training.md)."""
SCREEN_GATE = 0.05
"""The tau of ``full_gated_hidden``: the best "tau or hidden" row of the offline gate study on the U-Net's clouds
(development data; docs/training.md, "The occupancy gate")."""
FINGER_MARGIN_M = 0.005
"""How far inside the open fingers' inner faces ``full_hidden_margin`` also counts a point as blocking (metres): the
depth noise's scale, against collisions with the target's seen side."""
FLOOR_MARGIN_M = 0.003
"""How far above the table ``full_floor`` drops the object cloud's points (metres)."""
MEMORY_RADIUS_M = 0.02
"""``full_memory``: a candidate this close (metres) to a failed grasp's position, at a yaw within ``MEMORY_YAW_RAD`` of
it (the hand is symmetric: modulo pi), repeats that grasp (on the development scenes `full`'s grasps that repeated
the failure just before them succeeded in 41 % of 27, those after another failure in 73 % of 109:
docs/benchmarks/objects_left_occ.json)."""
MEMORY_YAW_RAD = math.radians(30.0)
UPPER_BOUNDS = ("oracle",)
"""Rows that are not methods: the cell's ceiling, which reads the simulator (sim_bridge.sim.oracle)."""


def map_scores(result: PlanResult) -> dict[str, float]:
    """What the posterior said of its MAP (the run record's ``info``, whichever candidate the method executes): the
    ensemble's log ratios of success (f_1) and failure (f_0), the log prior, the success probability against a base
    rate of 1/2 and with the scene's base rate solved from both heads (:attr:`PlanResult.success_probability_map`,
    :attr:`PlanResult.absolute_success_probability_map`), the members' spread of f_1 - f_0 (nan without the ratio)
    and the object points seen."""
    margins = result.member_logits_map[:, 1] - result.member_logits_map[:, 0]
    return {"map_log_ratio": result.log_ratio_map, "map_log_prior": result.log_prior_map,
            "map_p_success": result.success_probability_map,
            "map_p_absolute": result.absolute_success_probability_map,
            "map_log_ratio_failure": float(np.mean(result.member_logits_map[:, 0])) if len(margins) else float("nan"),
            "map_margin_std": float(np.std(margins)) if len(margins) else float("nan"),
            "object_points": float(result.num_object_points)}


class PosteriorPolicy:
    """plan() on the observation; the MAP, the best gHMC sample, or the first free candidate ("checked"; "hidden":
    free of the points continued behind themselves) as the grasp; None when no object is seen."""

    PICKS = ("map", "best_sample", "checked", "robust", "ranked", "likeliest", "hidden", "slid", "memory")

    def __init__(self, models: GraspModels, config: PlanConfig, pick: str = "map",
                 hand: HandGeometry | None = None, hidden: HiddenSide | None = None, true_mask: bool = False) -> None:
        if pick not in self.PICKS:
            raise ValueError(f"pick must be one of {self.PICKS}, got {pick!r}")
        self.hand = hand if hand is not None else HandGeometry()
        self.hidden = hidden if hidden is not None else HiddenSide()
        self.slide = ViewSlide()
        self.models, self.config, self.pick, self.true_mask = models, config, pick, true_mask
        self.plan_ms: list[float] = []
        self.failed: list[Grasp] = []  # pick "memory": this round's failed grasps

    def start_round(self) -> None:
        """The harness starts a round: forget the previous round's failures."""
        self.failed = []

    def record_outcome(self, grasp: Grasp, success: bool) -> None:
        """The harness executed grasp: remember it when it failed."""
        if not success:
            self.failed.append(grasp)

    def __call__(self, observation: Observation) -> Grasp | None:
        t0 = time.perf_counter()
        if self.true_mask and observation.true_mask is None:
            raise ValueError("full_true_mask needs the simulator's object mask (Observation.true_mask)")
        if self.true_mask and observation.other_views:
            raise ValueError("full_true_mask reads one frame's simulator mask: run it without extra views")
        try:
            if observation.other_views:  # several cameras: the posterior on their pooled cloud
                frames = [CameraFrame(observation.depth_m, observation.K, observation.T_WC), *observation.other_views]
                result = plan_frames(frames, observation.workspace.T_WS, self.models, self.config)
            else:
                result = plan(observation.depth_m, observation.K, observation.T_WC, observation.workspace.T_WS,
                              self.models, self.config, mask=observation.true_mask if self.true_mask else None)
        except PerceptionError:
            return None
        finally:
            self.plan_ms.append(1000.0 * (time.perf_counter() - t0))
        if self.pick == "best_sample":
            h = result.samples[0]
        elif self.pick in ("checked", "hidden"):
            h = self._first_free(observation, result.candidates(), behind=self.pick == "hidden")
        elif self.pick == "robust":
            h = self._most_robust(observation, result.candidates())
        elif self.pick == "ranked":
            h = self._top_ranked(result)
        elif self.pick == "likeliest":
            h = self._likeliest(result)
        elif self.pick == "slid":
            h = self._slid(observation, result.h_map)
        elif self.pick == "memory":
            h = self._not_failed(result)
        else:
            h = result.h_map
        return Grasp(np.asarray(h[:3], dtype=np.float64), float(math.atan2(h[4], h[3])), map_scores(result))

    def _most_robust(self, observation: Observation, candidates: np.ndarray) -> np.ndarray:
        """The candidate (C, 5) of highest robust score (bayesgrasp_core.decision) on the same object cloud."""
        posterior = GraspPosterior(self.models, self._object_cloud_S(observation), self.config,
                                   camera_centre_S(observation.T_WC, observation.workspace.T_WS))
        best, _ = robust_choice(posterior, candidates)
        return candidates[best]

    @staticmethod
    def _top_ranked(result: PlanResult) -> np.ndarray:
        """The first of the ranked candidates (:func:`bayesgrasp_core.candidates.ranked_rows`: by log p^ minus the
        plan's approach_weight x the swept volume's occupancy; with the plan's approach gate, the first free one of
        the first ``GATE_CANDIDATES``; with its unseen-side check, the first free one of the answer infer_node gives
        by default, ``DEFAULT_MAX_CANDIDATES``; choosing by success odds, the MAP ascent's end point of highest
        odds)."""
        # without a gate or a check the best is the MAP or the sample of highest score: one of the first 2
        count = (DEFAULT_MAX_CANDIDATES if result.hidden_check is not None else
                 GATE_CANDIDATES if result.approach_gate is not None else 2)
        best, _ = ranked_rows(result, count)
        return np.asarray(best.h, dtype=np.float64)

    @staticmethod
    def _likeliest(result: PlanResult) -> np.ndarray:
        """The candidate (5,) of highest ensemble log ratio among the MAP and the gHMC samples (the MAP wins ties)."""
        return result.candidates()[int(np.argmax(result.candidate_log_ratios()))]

    def _not_failed(self, result: PlanResult) -> np.ndarray:
        """The first of the MAP ascent's end points, then of the prior samples by log posterior (5,), that repeats
        none of this round's failed grasps; the MAP when every one does."""
        order = np.argsort(-result.prior_log_posterior, kind="stable")
        candidates = np.concatenate([result.map_modes, result.prior_samples[order]])
        if not self.failed:
            return candidates[0]
        yaw = np.arctan2(candidates[:, 4], candidates[:, 3])
        repeats = np.zeros(len(candidates), dtype=bool)
        for grasp in self.failed:
            repeats |= repeats_grasp(candidates[:, :3], yaw, grasp)
        free = np.flatnonzero(~repeats)
        return candidates[free[0] if len(free) else 0]

    def _slid(self, observation: Observation, h: np.ndarray) -> np.ndarray:
        """The grasp (5,) with its position slid away from the camera as far as the frame's points allow."""
        x_S = slide_from_view(observation_cloud_S(observation), h[:3], float(math.atan2(h[4], h[3])),
                              camera_centre_S(observation.T_WC, observation.workspace.T_WS),
                              observation.workspace.table_height_S_m, self.slide, self.hand)
        return np.concatenate([x_S, h[3:]])

    def _object_cloud_S(self, observation: Observation) -> np.ndarray:
        """The object cloud (N, 3) in S that plan() encoded (same segmenter, same cloud settings)."""
        mask = self.models.segmenter.mask(observation.depth_m)
        points_S, _ = depth_to_cloud_S(observation.depth_m, mask, observation.K, observation.T_WC,
                                       observation.workspace.T_WS, self.config.cloud)
        return points_S

    def _first_free(self, observation: Observation, candidates: np.ndarray, behind: bool = False) -> np.ndarray:
        """The first candidate (C, 5) whose approach is free in the frame's points (with behind: in the object cloud
        plan() encoded and its continuation away from the camera); the first when none is."""
        table_z = observation.workspace.table_height_S_m
        if behind:
            camera_S = camera_centre_S(observation.T_WC, observation.workspace.T_WS)
            points_S = continue_behind(self._object_cloud_S(observation), camera_S, table_z, self.hidden, self.hand)
        else:
            points_S = observation_cloud_S(observation)
        blocked = approach_blocked(points_S, candidates[:, :3], np.arctan2(candidates[:, 4], candidates[:, 3]),
                                   table_z, self.hand)
        free = np.flatnonzero(~blocked)
        return candidates[free[0] if len(free) else 0]


def repeats_grasp(x_S: np.ndarray, yaw_rad: np.ndarray, grasp: Grasp, radius_m: float = MEMORY_RADIUS_M,
                  yaw_tolerance_rad: float = MEMORY_YAW_RAD) -> np.ndarray:
    """(N,) bool: whether the grasps at x_S (N, 3) metres, yaw_rad (N,) repeat grasp: within radius_m of its position
    at a yaw within yaw_tolerance_rad of its own, modulo pi (the hand is symmetric)."""
    near = np.linalg.norm(np.asarray(x_S) - grasp.x_S, axis=-1) <= radius_m
    turn = np.abs(np.remainder(np.asarray(yaw_rad) - grasp.yaw_rad + math.pi / 2, math.pi) - math.pi / 2)
    return near & (turn <= yaw_tolerance_rad)


def make_policy(method: str, models: GraspModels | None, seed: int = 0) -> Policy:
    """The policy of a method name (see the module docstring); models may be None for ``MODEL_FREE_METHODS``."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; one of {METHODS}")
    if method in MODEL_FREE_METHODS:
        return _model_free_policy(method, seed)
    if models is None:
        raise ValueError(f"method {method!r} needs the learned models")
    if method.endswith(TABLE_SCALE_SUFFIX):
        policy = make_policy(method.removesuffix(TABLE_SCALE_SUFFIX), models, seed)
        table = TableScaleConfig(table_height_S_m=policy.config.table_height_m)
        policy.config = replace(policy.config, cloud=replace(policy.config.cloud, table_scale=table))
        return policy
    paper = PlanConfig(approach_weight=0.0, seed=seed)  # the paper's ranking: by log posterior, the MAP first
    map_only = replace(paper, posterior_chains=0)  # the MAP needs no gHMC samples
    if method == "full":
        return PosteriorPolicy(models, map_only)
    if method == "full_autograd":
        return PosteriorPolicy(models, replace(map_only, analytic_gradients=False))
    if method == "full_floor":
        floor = CloudConfig(floor_z_S_m=paper.table_height_m + FLOOR_MARGIN_M)
        return PosteriorPolicy(models, replace(map_only, cloud=floor))
    if method == "full_true_mask":
        return PosteriorPolicy(models, map_only, true_mask=True)
    if method == "uniform_prior":
        return PosteriorPolicy(models, replace(map_only, prior="uniform"))
    if method == "prior_only":
        return PosteriorPolicy(models, replace(map_only, use_ratio=False))
    if method == "one_ratio":
        one = GraspModels(models.segmenter, models.occupancy, RatioEnsemble([models.ratio.members[0]]))
        return PosteriorPolicy(one, map_only)
    if method == "best_sample":
        return PosteriorPolicy(models, paper, pick="best_sample")
    if method == "full_checked":
        return PosteriorPolicy(models, paper, pick="checked")
    if method == "full_hidden":
        return PosteriorPolicy(models, paper, pick="hidden")
    if method == "full_hidden_modes":
        return PosteriorPolicy(models, replace(map_only, hidden_side=HiddenSide()), pick="ranked")
    if method == "full_hidden_margin":
        hand = HandGeometry(opening_m=HandGeometry.opening_m - 2.0 * FINGER_MARGIN_M,  # the outer faces stay
                            finger_thickness_m=HandGeometry.finger_thickness_m + FINGER_MARGIN_M)
        return PosteriorPolicy(models, replace(map_only, hidden_side=HiddenSide(), hand=hand), pick="ranked")
    if method == "full_gated_hidden":
        return PosteriorPolicy(models, replace(map_only, approach_gate=SCREEN_GATE, hidden_side=HiddenSide()),
                               pick="ranked")
    if method == "full_memory":
        return PosteriorPolicy(models, map_only, pick="memory")
    if method == "full_margin":
        return PosteriorPolicy(models, replace(map_only, choose_by="success_odds"), pick="ranked")
    if method == "full_margin_prior":
        return PosteriorPolicy(models, replace(map_only, choose_by="success_odds_sampled"), pick="ranked")
    if method == "full_margin_ghmc":
        return PosteriorPolicy(models, replace(paper, choose_by="success_odds_sampled"), pick="ranked")
    if method == "full_margin_ascent":
        return PosteriorPolicy(models, replace(paper, choose_by="success_odds_ascended"), pick="ranked")
    if method == "full_slid":
        return PosteriorPolicy(models, map_only, pick="slid")
    if method == "full_robust":
        return PosteriorPolicy(models, paper, pick="robust")
    if method == "full_likeliest":
        return PosteriorPolicy(models, paper, pick="likeliest")
    if method == "full_gated":
        return PosteriorPolicy(models, replace(paper, approach_gate=APPROACH_GATE), pick="ranked")
    if method == "full_occupancy":
        return PosteriorPolicy(models, PlanConfig(seed=seed, approach_weight=OCCUPANCY_RANKING_WEIGHT), pick="ranked")
    raise AssertionError(f"{method!r} is in METHODS but has no policy here")


def _model_free_policy(method: str, seed: int) -> Policy:
    """The policies of ``MODEL_FREE_METHODS``: none reads the learned models."""
    if method == "random":
        return RandomPolicy(seed)
    if method == "heuristic":
        return HeuristicPolicy()
    return OraclePolicy(OracleConfig(seed=seed))
