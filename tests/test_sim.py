"""The simulated cell without ROS: scenes, camera geometry, occupancy, grasp trials, harness, data generator."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest

from sim_bridge.sim.datagen import DataConfig, generate, load_shard
from sim_bridge.sim.geometry import (
    CameraIntrinsics,
    back_project,
    camera_pose_on_sphere,
    invert_transform,
    matrix_to_quat_xyzw,
    project,
    quat_xyzw_to_matrix,
    transform_points,
)
from sim_bridge.sim.gripper import FrankaHand, GraspOutcome
from sim_bridge.sim.harness import HarnessConfig, run_round, summarize, wilson_interval
from sim_bridge.sim.objects import default_object_set
from sim_bridge.sim.policies import Grasp, HeuristicPolicy, Observation
from sim_bridge.sim.world import NoiseConfig, SceneConfig, SimWorld

FIXTURES = Path(__file__).parent / "fixtures" / "objects"
VOLUMES_M3 = {"box": 0.05 * 0.04 * 0.08, "sphere": 4 / 3 * math.pi * 0.03**3,
              "cylinder": math.pi * 0.025**2 * 0.07, "mesh_cube": 0.06**3}


def _single(name: str) -> SceneConfig:
    return SceneConfig(object_set=[str(FIXTURES / f"{name}.urdf")], num_objects=1, scale_range=(1.0, 1.0))


def test_default_split_is_fixed_and_disjoint() -> None:
    train, test = default_object_set("train"), default_object_set("test")
    assert len(train) == 899 and len(test) == 100  # random_urdfs/168 has non-finite vertices
    assert train[0].endswith("000/000.urdf") and test[0].endswith("900/900.urdf")
    assert not set(train) & set(test)


def test_scenes_are_reproducible_per_seed(world: SimWorld) -> None:
    cfg = SceneConfig(object_set="test")

    def snapshot(seed: int) -> list[tuple[str, tuple[float, ...]]]:
        world.new_scene(cfg, seed=seed)
        return sorted((o.urdf, tuple(np.round(world.object_position_S(b), 6))) for b, o in world.objects.items())

    a, b, c = snapshot(7), snapshot(7), snapshot(8)
    assert a == b
    assert a != c
    assert 1 <= len(a) <= 5
    for _, pos in a:  # packed: inside the footprint, on the table
        assert 0.0 <= pos[0] <= 0.3 and 0.0 <= pos[1] <= 0.3 and pos[2] > 0.05


def test_pile_scene_settles_inside_the_workspace(world: SimWorld) -> None:
    n = world.new_scene(SceneConfig(scene_type="pile", object_set="test", num_objects=4), seed=4)
    assert n >= 2
    for body in world.objects:  # the box is gone and what is left rests on the table, inside the footprint
        p = world.object_position_S(body)
        assert 0.0 <= p[0] <= 0.3 and 0.0 <= p[1] <= 0.3 and 0.04 < p[2] < 0.25
    assert len(world.objects) == n


@pytest.mark.parametrize("name", list(VOLUMES_M3))
def test_occupancy_volume_of_primitives(world: SimWorld, name: str) -> None:
    world.new_scene(_single(name), seed=1)
    (body,) = world.objects
    lo, hi = (np.array(v) for v in pb.getAABB(body, -1, physicsClientId=world.client))
    T_SW = invert_transform(world.workspace.T_WS)
    lo_S, hi_S = transform_points(T_SW, lo[None])[0] - 0.005, transform_points(T_SW, hi[None])[0] + 0.005
    pts = np.random.default_rng(0).uniform(lo_S, hi_S, size=(400_000, 3))
    volume = world.occupancy_S(pts).mean() * np.prod(hi_S - lo_S)
    assert volume == pytest.approx(VOLUMES_M3[name], rel=0.02)


def test_camera_projects_a_known_point(world: SimWorld) -> None:
    world.new_scene(_single("sphere"), seed=2)
    (body,) = world.objects
    centre_W = np.array(pb.getBasePositionAndOrientation(body, physicsClientId=world.client)[0])
    intr = CameraIntrinsics()
    T_WC = camera_pose_on_sphere(world.workspace, 0.6, math.pi / 4, 0.7)
    frame = world.render_depth(intr, T_WC, NoiseConfig(enabled=False))
    uv = project(transform_points(invert_transform(T_WC), centre_W[None]), intr.K)[0]
    vs, us = np.nonzero(frame.mask)
    assert len(us) > 500
    assert np.hypot(us.mean() - uv[0], vs.mean() - uv[1]) < 1.5  # pixels (a sphere's image centroid is ~ its centre)


def test_back_projected_table_plane_within_1mm(world: SimWorld) -> None:
    world.new_scene(SceneConfig(num_objects=0), seed=0)
    intr = CameraIntrinsics()
    T_WC = camera_pose_on_sphere(world.workspace, 0.6, math.pi / 3, 0.0)
    frame = world.render_depth(intr, T_WC, NoiseConfig(enabled=False))
    assert not frame.mask.any()
    pts_S = transform_points(invert_transform(world.workspace.T_WS) @ T_WC, back_project(frame.depth_m, frame.K))
    inside = (np.abs(pts_S[:, 0] - 0.15) < 0.3) & (np.abs(pts_S[:, 1] - 0.15) < 0.3)
    assert inside.sum() > 10_000
    assert np.abs(pts_S[inside, 2] - world.workspace.table_height_S_m).max() < 1e-3


def test_noise_model_is_multiplicative_and_correlated(world: SimWorld) -> None:
    world.new_scene(SceneConfig(num_objects=0), seed=0)
    intr = CameraIntrinsics()
    T_WC = camera_pose_on_sphere(world.workspace, 0.6, math.pi / 3, 0.0)
    clean = world.render_depth(intr, T_WC, NoiseConfig(enabled=False)).depth_m
    noisy = world.render_depth(intr, T_WC, NoiseConfig()).depth_m
    valid = clean > 0
    assert ((noisy > 0) == valid).all()
    err = (noisy - clean)[valid]
    assert 0.001 < np.abs(err).mean() < 0.1
    # neighbouring pixels share the Gaussian field: their errors correlate strongly
    e = np.where(valid, noisy - clean, np.nan)
    a, b = e[:, :-1].ravel(), e[:, 1:].ravel()
    ok = np.isfinite(a) & np.isfinite(b)
    assert np.corrcoef(a[ok], b[ok])[0, 1] > 0.9


def test_quaternion_round_trip() -> None:
    q = np.array([0.1, -0.7, 0.3, 0.6])
    q /= np.linalg.norm(q)
    back = matrix_to_quat_xyzw(quat_xyzw_to_matrix(q))
    assert np.allclose(back, q if q[3] >= 0 else -q)


def _box_grasp(world: SimWorld) -> tuple[np.ndarray, float]:
    (body,) = world.objects
    pos_S = world.object_position_S(body)
    _, orn = pb.getBasePositionAndOrientation(body, physicsClientId=world.client)
    box_x_axis = (invert_transform(world.workspace.T_WS)[:3, :3] @ quat_xyzw_to_matrix(np.array(orn)))[:, 0]
    psi = math.atan2(box_x_axis[1], box_x_axis[0])
    top = world.workspace.table_height_S_m + 0.08
    return np.array([pos_S[0], pos_S[1], top - 0.03]), psi + math.pi / 2  # close across the 5 cm side


def test_grasp_on_a_single_box_succeeds_and_air_fails(world: SimWorld) -> None:
    world.new_scene(_single("box"), seed=3)
    hand = FrankaHand(world)
    state = world.save_state()
    x_S, yaw = _box_grasp(world)
    result = hand.execute(x_S, yaw)
    assert result.success and result.outcome == GraspOutcome.SUCCESS and result.object_id in world.objects
    assert 0.03 < result.opening_m < 0.06  # holding the 5 cm side
    world.restore_state(state)
    air = hand.execute(np.array([0.02, 0.02, 0.2]), 0.0)
    assert not air.success and air.outcome == GraspOutcome.MISSED
    world.restore_state(state)
    into_table = hand.execute(np.array([0.02, 0.02, 0.03]), 0.0)  # 2 cm into the table: collision on the way
    assert not into_table.success and into_table.outcome == GraspOutcome.COLLISION_APPROACH
    assert into_table.touched == ("table",) and result.touched == () and air.touched == ()
    assert result.contact_S is None and into_table.contact_S[2] == pytest.approx(world.workspace.table_height_S_m,
                                                                                abs=0.005)
    world.restore_state(state)
    off_side = x_S + 0.02 * np.array([-math.sin(yaw), math.cos(yaw), 0.0])  # a finger comes down on the box's top
    on_top = hand.execute(off_side, yaw)
    assert on_top.outcome == GraspOutcome.COLLISION_APPROACH and on_top.touched == ("target",)
    world.restore_state(state)
    beside = hand.execute(x_S + 0.05 * np.array([-math.sin(yaw), math.cos(yaw), 0.0]), yaw)  # grasp point off the box
    assert beside.outcome == GraspOutcome.COLLISION_APPROACH and beside.touched == ("other object",)


class ScriptedPolicy:
    """Air first, then the box: two grasps, one success, one object cleared."""

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self.calls = 0

    def __call__(self, observation: Observation) -> Grasp | None:
        self.calls += 1
        if self.calls == 1:
            return Grasp(np.array([0.02, 0.02, 0.2]), 0.0)
        x_S, yaw = _box_grasp(self.world)
        return Grasp(x_S, yaw)


class AlwaysAir:
    def __call__(self, observation: Observation) -> Grasp | None:
        return Grasp(np.array([0.02, 0.28, 0.2]), 0.0)


class TableDiver:
    def __call__(self, observation: Observation) -> Grasp | None:
        return Grasp(np.array([0.02, 0.02, 0.03]), 0.0)  # 2 cm into the table


def test_harness_metrics_are_exact_on_scripted_policies(world: SimWorld) -> None:
    cfg = HarnessConfig(scene=_single("box"), noise=NoiseConfig(enabled=False))
    a = run_round(world, ScriptedPolicy(world), cfg, 0)
    assert [x["success"] for x in a.attempts] == [False, True]
    assert (a.objects_placed, a.objects_cleared, a.end_reason) == (1, 1, "cleared")
    b = run_round(world, AlwaysAir(), cfg, 1)
    assert len(b.attempts) == 2 and b.objects_cleared == 0 and b.end_reason == "2 consecutive failures"
    s = summarize([a, b])
    assert (s["grasps"], s["successes"], s["objects_placed"], s["objects_cleared"]) == (4, 1, 2, 1)
    assert s["success_rate"] == 0.25 and s["percent_cleared"] == 50.0
    assert s["success_rate_ci95"] == pytest.approx(list(wilson_interval(1, 4)))
    assert s["outcomes"] == {"missed": 3, "success": 1} and s["touched"] == {}
    into_table = replace(cfg, max_attempts_per_round=1)
    c = run_round(world, TableDiver(), into_table, 2)
    assert c.attempts[0]["touched"] == ["table"] and "touched" not in a.attempts[0]
    assert len(c.attempts[0]["contact_S"]) == 3 and "contact_S" not in a.attempts[1]
    assert summarize([a, c])["touched"] == {"collision_on_approach: table": 1}


class RememberingPolicy(ScriptedPolicy):
    """ScriptedPolicy that keeps what the harness tells a policy that remembers its round."""

    def __init__(self, world: SimWorld) -> None:
        super().__init__(world)
        self.events: list[object] = []

    def start_round(self) -> None:
        self.events.append("start")

    def record_outcome(self, grasp: Grasp, success: bool) -> None:
        self.events.append((tuple(np.round(grasp.x_S, 3)), success))


def test_the_harness_tells_a_remembering_policy_its_round_and_every_outcome(world: SimWorld) -> None:
    cfg = HarnessConfig(scene=_single("box"), noise=NoiseConfig(enabled=False))
    policy = RememberingPolicy(world)
    log = run_round(world, policy, cfg, 0)
    assert policy.events[0] == "start" and len(policy.events) == 1 + len(log.attempts) == 3
    assert policy.events[1] == ((0.02, 0.02, 0.2), False) and policy.events[2][1] is True


class InformingPolicy(ScriptedPolicy):
    """ScriptedPolicy whose grasps carry what it knew of them (one number not finite)."""

    def __call__(self, observation: Observation) -> Grasp | None:
        grasp = super().__call__(observation)
        return Grasp(grasp.x_S, grasp.yaw_rad, {"p": 0.1234567 * self.calls, "spread": float("nan")})


def test_the_run_record_keeps_the_policys_finite_numbers_of_each_grasp(world: SimWorld) -> None:
    cfg = HarnessConfig(scene=_single("box"), noise=NoiseConfig(enabled=False))
    log = run_round(world, InformingPolicy(world), cfg, 0)
    assert [a["info"] for a in log.attempts] == [{"p": 0.12346}, {"p": 0.24691}]
    assert "info" not in run_round(world, ScriptedPolicy(world), cfg, 0).attempts[0]


def test_wilson_interval_known_values() -> None:
    lo, hi = wilson_interval(81, 100)
    assert lo == pytest.approx(0.7222, abs=1e-3) and hi == pytest.approx(0.8749, abs=1e-3)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_heuristic_grasps_a_lone_box(world: SimWorld) -> None:
    cfg = HarnessConfig(scene=_single("box"), noise=NoiseConfig(enabled=False))
    log = run_round(world, HeuristicPolicy(), cfg, 5)
    assert log.attempts and log.attempts[0]["success"], log.attempts


def test_generator_writes_resumes_and_reads_back(tmp_path: Path) -> None:
    cfg = DataConfig(grasps_per_scene=4, num_occupancy_queries=256, scenes_per_shard=1, seed=11,
                     scene=SceneConfig(object_set="test", num_objects=2))
    manifest = generate(tmp_path, 2, cfg, workers=1, show_progress=False)
    assert manifest["this_run"]["scenes"] == 2 and manifest["this_run"]["grasp_trials"] == 8
    first = load_shard(tmp_path / "shard_00000.npz")
    assert first["depth_mm"].shape == (1, 480, 640) and first["depth_mm"].dtype == np.uint16
    assert first["points_S"].shape == (1, 2048, 3) and first["occ_labels"].shape == (1, 256)
    assert first["grasp_h"].shape == (1, 4, 5)
    assert np.allclose(np.linalg.norm(first["grasp_h"][0, :, 3:], axis=1), 1.0)
    assert first["occ_labels"].any() and not first["occ_labels"].all()
    # resume: only the missing shard is made again, identically
    second_path = tmp_path / "shard_00001.npz"
    before = load_shard(second_path)
    mtime0 = (tmp_path / "shard_00000.npz").stat().st_mtime_ns
    second_path.unlink()
    again = generate(tmp_path, 2, cfg, workers=1, show_progress=False)
    assert again["this_run"]["scenes"] == 1
    assert (tmp_path / "shard_00000.npz").stat().st_mtime_ns == mtime0
    after = load_shard(second_path)
    for key in ("depth_mm", "points_S", "occ_labels", "grasp_h", "grasp_success"):
        assert np.array_equal(before[key], after[key]), key
    # a resume with every shard made keeps the record of the run that made them (the model card cites its time)
    assert generate(tmp_path, 2, cfg, workers=1, show_progress=False)["this_run"] == again["this_run"]
    with pytest.raises(ValueError, match="another config"):
        generate(tmp_path, 2, DataConfig(seed=12, scenes_per_shard=1), workers=1, show_progress=False)


@pytest.mark.slow
def test_harness_and_generator_command_lines(tmp_path: Path) -> None:
    """The two commands a user runs on their own objects write their outputs (a tiny run each)."""
    import json
    import subprocess
    import sys

    box = str(FIXTURES / "box.urdf")
    out = subprocess.run([sys.executable, "-m", "sim_bridge.sim.harness", "--rounds", "2", "--objects", box,
                          "--num-objects", "1", "--scale-range", "1", "1", "--out", str(tmp_path / "h")],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "heuristic  success" in out.stdout and "random     success" in out.stdout
    for policy in ("random", "heuristic"):
        summary = json.loads((tmp_path / "h" / policy / "summary.json").read_text())
        assert summary["rounds"] == 2 and summary["objects_placed"] == 2
        assert len((tmp_path / "h" / policy / "rounds.jsonl").read_text().splitlines()) == 2
    assert (tmp_path / "h" / "summary.png").read_bytes()[:4] == b"\x89PNG"
    gen = subprocess.run([sys.executable, "-m", "sim_bridge.sim.datagen", "--out", str(tmp_path / "d"), "--scenes", "1",
                          "--workers", "1", "--grasps-per-scene", "2", "--queries", "64", "--objects", box,
                          "--num-objects", "1"], capture_output=True, text=True, timeout=600)
    assert gen.returncode == 0, gen.stderr
    assert "trials/s" in gen.stdout
    manifest = json.loads((tmp_path / "d" / "manifest.json").read_text())
    assert manifest["schema_version"] == 2 and manifest["num_shards"] == 1
    assert load_shard(tmp_path / "d" / "shard_00000.npz")["grasp_h"].shape == (1, 2, 5)


@pytest.mark.slow
def test_evidence_command_writes_its_figures(tmp_path: Path) -> None:
    """The evidence command runs on the shipped weights (one scene of each kind, 2 grasps per source)."""
    import json
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "sim_bridge.sim.evidence", "--scenes", "1", "--single-object-scenes", "1",
                          "--grasps", "2", "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "prior samples within 1 cm of a surface" in out.stdout
    evidence = json.loads((tmp_path / "evidence.json").read_text())
    assert set(evidence["grasp_success"]) == {"uniform", "prior", "posterior", "map"}
    assert evidence["grasp_success"]["prior"]["grasps"] == 2 and evidence["grasp_success"]["map"]["grasps"] == 1
    for png in ("position_posterior_corner.png", "orientation_histograms.png"):
        assert (tmp_path / png).read_bytes()[:4] == b"\x89PNG"
