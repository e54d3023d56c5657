"""Scenes as a model's own clutter removal leaves them: the states its later grasps meet (issue 11).

A policy trained on the states of fresh scenes is then run on the states its own earlier grasps make (DAgger, Ross
et al. 2011, trains on the second). On 400 development packed rounds the paper's MAP (``full``, round 13's soup)
succeeds in 82-87 % of its grasps with two to five objects left and in 77 % on a round's last object, while on a lone
test object placed fresh it succeeds in 83 %: the last object of a round is harder than an object alone
(docs/training.md, "Rolled-out scenes"). Every earlier training scene was placed fresh, the sparse ones too.

:func:`advance` plays, on a scene just built and settled, k grasps of the paper's MAP (``method = "full"`` of
:mod:`sim_bridge.sim.methods`, from the weights ``RolloutConfig.weights``) with the benchmark's rules
(:func:`sim_bridge.sim.harness.run_round`): one noisy frame from a view at ``polar_rad`` from the vertical and an
azimuth drawn per scene, the grasp executed by the free hand, a held object removed, the world settled for
``settle_s`` and objects that left the workspace dropped; it stops early on an empty scene, on no grasp, or after
``max_consecutive_failures`` failures in a row. k ~ U{min_grasps, ..., max_grasps}, drawn (with the azimuth and the
policy's seed) from a generator of the scene seed's own stream, so a scene is still made again from its seed alone.
The data engine then observes and labels the state left (``DataConfig.rollout``; ``--rollout-grasps``,
``--rollout-min-grasps``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim_bridge.sim.geometry import CameraIntrinsics, camera_pose_on_sphere
from sim_bridge.sim.gripper import FrankaHand, GripperConfig
from sim_bridge.sim.harness import SETTLE_AFTER_GRASP_S, play_grasp
from sim_bridge.sim.policies import Observation
from sim_bridge.sim.world import NoiseConfig, SimWorld

__all__ = ["ROLLOUT_STREAM", "RolloutConfig", "RolloutRecord", "advance"]

ROLLOUT_STREAM = 2
"""Second word of the seed of the generator that draws a scene's rollout (k, the view's azimuth, the policy's seed);
``datagen.OBJECT_COUNT_STREAM`` is 1."""


@dataclass
class RolloutConfig:
    """How far each scene is played before it is labelled (``max_grasps = 0``: fresh scenes, as before)."""

    max_grasps: int = 0
    """k, the grasps played on a scene, is drawn uniformly in [min_grasps, max_grasps]."""
    min_grasps: int = 0
    """The fewest grasps drawn: k >= min_grasps (> 0 leans the data towards a round's last objects)."""
    weights: str | None = None
    """Weights directory of the model whose MAP plays the grasps (needed when ``max_grasps > 0``)."""
    method: str = "full"
    """The benchmark method that plays them (:data:`sim_bridge.sim.methods.METHODS`): the paper's MAP by default."""
    camera_radius_m: float = 0.6
    polar_rad: float = math.pi / 3
    """The view the rollout plans on: the benchmark's polar angle; the azimuth is drawn per scene."""
    max_consecutive_failures: int = 2
    settle_s: float = SETTLE_AFTER_GRASP_S
    """The settling after each grasp (the harness's)."""

    def __post_init__(self) -> None:
        if self.max_grasps < 0:
            raise ValueError(f"max_grasps must be >= 0, got {self.max_grasps}")
        if not 0 <= self.min_grasps <= self.max_grasps:
            raise ValueError(f"need 0 <= min_grasps <= max_grasps, got min_grasps = {self.min_grasps}, "
                             f"max_grasps = {self.max_grasps}")
        if self.max_grasps > 0 and not self.weights:
            raise ValueError("a rollout needs the weights of the model that plays it (RolloutConfig.weights)")
        if self.max_consecutive_failures < 1:
            raise ValueError(f"max_consecutive_failures must be >= 1, got {self.max_consecutive_failures}")


@dataclass(frozen=True)
class RolloutRecord:
    """What a rollout did to a scene: grasps drawn (k) and played, and of those the successes."""

    drawn: int
    played: int
    successes: int


def _policy(cfg: RolloutConfig, seed: int):  # noqa: ANN202  (a harness Policy; torch is imported lazily)
    from sim_bridge.sim.methods import make_policy
    from sim_bridge.sim.proposals import posterior_models

    return make_policy(cfg.method, posterior_models(str(cfg.weights)), seed=seed)


def advance(world: SimWorld, cfg: RolloutConfig, scene_seed: int, intrinsics: CameraIntrinsics, noise: NoiseConfig,
            gripper: GripperConfig) -> RolloutRecord:
    """Play the scene's rollout on world (built and settled) in place, frames from a camera of these intrinsics and
    noise, grasps by this hand; see the module docstring."""
    if cfg.max_grasps == 0:
        return RolloutRecord(0, 0, 0)

    rng = np.random.default_rng([scene_seed, ROLLOUT_STREAM])
    drawn = int(rng.integers(cfg.min_grasps, cfg.max_grasps + 1))
    T_WC = camera_pose_on_sphere(world.workspace, cfg.camera_radius_m, cfg.polar_rad,
                                 float(rng.uniform(0.0, 2.0 * math.pi)))
    policy = _policy(cfg, int(rng.integers(0, 2**31 - 1)))
    hand = FrankaHand(world, gripper)
    played = successes = failures = 0

    def observation() -> Observation:
        frame = world.render_depth(intrinsics, T_WC, noise)
        return Observation(frame.depth_m, frame.K, T_WC, world.workspace)

    try:
        while played < drawn and world.objects and failures < cfg.max_consecutive_failures:
            step = play_grasp(world, hand, policy, observation, cfg.settle_s)
            if step is None:
                break
            played += 1
            successes += step.result.success
            failures = 0 if step.result.success else failures + 1
    finally:
        hand.close()
    return RolloutRecord(drawn, played, successes)
