"""The data engine's rolled-out scenes (sim_bridge.sim.rollout; datagen --rollout-grasps): the states a model's
own clutter removal leaves, drawn from the scene seed alone."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sim_bridge.sim.datagen import DataConfig, _config_json, generate, generate_scene, load_shard
from sim_bridge.sim.geometry import CameraIntrinsics
from sim_bridge.sim.gripper import GripperConfig
from sim_bridge.sim.rollout import RolloutConfig, advance
from sim_bridge.sim.world import NoiseConfig, SceneConfig, SimWorld


def _weights() -> str:
    from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR

    return str(DEFAULT_WEIGHTS_DIR)


def _config(seed: int, max_grasps: int) -> DataConfig:
    return DataConfig(grasps_per_scene=4, num_occupancy_queries=64, scenes_per_shard=1, seed=seed,
                      scene=SceneConfig(object_set="train", num_objects=3),
                      rollout=RolloutConfig(max_grasps=max_grasps, weights=_weights() if max_grasps else None))


def test_a_rollout_needs_its_model_and_a_sane_count() -> None:
    with pytest.raises(ValueError, match="weights"):
        RolloutConfig(max_grasps=2)
    with pytest.raises(ValueError, match="max_grasps"):
        RolloutConfig(max_grasps=-1, weights="w")
    with pytest.raises(ValueError, match="max_consecutive_failures"):
        RolloutConfig(max_grasps=1, weights="w", max_consecutive_failures=0)
    with pytest.raises(ValueError, match="min_grasps"):
        RolloutConfig(max_grasps=2, min_grasps=3, weights="w")
    # data sets made before the field existed have no rollout in their manifests and still resume
    assert "rollout" not in _config_json(DataConfig())
    assert _config_json(_config(1, 2))["rollout"]["max_grasps"] == 2
    # ... nor do rolled-out sets made before min_grasps existed (drawn in 0..K) name it; a set drawn in M..K does
    assert "min_grasps" not in _config_json(_config(1, 2))["rollout"]
    leaning = replace(_config(1, 2), rollout=RolloutConfig(max_grasps=2, min_grasps=1, weights="w"))
    assert _config_json(leaning)["rollout"]["min_grasps"] == 1


def test_the_fewest_grasps_drawn_bounds_k_and_the_cli_passes_it(tmp_path: Path) -> None:
    from sim_bridge.sim import datagen

    world = SimWorld(seed=0)
    try:
        world.new_scene(SceneConfig(object_set="train", num_objects=2), seed=910090)
        world.settle(2.0, 0.001)
        cfg = RolloutConfig(max_grasps=3, min_grasps=3, weights=_weights())
        record = advance(world, cfg, 910090, CameraIntrinsics(), NoiseConfig(), GripperConfig())
        assert record.drawn == 3  # always the most: played until 3 grasps, an empty scene, 2 failures or no grasp
        assert 1 <= record.played <= 3 and record.successes <= min(2, record.played)
        assert len(world.objects) <= 2 - record.successes  # each held grasp removed its object
    finally:
        world.close()
    with pytest.raises(SystemExit):  # M > K is refused with the reason
        datagen.main(["--out", str(tmp_path / "x"), "--scenes", "1", "--rollout-grasps", "1",
                      "--rollout-min-grasps", "2", "--posterior-weights", _weights()])


def test_without_a_rollout_the_scene_is_untouched() -> None:
    world = SimWorld(seed=0)
    try:
        world.new_scene(SceneConfig(object_set="train", num_objects=3), seed=910070)
        world.settle(2.0, 0.001)
        before = world.save_state(), sorted(world.objects)
        record = advance(world, RolloutConfig(), 910070, CameraIntrinsics(), NoiseConfig(), GripperConfig())
        assert (record.drawn, record.played, record.successes) == (0, 0, 0)
        assert sorted(world.objects) == before[1]
    finally:
        world.close()


def test_rolled_out_scenes_are_drawn_from_their_seed_and_record_what_was_played(tmp_path: Path) -> None:
    cfg = _config(910080, max_grasps=3)
    seeds = range(910080, 910084)
    drawn = [int(np.random.default_rng([s, 2]).integers(0, 4)) for s in seeds]
    assert max(drawn) > 0  # these seeds play at least one scene
    manifest = generate(tmp_path / "a", len(seeds), cfg, workers=1, show_progress=False, engine="inline")
    assert manifest["config"]["rollout"]["max_grasps"] == 3
    shards = [load_shard(tmp_path / "a" / f"shard_{k:05d}.npz") for k in range(len(seeds))]
    played = [int(s["rollout_grasps"][0]) for s in shards]
    held = [int(s["rollout_successes"][0]) for s in shards]
    for k, shard in enumerate(shards):
        assert 0 <= held[k] <= played[k] <= drawn[k]
        # each held grasp removed its object (objects may also have fallen out of the workspace)
        assert int(shard["num_objects"][0]) <= 3 - held[k]
    assert sum(played) > 0
    # the same seed makes the same scene again, in another process order: one scene alone
    world = SimWorld(seed=cfg.seed)
    try:
        again = generate_scene(world, cfg, seeds[-1])
    finally:
        world.close()
    assert int(again["rollout_grasps"]) == played[-1]
    assert np.array_equal(again["grasp_success"], shards[-1]["grasp_success"][0])
    # a fresh data set of the same seeds plays nothing
    fresh = generate(tmp_path / "b", 1, replace(cfg, rollout=RolloutConfig()), workers=1, show_progress=False,
                     engine="inline")
    assert "rollout" not in fresh["config"]
    assert int(load_shard(tmp_path / "b" / "shard_00000.npz")["rollout_grasps"][0]) == 0


def test_the_maps_outcomes_are_grouped_by_objects_left_and_by_whether_the_scene_was_played(tmp_path: Path) -> None:
    import json

    from sim_bridge.sim.proposals import PROPOSALS
    from sim_bridge.sim.rollout_outcomes import main

    post, near = PROPOSALS.index("posterior"), PROPOSALS.index("near_surface")
    # four scenes: the MAP is each one's first posterior trial (a near-surface trial may come before it)
    proposal = np.array([[near, post, post], [post, post, near], [post, near, near], [near, near, near]], np.uint8)
    success = np.array([[True, False, True], [True, False, False], [False, True, True], [True, True, True]])
    np.savez(tmp_path / "shard_00000.npz", schema_version=np.int32(2), grasp_proposal=proposal, grasp_success=success,
             num_objects=np.array([1, 1, 3, 2], np.int32), rollout_grasps=np.array([2, 0, 1, 3], np.int32))
    (tmp_path / "manifest.json").write_text(json.dumps({"proposals": list(PROPOSALS)}))
    out = tmp_path / "rollout_data.json"
    assert main(["--data", str(tmp_path), "--what", "four scenes", "--out", str(out)]) == 0
    table = json.loads(out.read_text())["data"][str(tmp_path)]
    assert table["without_map"] == 1  # the last scene's posterior proposal fell back: no MAP
    assert (table["all"]["scenes"], table["all"]["successes"]) == (3, 1)
    assert table["by_objects"]["1"]["played"]["successes"] == 0 and table["by_objects"]["1"]["fresh"]["successes"] == 1
    assert table["by_objects"]["3"]["played"]["scenes"] == 1 and table["fresh"]["scenes"] == 1
    from sim_bridge.sim.rollout_outcomes import render

    text = "\n".join(render(json.loads(out.read_text())))
    assert "four scenes" in text and "| 3 left, played | 1 left, played |" in text  # no MAP: no 2-object column
    assert f"| `{tmp_path}` | 3 | 33.3 [" in text
    with pytest.raises(SystemExit):  # a directory without data is refused with the reason
        main(["--data", str(tmp_path / "none"), "--what", "x", "--out", str(out)])
