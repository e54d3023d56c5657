"""The protocol camera's frame of a seeded scene as a policy sees it (tests of the benchmark's methods)."""

from __future__ import annotations

import pytest


def protocol_observation(world, seed: int):  # noqa: ANN001, ANN201 - a SimWorld in, a policies.Observation out
    """The benchmark camera's noisy frame of the seeded packed scene, with the simulator's object mask (skips the
    calling test without pybullet)."""
    pytest.importorskip("pybullet")
    from sim_bridge.sim.harness import HarnessConfig, camera_pose_W, observe
    from sim_bridge.sim.policies import Observation

    cfg = HarnessConfig()
    world.new_scene(cfg.scene, seed=seed)
    T_WC = camera_pose_W(cfg, world.workspace)
    frame = observe(world, cfg, T_WC)
    return Observation(frame.depth_m, frame.K, T_WC, world.workspace, frame.mask)
