"""The cell's ceiling: an oracle that may simulate candidates before choosing. An upper bound that CHEATS, never a
method: it reads the simulator's state, which no real cell has.

:class:`OraclePolicy` draws up to ``max_candidates`` grasps from the data engine's proposal mix
(:mod:`sim_bridge.sim.proposals`; it sees the true objects through a noiseless top view), labels them one by one on
a snapshot of the current state with the fast labeller (:mod:`sim_bridge.sim.fastlabel`, which agrees with the
dynamic trial on ~98-99 % of trials, docs/benchmarks/label_agreement.json), and returns the first that succeeds;
"no grasp" when none does. The harness then executes it like any other policy's grasp, with the full dynamic trial,
so its success rate is what the cell allows a policy that could always find a working grasp.

The harness binds the oracle to its world (``bind_world``) before a run; every other policy sees only the
observation.
"""

from __future__ import annotations

from contextlib import closing
from dataclasses import dataclass, field

import numpy as np

from sim_bridge.sim.fastlabel import HAND_PARK_S, FastLabelConfig, labels_on_snapshot
from sim_bridge.sim.gripper import GripperConfig
from sim_bridge.sim.policies import Grasp, Observation
from sim_bridge.sim.proposals import ProposalMix, draw_grasps
from sim_bridge.sim.world import SimWorld

__all__ = ["OracleConfig", "OraclePolicy"]


@dataclass
class OracleConfig:
    """How hard the oracle may look."""

    max_candidates: int = 96
    """Simulated candidates per decision before it says "no grasp"."""
    mix: ProposalMix = field(default_factory=ProposalMix)
    labels: FastLabelConfig = field(default_factory=FastLabelConfig)
    gripper: GripperConfig = field(default_factory=GripperConfig)
    park_S: tuple[float, float, float] = HAND_PARK_S
    """Where the oracle's own hand waits (S, metres): apart from the harness's hand."""
    seed: int = 0


class OraclePolicy:
    """First simulated success among proposals (see the module docstring). Counts what it simulated."""

    def __init__(self, config: OracleConfig | None = None) -> None:
        self.config = config if config is not None else OracleConfig()
        self.world: SimWorld | None = None
        self.rng = np.random.default_rng(self.config.seed)
        self.simulated: list[int] = []
        """Candidates simulated per decision (the index of the first success + 1, or max_candidates)."""

    def bind_world(self, world: SimWorld) -> None:
        """The world it may simulate in (the harness calls this; the oracle cheats by design)."""
        self.world = world

    def __call__(self, observation: Observation) -> Grasp | None:
        if self.world is None:
            raise RuntimeError("the oracle needs the simulator: call bind_world(world) first")
        world, cfg = self.world, self.config
        if not world.objects:
            return None
        h, _ = draw_grasps(world, None, cfg.max_candidates, cfg.mix, self.rng)
        chosen = None
        with closing(labels_on_snapshot(world, h, cfg.labels, cfg.gripper, cfg.park_S)) as labels:
            for i, label in enumerate(labels):
                if label.result.success:
                    chosen = i
                    break
        self.simulated.append(len(h) if chosen is None else chosen + 1)
        if chosen is None:
            return None
        return Grasp(h[chosen, :3].astype(float), float(h[chosen, 3]))
