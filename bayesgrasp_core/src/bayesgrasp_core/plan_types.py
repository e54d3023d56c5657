r"""The settings and the result of :func:`bayesgrasp_core.posterior.plan`: :class:`PlanConfig`, :class:`PlanResult`.

The ranking of the candidates (beyond the paper). The paper takes the MAP of

.. math:: \log \hat p(h \mid S{=}1, o{=}1, P) = \log r(S{=}1 \mid h, P) + \log p(o{=}1 \mid x, P)

as the grasp. Here every candidate (the MAP, the gHMC samples, the prior samples) is also scored by

.. math:: s(h) = \log \hat p(h \mid S{=}1, o{=}1, P) - \lambda \max_{p \in V(h)} p(o{=}1 \mid p, P),

where :math:`V(h)` is the hand's swept volume from the pre-grasp down to the grasp (two fingers and the palm,
:mod:`bayesgrasp_core.approach_occupancy`) and :math:`p(o{=}1 \mid p, P)` the occupancy network of the paper's
position prior (Sec. III, "Priors") on the same feature planes. The ratio sees the scene through a small grid around
the jaws; most failures of the MAP on packed scenes are fingers or the palm coming down on the target or a
neighbour, which the occupancy over the whole swept volume sees better (docs/benchmarks.md, "Ranking the
candidates by their approach"). With :math:`\lambda = 0` the ranking is the paper's and the best grasp is the MAP;
with :math:`\lambda > 0` the best grasp is the candidate of highest :math:`s(h)`.

With a miss weight :math:`\mu > 0` the score also pays for a grasp that would close on air:

.. math:: s(h) = \log \hat p(h \mid S{=}1, o{=}1, P) - \lambda \max_{p \in V(h)} p(o{=}1 \mid p, P)
          - \mu \bigl(1 - \max_{p \in C(h)} p(o{=}1 \mid p, P)\bigr),

where :math:`C(h)` is the region between the open fingers at the grasp
(:func:`bayesgrasp_core.approach_occupancy.closing_occupancy`). The swept-volume term alone favours candidates in
empty space, and as a scene empties more of them close on nothing.

The approach gate (``approach_gate`` :math:`\tau`, session 22) keeps the ranking's order but moves every candidate
whose swept volume's occupancy exceeds :math:`\tau` behind those that do not: among the K candidates of highest
score, the best grasp is the first with :math:`\max_{p \in V(h)} p(o{=}1 \mid p, P) \le \tau` (the first of
them when none is). Unlike a weight it never trades a free candidate's rank against another free one's, and it looks
no further than the K the answer holds (docs/training.md, "The occupancy gate").

The unseen-side check (``hidden_side``, session 25; :class:`bayesgrasp_core.approach.UnseenSideCheck`) is geometric:
the object cloud continued a few centimetres behind itself, away from the camera, stands for the far side a single
view does not show. The candidates then include every end point of the MAP ascent, and those whose approach hits the
continued cloud rank behind the others: the best grasp is the candidate of highest score among the free ones (the
first when none is free).

Choosing by success odds (``choose_by = "success_odds"``, session 28). Each ratio member has two heads,
:math:`f_s(h, P) = \log p(S{=}s \mid h, P) / p(S{=}s \mid P)` at the NRE optimum; the posterior reads
:math:`f_1` only. Their difference is the log odds of success against the scene's base rate, where the prior cancels:

.. math:: \tfrac1K \textstyle\sum_k f_1^k - f_0^k = \log \frac{p(h \mid S{=}1, P)}{p(h \mid S{=}0, P)}
          = \operatorname{logit} p(S{=}1 \mid h, P) - \operatorname{logit} p(S{=}1 \mid P).

The MAP maximises :math:`f_1 + \log p(o{=}1 \mid x, P)`: the most probable grasp among the successful ones, which
weighs a grasp's success by the prior's density, and the ascent climbs wherever :math:`f_1` overrates a grasp (the
optimiser's curse of a learned score). :math:`f_0` at its end points is a second opinion the ascent did not optimise;
the best grasp is then the end point of highest odds. :math:`\sigma(\text{odds})` is the success probability at a
base rate of 1/2 (:attr:`PlanResult.success_probability_map`; docs/training.md, "Both heads of the ratio", for how
well it predicts the executed grasps).

``choose_by = "success_odds_sampled"`` (session 29) takes the best odds among the end points and the candidates the
plan sampled (the gHMC samples, or the prior samples without posterior sampling): among a scene's good candidates a
true :math:`f_1` differs by :math:`\log(0.99 / 0.9) \approx 0.1` nats between 90 % and 99 % success, the prior's term
as much, while the odds differ by 2.4 (docs/training.md, "Why the posterior's mode cannot order good grasps"); it is
what infer_node serves since session 30. ``choose_by = "success_odds_ascended"`` (session 30, a candidate) adds the
points an ascent of the odds reaches from the best of those candidates (:mod:`bayesgrasp_core.odds_ascent`); the
odds a maximisation reads are then no longer a second opinion, so the climb keeps the prior's term as a barrier.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bayesgrasp_core.approach import HandGeometry, HiddenSide, UnseenSideCheck
from bayesgrasp_core.approach_occupancy import OccupancyCheckConfig
from bayesgrasp_core.odds_ascent import OddsAscentConfig
from bayesgrasp_core.optim import MAPConfig
from bayesgrasp_core.perception import CloudConfig
from bayesgrasp_core.samplers import GHMCConfig

__all__ = ["APPROACH_GATE", "APPROACH_WEIGHT", "CHOICES", "ODDS_CHOICES", "OCCUPANCY_RANKING_WEIGHT", "MISS_WEIGHT",
           "PRIORS", "SAMPLED_ODDS_CHOICES", "SERVED_CHOICE", "SERVED_TABLE_SCALE", "PlanConfig", "PlanResult",
           "absolute_success_probability"]

PRIORS = ("occupancy", "uniform")
CHOICES = ("posterior", "success_odds", "success_odds_sampled", "success_odds_ascended")
"""``PlanConfig.choose_by``: the best grasp by the posterior (the paper's MAP), by the ratio's success odds among the
MAP ascent's end points, by them among the end points and the plan's samples, or among those and the points an
ascent of the odds reaches from the best of them (see the module docstring, :mod:`bayesgrasp_core.odds_ascent`)."""
ODDS_CHOICES = ("success_odds", "success_odds_sampled", "success_odds_ascended")
SAMPLED_ODDS_CHOICES = ("success_odds_sampled", "success_odds_ascended")
"""The choices that score the plan's samples by their odds too."""
"""The choices that read the ratio's two heads and rank alone."""
SERVED_CHOICE = "success_odds_sampled"
"""What infer_node serves (its ``choose_by`` parameter's default) since 2026-12-24 (session 30): the ratio's success
odds among the MAP ascent's end points and the plan's samples (the gHMC samples, else the prior samples), ahead of
the end points alone (``success_odds``, served in session 28) on 400 packed and 200 pile development rounds and level
or ahead on the report's scenes (docs/training.md, "Success odds among more candidates"). A PlanConfig keeps the
paper's choice unless given another: the benchmark's ``full`` is the paper's method."""
SERVED_TABLE_SCALE = True
"""Whether infer_node and segmentation_node undo each frame's depth scale, read off the table (their
``table_depth_scale`` parameter's default), since 2026-12-25 (session 40): on the report's 200 packed scenes the
paper's MAP on the corrected clouds, ``full_table_scale``, 92.3 % success against ``full``'s 83.3 %, and the served
choice ``full_margin_ghmc_table_scale`` ahead of ``full_margin_ghmc`` likewise (docs/benchmarks.md, "The depth
scale undone, on the report's scenes"). A CloudConfig keeps the raw depth unless given a TableScaleConfig: the
benchmark's ``full`` is the paper's pipeline."""
OCCUPANCY_RANKING_WEIGHT = 100.0
"""The lambda of the occupancy ranking (the benchmark's ``full_occupancy`` row), chosen on development scenes for
the weights shipped until 2026-12-17 and served with them (docs/benchmarks.md, "Ranking the candidates by their
approach")."""
APPROACH_WEIGHT = 0.0
"""The serving lambda: 0, the paper's ranking (the MAP first), since 2026-12-17. On the weights shipped since then
the occupancy ranking loses to the MAP in clutter removal on development scenes (docs/benchmarks.md, "Ranking the
candidates by their approach")."""
MISS_WEIGHT = 0.0
"""The serving mu of the miss term (see the module docstring)."""
APPROACH_GATE = 0.1
"""The tau of the gated methods (``full_gated``): chosen offline on development data (docs/training.md, "The
occupancy gate"); a PlanConfig has no gate unless given one."""


@dataclass
class PlanConfig:
    """Inference settings (defaults serve the cell on a 2-core CPU)."""

    cloud: CloudConfig = field(default_factory=CloudConfig)
    prior_chains: int = 32
    """Chains of the box HMC on the occupancy (their final states are the prior samples)."""
    prior_hmc: GHMCConfig = field(default_factory=lambda: GHMCConfig(step_size=0.004, num_steps=5,
                                                                     num_transitions=10, burn_in=9, thin=1))
    """10 transitions; 5 (burn-in 4) save ~40 ms here but the packed benchmark's ``full`` dropped from 49 % to 43 %
    grasp success with 15 MAP iterations (intervals overlapping; docs/latency.md), so the default stays."""
    posterior_chains: int = 32
    """gHMC chains, started from prior samples; 0 skips the posterior sampling (the MAP needs none)."""
    posterior_hmc: GHMCConfig = field(default_factory=lambda: GHMCConfig(step_size=0.1, num_steps=5,
                                                                         num_transitions=20, burn_in=10, thin=1,
                                                                         prior_in_kicks=True))
    map_starts: int = 8
    """Starts of the MAP ascent: the prior samples of highest posterior density."""
    map: MAPConfig = field(default_factory=lambda: MAPConfig(max_iters=20, initial_step=1e-2))
    position_scale_m: float = 0.02
    """gHMC and the MAP ascent run on h' = (x / scale, q): the metric on R^3 x S^1 that makes a unit step move the
    TCP by `scale` metres and the yaw by one radian (Algorithm 1 uses one step size and identity mass for both)."""
    table_height_m: float = 0.05
    min_height_above_table_m: float = 0.005
    """The position box of h starts this far above the table (the TCP never goes into it)."""
    prior: str = "occupancy"
    """"occupancy": p(x | o=1, P) as the paper; "uniform": p(x) uniform on the box (an ablation: the prior's samples
    are then uniform in the box and log p(o=1 | x, P) leaves the posterior)."""
    use_ratio: bool = True
    """False drops the ratio from the posterior (an ablation: "prior only")."""
    approach_weight: float = APPROACH_WEIGHT
    """lambda of the candidates' ranking score log p^ - lambda x (the swept volume's occupancy), nats per unit of
    probability (see the module docstring); 0 ranks by log p^ alone and keeps the MAP as the best grasp, as the paper
    does."""
    miss_weight: float = MISS_WEIGHT
    """mu of the ranking score's miss term, mu x (1 - the closing region's occupancy), nats per unit of probability
    (see the module docstring); 0 leaves it out."""
    approach_gate: float | None = None
    """tau of the approach gate, a probability in (0, 1) (see the module docstring); None: no gate."""
    approach_check: OccupancyCheckConfig = field(default_factory=OccupancyCheckConfig)
    """The grids of the swept volume and of the closing region the ranking reads."""
    hidden_side: HiddenSide | None = None
    """The unseen-side check: how far the object cloud is continued behind itself (see the module docstring);
    None: off. It needs the camera's optical centre (plan() has it; plan_points() needs its viewpoint_S)."""
    hand: HandGeometry = field(default_factory=HandGeometry)
    """The hand the unseen-side check sweeps."""
    choose_by: str = "posterior"
    """Which candidate is the best grasp (``CHOICES``): "posterior", the MAP (the paper's; with a weight, a gate or
    the unseen-side check, the first of the ranking); "success_odds", the end point of the MAP ascent of highest
    success odds, mean_k (f_1 - f_0) of the ratio's two heads (see the module docstring); "success_odds_sampled",
    the candidate of highest odds among those end points and the plan's samples (the gHMC samples, else the prior
    samples); "success_odds_ascended", among those and the points the odds ascent (``odds_ascent``) climbs to from
    the best of them. All three rank alone (no weight, gate or unseen-side check beside them)."""
    odds_ascent: OddsAscentConfig = field(default_factory=OddsAscentConfig)
    """The odds ascent of ``choose_by = "success_odds_ascended"`` (:mod:`bayesgrasp_core.odds_ascent`)."""
    analytic_gradients: bool = True
    """HMC and the MAP ascent take the log density's gradient from :mod:`bayesgrasp_core.density_grad` (reverse
    mode written out, the same gradient to float rounding, several times faster at these batch sizes) where the
    weights fit it; False: from autograd (the reference)."""
    seed: int = 0

    def __post_init__(self) -> None:
        if self.prior not in PRIORS:
            raise ValueError(f"prior must be one of {PRIORS}, got {self.prior!r}")
        if not (math.isfinite(self.approach_weight) and self.approach_weight >= 0.0):
            raise ValueError(f"approach_weight must be finite and >= 0, got {self.approach_weight}")
        if not (math.isfinite(self.miss_weight) and self.miss_weight >= 0.0):
            raise ValueError(f"miss_weight must be finite and >= 0, got {self.miss_weight}")
        if self.approach_gate is not None and not 0.0 < self.approach_gate < 1.0:
            raise ValueError(f"approach_gate must lie in (0, 1) (None: no gate), got {self.approach_gate}")
        if self.choose_by not in CHOICES:
            raise ValueError(f"choose_by must be one of {CHOICES}, got {self.choose_by!r}")
        ranked = self.approach_weight > 0.0 or self.miss_weight > 0.0 or self.approach_gate is not None
        if self.choose_by in ODDS_CHOICES and (ranked or self.hidden_side is not None):
            raise ValueError(f"choose_by {self.choose_by!r} ranks alone: set approach_weight and miss_weight to 0, "
                             "no approach_gate and no hidden_side, or choose_by 'posterior' to rank with them")
        if self.choose_by in ODDS_CHOICES and not self.use_ratio:
            raise ValueError(f"choose_by {self.choose_by!r} reads the ratio's heads: it needs use_ratio")

    @property
    def checks_approach(self) -> bool:
        """Whether plan() reads the occupancy of the candidates' swept volumes (a weight or a gate needs it)."""
        return self.approach_weight > 0.0 or self.approach_gate is not None

    def samples_per_chain(self) -> int:
        """Posterior samples each gHMC chain keeps (its transitions after the burn-in, at least 1)."""
        return max(1, self.posterior_hmc.num_transitions - self.posterior_hmc.burn_in)

    def set_num_samples(self, num_samples: int) -> None:
        """Run enough gHMC chains for at least num_samples posterior samples (0: no posterior sampling)."""
        if num_samples < 0:
            raise ValueError(f"num_samples must be >= 0, got {num_samples}")
        self.posterior_chains = math.ceil(num_samples / self.samples_per_chain())


def absolute_success_probability(logits: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """P(S = 1 | h, P) from a member's two heads (..., 2) = (f_0, f_1) at the NRE optimum, where
    e^{f_1} = a / b and e^{f_0} = (1 - a) / (1 - b) with b = P(S = 1 | P) the scene's base rate: b = (1 - e^{f_0}) /
    (e^{f_1} - e^{f_0}) clipped into [0, 1], a = b e^{f_1} clipped into [0, 1]; 1/2 where |f_1 - f_0| < eps (the
    heads say nothing of b). Shape (...)."""
    e0, e1 = np.exp(logits[..., 0]), np.exp(logits[..., 1])
    gap = e1 - e0
    informative = np.abs(logits[..., 1] - logits[..., 0]) >= eps
    base = np.clip((1.0 - e0) / np.where(informative, gap, 1.0), 0.0, 1.0)
    return np.where(informative, np.clip(base * e1, 0.0, 1.0), 0.5)


@dataclass
class PlanResult:
    """The outcome of plan(): the MAP grasp h* (5,) = (x, y, z, cos, sin) in S, its scores, posterior samples
    (N, 5) best first with their log posteriors (N,) and log ratios (N,) (N = 0 without posterior sampling), the prior
    samples (P, 5) with their log posteriors and log ratios (P,), and per-stage wall times (ms; ``frame_to_map`` is the
    sum of the stages up to the MAP).

    The approach check (``approach_weight`` > 0 or an ``approach_gate`` in the config, see the module docstring): the
    maximum occupancy in the hand's swept volume of the MAP, of every posterior sample (N,) and of every prior sample
    (P,), and the weight and the gate the candidates are ranked with. Without the check the occupancies are zeros, the
    weight is 0 and the gate None. The same for the miss term (``miss_weight`` > 0): the closing region's maximum
    occupancy of each and the weight."""

    h_map: np.ndarray
    log_posterior_map: float
    log_ratio_map: float
    log_prior_map: float
    samples: np.ndarray
    sample_log_posterior: np.ndarray
    sample_log_ratio: np.ndarray
    prior_samples: np.ndarray
    prior_log_posterior: np.ndarray
    prior_log_ratio: np.ndarray
    num_object_points: int
    timings_ms: dict[str, float]
    acceptance_rate: float
    approach_weight: float = 0.0
    approach_occupancy_map: float = 0.0
    sample_approach_occupancy: np.ndarray = field(default_factory=lambda: np.zeros(0))
    prior_approach_occupancy: np.ndarray = field(default_factory=lambda: np.zeros(0))
    miss_weight: float = 0.0
    closing_occupancy_map: float = 0.0
    sample_closing_occupancy: np.ndarray = field(default_factory=lambda: np.zeros(0))
    prior_closing_occupancy: np.ndarray = field(default_factory=lambda: np.zeros(0))
    approach_gate: float | None = None
    map_modes: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))
    """The end point of every start of the MAP ascent (M, 5), best first: the first is ``h_map`` (M = map_starts)."""
    map_mode_log_posterior: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Their log posteriors (M,), -inf where the density was not finite."""
    map_mode_log_ratio: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Their ensemble log ratios (M,)."""
    map_mode_approach_occupancy: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Their swept volumes' and closing regions' occupancies (M,) (zeros without the approach check / miss term)."""
    map_mode_closing_occupancy: np.ndarray = field(default_factory=lambda: np.zeros(0))
    hidden_check: UnseenSideCheck | None = None
    """The unseen-side check the candidates are ranked with (the config's ``hidden_side``); None: none."""
    choose_by: str = "posterior"
    """The config's ``choose_by``: which candidate :func:`bayesgrasp_core.candidates.ranked_rows` makes the best."""
    map_mode_member_logits: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    """Each ratio member's (f_0, f_1) = log r(S = s | h, P) at every end point of the MAP ascent (K, M, 2), the MAP
    first (K = 0 without the ratio)."""
    sampled_success_margins: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """mean_k (f_1 - f_0) at each candidate the plan sampled (the posterior samples (N,) in their order, or without
    posterior sampling the prior samples (P,)); computed for ``SAMPLED_ODDS_CHOICES`` only, empty otherwise."""
    ascended: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))
    """The points the odds ascent climbed to (A, 5) (``choose_by = "success_odds_ascended"``; empty otherwise), with
    their log posteriors, log ratios and log odds mean_k (f_1 - f_0), each (A,)."""
    ascended_log_posterior: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ascended_log_ratio: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ascended_success_margins: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def member_logits_map(self) -> np.ndarray:
        """Each ratio member's (f_0, f_1) at the MAP (K, 2) (K = 0 without the ratio)."""
        if self.map_mode_member_logits.shape[0] == 0:
            return np.zeros((0, 2))
        return self.map_mode_member_logits[:, 0]

    def map_mode_success_margins(self) -> np.ndarray:
        """mean_k (f_1 - f_0) at every end point of the MAP ascent (M,): the ensemble's log odds of success there
        against the scene's base rate; the prior cancels (log p(h | S=1) - log p(h | S=0) = f_1 - f_0)."""
        f = self.map_mode_member_logits
        return (f[..., 1] - f[..., 0]).mean(axis=0) if f.shape[0] else np.zeros(len(self.map_modes))

    @property
    def success_probability_map(self) -> float:
        """The ensemble's P(S = 1 | h*, P) at the MAP, sigmoid(mean_k (f_1 - f_0)): f_1 - f_0 is the log odds of
        success against the scene's own base rate, taken here at 1/2 (the training trials' share of successes);
        nan without the ratio."""
        if len(self.member_logits_map) == 0:
            return float("nan")
        return 1.0 / (1.0 + math.exp(-float(self.map_mode_success_margins()[0])))

    @property
    def absolute_success_probability_map(self) -> float:
        """The ensemble's P(S = 1 | h*, P) at the MAP with the scene's base rate b = P(S = 1 | P) solved from both
        heads, the members' mean: at the NRE optimum e^{f_1} = a / b and e^{f_0} = (1 - a) / (1 - b), so
        b = (1 - e^{f_0}) / (e^{f_1} - e^{f_0}) and a = b e^{f_1} (each clipped into [0, 1]; a member with
        f_1 = f_0 says nothing of b and gives a = 1/2). nan without the ratio."""
        if len(self.member_logits_map) == 0:
            return float("nan")
        return float(np.mean(absolute_success_probability(self.member_logits_map)))

    def candidates(self) -> np.ndarray:
        """The MAP, then the posterior samples best first: (1 + N, 5)."""
        return np.vstack([self.h_map[None], self.samples])

    def candidate_log_ratios(self) -> np.ndarray:
        """The ensemble log ratio of each of :meth:`candidates`: (1 + N,)."""
        return np.concatenate([[self.log_ratio_map], self.sample_log_ratio])
