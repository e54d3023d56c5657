"""The diagnostic full_true_mask (sim_bridge.sim.methods): full on the simulator's object mask, which the harness
hands to every policy (Observation.true_mask) and only this method reads; without a mask it refuses to plan."""

from __future__ import annotations

import numpy as np
import pytest
from helpers.sim_frames import protocol_observation


def test_full_true_mask_plans_on_the_simulators_mask_and_full_on_the_unets(world) -> None:  # noqa: ANN001
    from bayesgrasp_core.posterior import GraspModels, plan
    from sim_bridge.sim import methods
    from sim_bridge.sim.policies import Observation

    obs = protocol_observation(world, 3002)
    T_WC, mask = obs.T_WC, obs.true_mask
    models = GraspModels.load()
    diagnostic, full = (methods.make_policy(m, models, seed=0) for m in ("full_true_mask", "full"))
    on_true = plan(obs.depth_m, obs.K, T_WC, world.workspace.T_WS, models, diagnostic.config, mask=mask)
    assert np.allclose(diagnostic(obs).x_S, on_true.h_map[:3])
    on_unet = plan(obs.depth_m, obs.K, T_WC, world.workspace.T_WS, models, full.config)
    assert np.allclose(full(obs).x_S, on_unet.h_map[:3])
    with pytest.raises(ValueError, match="true_mask"):
        diagnostic(Observation(obs.depth_m, obs.K, T_WC, world.workspace))
