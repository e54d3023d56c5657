"""The data engine: fast labels against the dynamic trial, the proposal mix, the engines (Ray = in-process), the oracle."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sim_bridge.sim.datagen import LABEL_PATHS, DataConfig, _config_json, generate, load_shard, parse_mix
from sim_bridge.sim.engines import fan_out
from sim_bridge.sim.fastlabel import FastTrial, LabelPath
from sim_bridge.sim.geometry import camera_pose_on_sphere
from sim_bridge.sim.gripper import FrankaHand
from sim_bridge.sim.harness import HarnessConfig, run_benchmark
from sim_bridge.sim.label_agreement import decide, measure_scene, summarize
from sim_bridge.sim.oracle import OracleConfig, OraclePolicy
from sim_bridge.sim.proposals import PROPOSALS, ProposalMix, allocate, draw_grasps
from sim_bridge.sim.world import NoiseConfig, SceneConfig, SimWorld, WorkspaceConfig

FIXTURES = Path(__file__).parent / "fixtures" / "objects"


def _scene(world: SimWorld, seed: int) -> None:
    world.new_scene(SceneConfig(object_set="train"), seed=seed)
    world.settle(2.0, 0.001)


def test_fast_labels_agree_with_the_dynamic_trial_on_a_sample() -> None:
    """The committed small-sample version of docs/benchmarks/label_agreement.json (2,400 trials there)."""
    records = [r for seed in (910001, 910002) for r in measure_scene(DataConfig(), seed, 36)]
    summary = summarize(records, DataConfig().fast_label)
    assert summary["trials"] == 72
    assert summary["fast_label_agreement"] >= 0.95, summary["confusion_matrix"]
    assert summary["success_label_agreement"] >= 0.95, summary["confusion_matrix"]
    paths = {r["fast_path"] for r in records}
    assert {LabelPath.APPROACH.value, LabelPath.DYNAMIC.value} <= paths
    # the offline replay of the rule gives the labeller's own geometric decisions (dynamic ones may flip on a rerun)
    geometric = {LabelPath.PREGRASP.value, LabelPath.APPROACH.value, LabelPath.EMPTY.value}
    for r in records:
        if r["fast_path"] in geometric:
            assert decide(r, DataConfig().fast_label) == r["fast"], r


def test_label_agreement_measures_a_posterior_mix_and_refuses_an_unknown_proposal(tmp_path: Path) -> None:
    from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR
    from sim_bridge.sim.label_agreement import main

    with pytest.raises(SystemExit):
        main(["--mix", "grasp_everything=1", "--out", str(tmp_path / "x.json")])
    out = tmp_path / "agreement.json"
    assert main(["--trials", "8", "--trials-per-scene", "8", "--seed", "910001", "--engine", "inline", "--mix",
                 "posterior=1", "--posterior-weights", str(DEFAULT_WEIGHTS_DIR), "--posterior-pick", "top",
                 "--out", str(out)]) == 0
    summary = json.loads(out.read_text())
    assert summary["trials"] == 8 and summary["mix"] == "posterior=1" and summary["posterior_pick"] == "top"
    assert set(summary["per_proposal_success"]) == {"posterior"}


def test_geometric_labels_are_exact_where_the_trial_is_obvious(world: SimWorld) -> None:
    box = SceneConfig(object_set=[str(FIXTURES / "box.urdf")], num_objects=1, scale_range=(1.0, 1.0))
    world.new_scene(box, seed=3)
    world.settle(2.0, 0.001)
    hand = FrankaHand(world)
    fast = FastTrial(world, hand)
    hand.park()
    state = world.save_state()
    (body,) = world.objects
    centre = world.object_position_S(body)
    far = fast.run(np.array([0.02, 0.02, 0.1]), 0.0)  # nothing near: closes on nothing
    world.restore_state(state)
    table = fast.run(np.array([0.05, 0.05, 0.03]), 0.0)  # TCP below the table top
    world.restore_state(state)
    assert far.path == LabelPath.EMPTY and far.result.outcome.value == "missed"
    assert table.path in (LabelPath.PREGRASP, LabelPath.APPROACH) and not table.result.success
    # straight through the middle of the box from above: the fingers come down on it
    through = fast.run(np.array([centre[0], centre[1], 0.06]), 0.0)
    world.restore_state(state)
    assert not through.result.success
    fast.close()
    hand.close()


def test_proposal_geometry_matches_the_hand_meshes(world: SimWorld) -> None:
    """The informed proposal's finger constants are the closing volume FastTrial measures on the meshes."""
    hand = FrankaHand(world)
    fast = FastTrial(world, hand)
    mix = ProposalMix()
    lower, upper = fast._lower_E, fast._upper_E
    assert upper[1] == pytest.approx(mix.finger_inner_m, abs=1e-3) and -lower[1] == pytest.approx(mix.finger_inner_m, abs=1e-3)
    assert upper[0] == pytest.approx(mix.finger_half_width_m, abs=1e-3)
    assert upper[2] == pytest.approx(mix.fingertip_below_tcp_m, abs=1e-3)  # E's z points down, into the grasp
    fast.close()
    hand.close()


def test_the_mix_allocates_tags_and_informs(world: SimWorld) -> None:
    mix = ProposalMix()
    assert allocate(mix, 128).sum() == 128 and allocate(mix, 1).sum() == 1
    assert list(allocate(replace(mix, near_surface=1, informed=1, uniform=0), 3)) in ([2, 1, 0, 0], [1, 2, 0, 0])
    _scene(world, 910010)
    rng = np.random.default_rng(0)
    frame = world.render_depth(DataConfig().camera, camera_pose_on_sphere(world.workspace, 0.6, 0.9, 1.0), NoiseConfig())
    h, tag = draw_grasps(world, frame, 100, mix, rng)
    assert h.shape == (100, 4) and tag.dtype == np.uint8
    counts = np.bincount(tag, minlength=len(PROPOSALS))
    assert counts[PROPOSALS.index("informed")] == 65 and counts[PROPOSALS.index("uniform")] == 10
    assert (h[:, 2] > world.workspace.table_height_S_m).all()
    informed = h[tag == PROPOSALS.index("informed")]
    centres = np.array([world.object_position_S(b) for b in world.objects])
    nearest = np.linalg.norm(informed[:, None, :2] - centres[None, :, :2], axis=2).min(axis=1)
    assert np.median(nearest) < 0.03  # on an object, not somewhere in the workspace
    with pytest.raises(ValueError, match="unknown proposal"):
        parse_mix("near_surface=1,grasp_everything=1")
    with pytest.raises(ValueError, match="posterior_weights"):
        parse_mix("posterior=1")
    with pytest.raises(ValueError, match="need the frame"):
        draw_grasps(world, None, 4, replace(mix, informed_view="observed"), rng)


def test_the_posterior_proposal_draws_from_a_models_posterior(world: SimWorld) -> None:
    from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR

    _scene(world, 910011)
    frame = world.render_depth(DataConfig().camera, camera_pose_on_sphere(world.workspace, 0.6, 0.9, 1.0), NoiseConfig())
    mix = parse_mix("posterior=1", str(DEFAULT_WEIGHTS_DIR))
    h, tag = draw_grasps(world, frame, 24, mix, np.random.default_rng(1))
    assert (tag == PROPOSALS.index("posterior")).all()
    centres = np.array([world.object_position_S(b) for b in world.objects])
    nearest = np.linalg.norm(h[:, None, :2] - centres[None, :, :2], axis=2).min(axis=1)
    assert np.median(nearest) < 0.05
    # "top": the MAP first, then the distinct samples of highest log posterior, the same ones for any rng
    top = replace(mix, posterior_pick="top")
    h_top, _ = draw_grasps(world, frame, 6, top, np.random.default_rng(2))
    h_same, _ = draw_grasps(world, frame, 6, top, np.random.default_rng(2))
    h_again, _ = draw_grasps(world, frame, 6, top, np.random.default_rng(3))
    assert h_top.shape == (6, 4)
    np.testing.assert_allclose(h_same, h_top)  # the same rng, the same plan: the same ranked grasps
    for first in (h_top[0], h_again[0]):  # the MAP leads, and with any seed its ascent ends on an object
        assert np.linalg.norm(first[None, :2] - centres[:, :2], axis=1).min() < 0.05
    gaps = np.linalg.norm(h_top[:, None, :3] - h_top[None, :, :3], axis=2) + np.eye(6)
    assert gaps.min() > 0.0  # distinct candidates, not one grasp repeated
    with pytest.raises(ValueError, match="posterior_pick"):
        replace(mix, posterior_pick="best")


def test_generator_tags_every_trial_and_counts_positives(tmp_path: Path) -> None:
    cfg = DataConfig(grasps_per_scene=24, num_occupancy_queries=256, scenes_per_shard=1, seed=910020)
    manifest = generate(tmp_path, 2, cfg, workers=1, show_progress=False, engine="inline")
    shard = load_shard(tmp_path / "shard_00000.npz")
    assert shard["grasp_proposal"].shape == (1, 24) and shard["grasp_label_path"].max() < len(LABEL_PATHS)
    assert np.array_equal(shard["grasp_from_surface"], shard["grasp_proposal"] == PROPOSALS.index("near_surface"))
    totals = manifest["totals"]
    assert totals["grasp_trials"] == 48
    assert sum(v["trials"] for v in totals["per_proposal_success"].values()) == 48
    assert sum(totals["label_paths"].values()) == 48
    assert 0.0 < totals["positive_fraction"] < 1.0
    assert manifest["this_run"]["engine"] == "inline" and manifest["schema_version"] == 2


def test_sparse_scenes_draw_their_object_count_and_old_data_sets_still_resume(tmp_path: Path) -> None:
    sparse = DataConfig(grasps_per_scene=4, num_occupancy_queries=64, scenes_per_shard=1, seed=910040,
                        scene=SceneConfig(object_set="train", num_objects=3), min_objects=1)
    counts = [sparse.scene_for(910040 + k).num_objects for k in range(40)]
    assert set(counts) == {1, 2, 3} and counts == [sparse.scene_for(910040 + k).num_objects for k in range(40)]
    assert DataConfig().scene_for(7) == DataConfig().scene  # without min_objects: the fixed count
    manifest = generate(tmp_path / "sparse", 2, sparse, workers=1, show_progress=False, engine="inline")
    assert manifest["config"]["min_objects"] == 1
    for k in range(2):  # a lone object may fall out of the workspace: never more than drawn
        assert 1 <= load_shard(tmp_path / "sparse" / f"shard_{k:05d}.npz")["num_objects"][0] <= counts[k]
    with pytest.raises(ValueError, match="another config"):
        generate(tmp_path / "sparse", 2, replace(sparse, min_objects=2), workers=1, show_progress=False, engine="inline")
    # a data set made before the field existed has no min_objects in its manifest and resumes with the default
    assert "min_objects" not in _config_json(DataConfig())
    with pytest.raises(ValueError, match="min_objects"):
        DataConfig(scene=SceneConfig(num_objects=3), min_objects=4)


def test_viewpoints_are_drawn_in_the_polar_range(tmp_path: Path) -> None:
    side = DataConfig(grasps_per_scene=2, num_occupancy_queries=32, scenes_per_shard=2, seed=910050,
                      scene=SceneConfig(object_set="train", num_objects=1), min_polar_rad=0.9, max_polar_rad=1.0)
    manifest = generate(tmp_path, 2, side, workers=1, show_progress=False, engine="inline")
    assert manifest["config"]["min_polar_rad"] == 0.9
    shard = load_shard(tmp_path / "shard_00000.npz")
    for T_WC, T_WS in zip(shard["T_WC"], shard["T_WS"]):
        eye_S = (np.linalg.inv(T_WS) @ T_WC)[:3, 3] - WorkspaceConfig().centre_S  # from the bottom centre
        polar = math.acos(eye_S[2] / np.linalg.norm(eye_S))
        assert 0.9 - 1e-6 <= polar <= 1.0 + 1e-6
    assert "min_polar_rad" not in _config_json(DataConfig())  # the default: old manifests still match
    with pytest.raises(ValueError, match="min_polar_rad"):
        DataConfig(min_polar_rad=1.2, max_polar_rad=1.0)


@pytest.mark.slow
def test_ray_with_two_workers_writes_the_same_data_as_in_process(tmp_path: Path) -> None:
    cfg = DataConfig(grasps_per_scene=6, num_occupancy_queries=128, scenes_per_shard=1, seed=910030,
                     scene=SceneConfig(object_set="train", num_objects=3))
    inline = generate(tmp_path / "inline", 3, cfg, workers=1, show_progress=False, engine="inline")
    ray_run = generate(tmp_path / "ray", 3, cfg, workers=2, show_progress=False, engine="ray")
    assert ray_run["this_run"]["engine"] == "ray" and ray_run["this_run"]["scenes"] == 3
    assert inline["totals"] == ray_run["totals"]
    for k in range(3):
        a, b = load_shard(tmp_path / "inline" / f"shard_{k:05d}.npz"), load_shard(tmp_path / "ray" / f"shard_{k:05d}.npz")
        assert a.keys() == b.keys()
        for key in a:
            assert np.array_equal(a[key], b[key]), (k, key)


def _square(x: int) -> int:
    return x * x


def test_engines_run_every_task() -> None:
    tasks = [(k,) for k in range(5)]
    assert sorted(fan_out(_square, tasks, "inline")) == [0, 1, 4, 9, 16]
    assert sorted(fan_out(_square, tasks, "process", workers=2)) == [0, 1, 4, 9, 16]
    with pytest.raises(ValueError, match="engine"):
        list(fan_out(_square, tasks, "threads"))


def test_the_oracle_finds_the_grasp_a_lone_box_allows(tmp_path: Path) -> None:
    box = SceneConfig(object_set=[str(FIXTURES / "box.urdf")], num_objects=1, scale_range=(1.0, 1.0))
    cfg = HarnessConfig(scene=box, noise=NoiseConfig(enabled=False), seed=4)
    oracle = OraclePolicy(OracleConfig(max_candidates=32))
    summary = run_benchmark(lambda: oracle, cfg, 2, tmp_path, show_progress=False)
    assert summary["successes"] == summary["objects_placed"] == 2
    assert all(1 <= n <= 32 for n in oracle.simulated)
    with pytest.raises(RuntimeError, match="bind_world"):
        OraclePolicy()(None)  # type: ignore[arg-type]
    assert math.isfinite(summary["success_rate"])


ROOT = Path(__file__).resolve().parents[1]


def test_the_data_engine_doc_shows_the_committed_figures() -> None:
    """docs/data_engine.md's tables are generated from the committed JSON (re-render: data_engine_bench --render-only)."""
    import json

    from sim_bridge.sim.data_engine_bench import DOC_BEGIN, DOC_END, render_tables

    result = json.loads((ROOT / "docs" / "benchmarks" / "data_engine.json").read_text())
    agreement = json.loads((ROOT / "docs" / "benchmarks" / "label_agreement.json").read_text())
    section = (ROOT / "docs" / "data_engine.md").read_text().split(DOC_BEGIN)[1].split(DOC_END)[0]
    assert section.strip() == render_tables(result, agreement).strip()
    for key in ("trials_per_s", "scenes_per_s", "workers", "engine", "fast_label_agreement", "positive_fraction",
                "per_proposal_success", "label_flip_rate", "date", "machine"):
        assert key in result, key


@pytest.mark.slow
def test_data_engine_bench_command_writes_its_figures(tmp_path: Path) -> None:
    import json
    import subprocess
    import sys

    doc = tmp_path / "doc.md"
    doc.write_text("# x\n<!-- data_engine_figures:begin -->\n<!-- data_engine_figures:end -->\n")
    out = subprocess.run([sys.executable, "-m", "sim_bridge.sim.data_engine_bench", "--scenes", "1", "--dynamic-scenes", "1",
                          "--profile-scenes", "1", "--grasps-per-scene", "4", "--workers", "1", "--out",
                          str(tmp_path / "de.json"), "--doc", str(doc), "--agreement", str(tmp_path / "none.json")],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    result = json.loads((tmp_path / "de.json").read_text())
    assert result["fast"]["trials"] == 4 and result["dynamic_baseline"]["labels"] == "dynamic"
    assert result["profile"]["top_own_time"] and "| fast (shipped) |" in doc.read_text()
