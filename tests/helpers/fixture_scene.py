"""The repository's test frame (``tests/fixtures/scene_test_seed0.npz``, what sim_bridge writes): its depth in
metres, its camera's optical centre in S (the shipped weights read the view a cloud was seen from), its object
cloud in S, and module-scoped fixtures of the shipped models and that cloud."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bayesgrasp_core.perception import depth_to_cloud_S
from bayesgrasp_core.posterior import GraspModels, camera_centre_S

FIXTURE_PATH = Path(__file__).resolve().parents[1] / "fixtures" / "scene_test_seed0.npz"
FIXTURE = np.load(FIXTURE_PATH)
DEPTH = FIXTURE["depth_mm"].astype(np.float32) / 1000.0
"""(H, W) metres."""
VIEWPOINT_S = camera_centre_S(FIXTURE["T_WC"], FIXTURE["T_WS"])


@pytest.fixture(scope="module")
def models() -> GraspModels:
    """The shipped weights."""
    return GraspModels.load()


@pytest.fixture(scope="module")
def cloud() -> np.ndarray:
    """The frame's object points (N, 3) in S, metres."""
    points, _ = depth_to_cloud_S(DEPTH, FIXTURE["mask"], FIXTURE["K"], FIXTURE["T_WC"], FIXTURE["T_WS"])
    return points
