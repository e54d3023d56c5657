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


def test_keep_trials_selects_a_proposal_by_each_directorys_names(tmp_path: Path) -> None:
    """--trial-proposals: the trials of the named proposal only, mapped through each directory's manifest (the two
    directories number their proposals differently here), the same count per scene, in trial order."""
    import json

    from bayesgrasp_core.train.ratio import keep_trials

    dirs = [tmp_path / "a", tmp_path / "b"]
    for d, names in zip(dirs, (["near_surface", "posterior"], ["posterior", "uniform", "near_surface"])):
        d.mkdir()
        (d / "manifest.json").write_text(json.dumps({"proposals": names}))
    proposal = np.array([[0, 1, 1, 0, 1], [2, 1, 0, 0, 2]])  # scene 0 in a (posterior = 1), scene 1 in b (= 0)
    scenes = {SOURCE_KEY: np.array([0, 1]), "grasp_proposal": proposal,
              "grasp_success": np.arange(10).reshape(2, 5) % 2 == 0,
              "grasp_h": np.arange(50, dtype=np.float32).reshape(2, 5, 5), "points_S": np.zeros((2, 3, 3))}
    kept = keep_trials(scenes, dirs, ["posterior"])
    # scene 0 keeps trials 1, 2 (and 4: cut to the fewest any scene has, 2); scene 1 keeps trials 2, 3
    np.testing.assert_array_equal(kept["grasp_h"][:, :, 0], [[5, 10], [35, 40]])
    np.testing.assert_array_equal(kept["grasp_success"], [[False, True], [False, True]])
    assert kept["points_S"].shape == (2, 3, 3) and kept["grasp_proposal"].shape == (2, 2)
    with pytest.raises(ValueError, match="no proposal"):
        keep_trials(scenes, dirs, ["informed"])
    # a scene without the proposal's trials is left out (b's near_surface, 2, is not in scene 0's row)
    both_in_b = dict(scenes, **{SOURCE_KEY: np.array([1, 1])})
    kept = keep_trials(both_in_b, dirs, ["near_surface"])
    np.testing.assert_array_equal(kept["grasp_h"][:, :, 0], [[25, 45]])
    np.testing.assert_array_equal(kept[SOURCE_KEY], [1])
    with pytest.raises(ValueError, match="no scene has a trial"):
        keep_trials(dict(both_in_b, grasp_proposal=np.zeros((2, 5), int)), dirs, ["near_surface"])
