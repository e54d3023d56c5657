"""The ratio trainer's pose jitter (``--pose-jitter``): noise of the asked spread on the trials' positions and yaws,
the yaw kept on the unit circle, nothing changed when it is off, and a wrong spread refused with a reason."""

from __future__ import annotations

import numpy as np
import pytest

from bayesgrasp_core.train.pose_jitter import jitter_poses, PoseJitter


def _trials(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    yaw = rng.uniform(-np.pi, np.pi, n)
    return np.concatenate([rng.uniform(0.0, 0.3, (n, 3)), np.cos(yaw)[:, None], np.sin(yaw)[:, None]],
                          axis=1).astype(np.float32)


def test_jitter_has_the_asked_spread_and_keeps_the_yaw_on_the_circle() -> None:
    h = _trials(40_000)
    out = jitter_poses(h, PoseJitter(position_m=0.005, yaw_rad=0.1), np.random.default_rng(1))
    assert out.shape == h.shape and out.dtype == np.float32
    np.testing.assert_allclose(np.std(out[:, :3] - h[:, :3], axis=0), 0.005, rtol=0.03)
    np.testing.assert_allclose(np.linalg.norm(out[:, 3:], axis=1), 1.0, atol=1e-5)
    turn = np.arctan2(out[:, 4], out[:, 3]) - np.arctan2(h[:, 4], h[:, 3])
    turn = (turn + np.pi) % (2 * np.pi) - np.pi
    assert abs(np.mean(turn)) < 0.003 and np.std(turn) == pytest.approx(0.1, rel=0.03)


def test_jitter_leaves_its_input_alone_and_is_seeded() -> None:
    h = _trials(100).reshape(4, 25, 5)
    before = h.copy()
    a = jitter_poses(h, PoseJitter(0.01, 0.2), np.random.default_rng(7))
    b = jitter_poses(h, PoseJitter(0.01, 0.2), np.random.default_rng(7))
    np.testing.assert_array_equal(h, before)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, h)


def test_no_jitter_is_the_identity() -> None:
    h = _trials(10)
    assert not PoseJitter().active
    assert jitter_poses(h, PoseJitter(), np.random.default_rng(0)) is h
    only_yaw = jitter_poses(h, PoseJitter(yaw_rad=0.1), np.random.default_rng(0))
    np.testing.assert_array_equal(only_yaw[:, :3], h[:, :3])


@pytest.mark.parametrize("position_m, yaw_rad", [(-0.001, 0.0), (0.0, float("nan")), (float("inf"), 0.1)])
def test_a_wrong_spread_is_refused_with_a_reason(position_m: float, yaw_rad: float) -> None:
    with pytest.raises(ValueError, match="finite and >= 0"):
        PoseJitter(position_m, yaw_rad)
