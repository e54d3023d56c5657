"""The robust decision among the posterior's candidates (bayesgrasp_core.decision)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from bayesgrasp_core.decision import RobustConfig, neighbourhood, robust_choice, robust_scores
from bayesgrasp_core.models.ratio import RatioEnsemble
from bayesgrasp_core.perception import depth_to_cloud_S
from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels, GraspPosterior, PlanConfig, camera_centre_S


def test_neighbourhood_moves_along_the_jaw_axes_and_turns_the_yaw() -> None:
    theta = 0.7
    h = np.array([[0.1, 0.2, 0.08, np.cos(theta), np.sin(theta)]])
    cfg = RobustConfig(position_m=0.004, yaw_rad=0.2)
    hood = neighbourhood(h, cfg)
    assert hood.shape == (1, 7, 5) and np.allclose(hood[0, 0], h[0])
    moves = hood[0, 1:5, :3] - h[0, :3]
    assert np.allclose(np.linalg.norm(moves, axis=1), 0.004) and np.allclose(moves[:, 2], 0.0)
    finger_axis = np.array([np.cos(theta), np.sin(theta), 0.0])
    assert np.allclose(moves[:2] @ finger_axis, 0.0)  # the first two move across the jaw (closing axis)
    assert np.allclose(np.abs(moves[2:] @ finger_axis), 0.004)
    yaws = np.arctan2(hood[0, 5:, 4], hood[0, 5:, 3])
    assert np.allclose(sorted(yaws - theta), [-0.2, 0.2]) and np.allclose(np.linalg.norm(hood[0, :, 3:], axis=1), 1.0)
    with pytest.raises(ValueError):
        RobustConfig(position_m=-1.0)


def _posterior(members: int) -> tuple[GraspPosterior, np.ndarray]:
    frame = np.load(Path(__file__).parent / "fixtures" / "scene_test_seed0.npz")
    depth = frame["depth_mm"].astype(np.float32) / 1000.0
    models = GraspModels.load(DEFAULT_WEIGHTS_DIR)
    if members == 1:
        models = GraspModels(models.segmenter, models.occupancy, RatioEnsemble([models.ratio.members[0]]))
    points, _ = depth_to_cloud_S(depth, frame["mask"], frame["K"], frame["T_WC"], frame["T_WS"])
    return GraspPosterior(models, points, PlanConfig(), camera_centre_S(frame["T_WC"], frame["T_WS"])), points


def test_scores_are_the_neighbourhood_mean_of_the_posterior_terms() -> None:
    post, points = _posterior(members=1)
    rng = np.random.default_rng(0)
    theta = rng.uniform(0, 2 * np.pi, 6)
    x = points[rng.integers(0, len(points), 6)] + np.array([0.0, 0.0, 0.01])
    candidates = np.column_stack([x, np.cos(theta), np.sin(theta)])
    cfg = RobustConfig(disagreement_weight=3.0)  # one member: no disagreement, the weight does not matter
    scores = robust_scores(post, candidates, cfg)
    hood = torch.as_tensor(neighbourhood(candidates, cfg), dtype=post.dtype)
    with torch.no_grad():
        expected = post.log_ratio(hood).mean(1) + post.log_prior(hood[:, 0])
    assert np.allclose(scores, expected.numpy(), atol=1e-4)
    best, all_scores = robust_choice(post, candidates, cfg)
    assert best == int(np.argmax(expected.numpy())) and np.allclose(all_scores, scores)


def test_disagreement_lowers_the_score() -> None:
    post, points = _posterior(members=6)
    x = points[:8] + np.array([0.0, 0.0, 0.01])
    candidates = np.column_stack([x, np.ones(8), np.zeros(8)])
    plain = robust_scores(post, candidates, RobustConfig(disagreement_weight=0.0))
    penalised = robust_scores(post, candidates, RobustConfig(disagreement_weight=1.0))
    assert np.all(penalised < plain)
