"""Shared test settings: ROS discovery stays on loopback, each run gets its own ROS_DOMAIN_ID, seeds are fixed."""

from __future__ import annotations

import os

import pytest
import torch

# Every test and every node a test starts: loopback discovery and a domain of this run's own. scripts/run_tests.sh
# picks the domain; a bare `pytest` picks one from its PID so two concurrent runs do not talk to each other.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))


@pytest.fixture(autouse=True)
def _seed_and_threads() -> None:
    torch.manual_seed(0)


@pytest.fixture
def ros_env() -> dict[str, str]:
    """The environment for child processes that use ROS: intact (the wheels' loader needs LD_LIBRARY_PATH)."""
    if "AMENT_PREFIX_PATH" not in os.environ:
        pytest.fail("AMENT_PREFIX_PATH is not set: run the tests through scripts/run_tests.sh "
                    "(or source ros2_ws/setup_env.bash first)")
    env = dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture
def world():  # noqa: ANN201  (a sim_bridge.sim.world.SimWorld; imported here so ROS-only runs need no pybullet)
    """A fresh pybullet world (seed 0), closed afterwards."""
    from sim_bridge.sim.world import SimWorld

    w = SimWorld(seed=0)
    try:
        yield w
    finally:
        w.close()
