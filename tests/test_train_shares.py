"""The ratio trainer's per-directory scene shares (``--train-shares``): load_scenes tags each scene with its
directory, and scene_probabilities gives every directory its share of the drawn scenes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bayesgrasp_core.train.common import load_scenes, scene_probabilities, SOURCE_KEY


def _shards(directory: Path, scenes: int, value: float) -> None:
    directory.mkdir(parents=True)
    for i in range(scenes):
        np.savez(directory / f"shard_{i:05d}.npz", schema_version=np.int64(2),
                 grasp_success=np.full((1, 4), value, dtype=np.float32))


def test_load_scenes_tags_each_scene_with_its_directory(tmp_path: Path) -> None:
    _shards(tmp_path / "a", 3, 0.0)
    _shards(tmp_path / "b", 2, 1.0)
    data = load_scenes([tmp_path / "a", tmp_path / "b"], ["grasp_success"])
    np.testing.assert_array_equal(data[SOURCE_KEY], [0, 0, 0, 1, 1])
    np.testing.assert_array_equal(data["grasp_success"][:, 0], [0, 0, 0, 1, 1])
    assert len(load_scenes([tmp_path / "a", tmp_path / "b"], ["grasp_success"], max_scenes=4)[SOURCE_KEY]) == 4


def test_shares_are_what_the_draws_give() -> None:
    source = np.array([0] * 90 + [1] * 10)
    p = scene_probabilities(source, (0.5, 0.5))
    assert p is not None and p.sum() == pytest.approx(1.0)
    assert p[source == 1].sum() == pytest.approx(0.5)
    assert np.ptp(p[source == 0]) == 0.0  # uniform within a directory
    draws = np.random.default_rng(0).choice(len(source), 20_000, p=p)
    assert abs(np.mean(source[draws] == 1) - 0.5) < 0.02
    assert scene_probabilities(source, None) is None
    assert scene_probabilities(source, (1.0, 0.0))[source == 1].sum() == 0.0


@pytest.mark.parametrize("shares, reason", [((1.0,), "2 training directories"), ((1.0, -1.0), ">= 0"),
                                            ((0.0, 0.0), ">= 0")])
def test_wrong_shares_are_refused_with_a_reason(shares: tuple[float, ...], reason: str) -> None:
    with pytest.raises(ValueError, match=reason):
        scene_probabilities(np.array([0, 0, 1]), shares)
