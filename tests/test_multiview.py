"""Several cameras (bayesgrasp_core.multiview): the pooled cloud and each point's camera centre, the errors, the
occupancy encoder's per-point rays, one frame giving what plan() gives, and the harness's extra views
(HarnessConfig.extra_view_azimuths_rad) reaching the posterior policy."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from bayesgrasp_core.frames import camera_centre_S, make_transform, rot_x
from bayesgrasp_core.models.convonet import ConvONet, ConvONetConfig
from bayesgrasp_core.multiview import CameraFrame, fuse_frames
from bayesgrasp_core.perception import CloudConfig, EmptyMaskError, InsufficientPointsError, depth_to_cloud_S

K = np.array([[100.0, 0.0, 32.0], [0.0, 100.0, 24.0], [0.0, 0.0, 1.0]])
T_WS = make_transform(np.eye(3), np.array([-0.15, -0.15, 0.0]))


def _frame(x_m: float, depth_m: float = 0.5) -> tuple[CameraFrame, np.ndarray]:
    """A camera at (x_m, 0, 0.55) in W looking straight down on a flat surface depth_m below it, and its mask: the
    middle of the image."""
    T_WC = make_transform(rot_x(math.pi), np.array([x_m, 0.0, 0.55]))
    depth = np.full((48, 64), depth_m, dtype=np.float32)
    mask = np.zeros(depth.shape, dtype=bool)
    mask[14:34, 20:44] = True
    return CameraFrame(depth, K, T_WC), mask


def test_one_frame_fuses_to_the_single_frame_cloud() -> None:
    frame, mask = _frame(0.0)
    fused = fuse_frames([frame], [mask], T_WS)
    single, n = depth_to_cloud_S(frame.depth_m, mask, K, frame.T_WC, T_WS)
    np.testing.assert_array_equal(fused.points_S, single)
    assert fused.num_object_points == n == mask.sum() and fused.points_per_frame == (n,)
    np.testing.assert_allclose(fused.ray_origins_S, np.broadcast_to(camera_centre_S(frame.T_WC, T_WS), (2048, 3)),
                               atol=1e-6)


def test_frames_pool_in_order_and_each_point_keeps_its_camera() -> None:
    (a, mask_a), (b, mask_b) = _frame(-0.02), _frame(0.03, depth_m=0.45)
    cfg = CloudConfig(num_points=4096)  # more than the pool: the pool in order, then draws (the rule of one frame)
    fused = fuse_frames([a, b], [mask_a, mask_b], T_WS, cfg)
    n_a, n_b = fused.points_per_frame
    assert n_a == n_b == mask_a.sum() and fused.num_object_points == n_a + n_b
    centre_a, centre_b = camera_centre_S(a.T_WC, T_WS), camera_centre_S(b.T_WC, T_WS)
    np.testing.assert_allclose(fused.ray_origins_S[:n_a], np.broadcast_to(centre_a, (n_a, 3)), atol=1e-6)
    np.testing.assert_allclose(fused.ray_origins_S[n_a:n_a + n_b], np.broadcast_to(centre_b, (n_b, 3)), atol=1e-6)
    assert np.allclose(fused.points_S[n_a:n_a + n_b, 2], 0.10, atol=1e-5)  # camera b sees its surface 5 cm higher
    assert np.allclose(fused.points_S[:n_a, 2], 0.05, atol=1e-5)


def test_a_frame_that_sees_nothing_adds_nothing_and_no_frame_seeing_anything_is_an_empty_workspace() -> None:
    (a, mask_a), (b, mask_b) = _frame(0.0), _frame(0.02)
    empty = np.zeros_like(mask_b)
    fused = fuse_frames([a, b], [mask_a, empty], T_WS)
    assert fused.points_per_frame == (mask_a.sum(), 0)
    with pytest.raises(EmptyMaskError, match="2 frames"):
        fuse_frames([a, b], [np.zeros_like(mask_a), empty], T_WS)
    with pytest.raises(InsufficientPointsError):
        fuse_frames([a, b], [mask_a, empty], T_WS, CloudConfig(min_points=int(mask_a.sum()) + 1))
    with pytest.raises(ValueError, match="masks"):
        fuse_frames([a, b], [mask_a], T_WS)
    with pytest.raises(ValueError, match="at least one"):
        fuse_frames([], [], T_WS)


def test_the_encoder_reads_each_points_own_ray() -> None:
    torch.manual_seed(0)
    occ = ConvONet(ConvONetConfig(resolution=16, view_inputs=True))
    points = torch.tensor([0.1, 0.12, 0.05]) + 0.05 * torch.rand(1, 128, 3)
    view = torch.tensor([[-0.3, 0.15, 0.4]])
    same = occ.encode(points, view, view[:, None, :].expand(1, 128, 3))
    torch.testing.assert_close(same.xy, occ.encode(points, view).xy)
    other = view[:, None, :].expand(1, 128, 3).clone()
    other[:, 64:] = torch.tensor([0.6, 0.15, 0.4])  # half the points seen from the other side
    assert not torch.allclose(occ.encode(points, view, other).xy, same.xy)


def test_one_frame_plans_as_plan_and_the_harness_hands_the_policy_its_extra_views(world) -> None:  # noqa: ANN001
    from helpers.sim_frames import protocol_observation

    from bayesgrasp_core.multiview import plan_frames
    from bayesgrasp_core.posterior import GraspModels, PlanConfig, plan
    from sim_bridge.sim.harness import HarnessConfig, extra_camera_poses_W, run_round
    from sim_bridge.sim.run_records import run_record

    obs = protocol_observation(world, 3002)
    models, cfg = GraspModels.load(), PlanConfig(posterior_chains=0)
    one = plan_frames([CameraFrame(obs.depth_m, obs.K, obs.T_WC)], world.workspace.T_WS, models, cfg)
    np.testing.assert_allclose(one.h_map, plan(obs.depth_m, obs.K, obs.T_WC, world.workspace.T_WS, models, cfg).h_map)

    harness = replace(HarnessConfig(max_attempts_per_round=1), extra_view_azimuths_rad=(math.pi,))
    (T_back,) = extra_camera_poses_W(harness, world.workspace)
    assert np.allclose(T_back[:2, 3], 2 * world.workspace.T_WS[:2, 3] + 0.3 - obs.T_WC[:2, 3])  # across the centre
    seen = []

    def policy(observation):  # noqa: ANN001, ANN202 - records what it saw, plans on both views, no grasp
        seen.append(observation)
        frames = [CameraFrame(observation.depth_m, observation.K, observation.T_WC), *observation.other_views]
        seen.append(plan_frames(frames, observation.workspace.T_WS, models, cfg))

    log = run_round(world, policy, harness, 0)
    assert log.end_reason == "no grasp" and len(seen[0].other_views) == 1
    np.testing.assert_allclose(seen[0].other_views[0].T_WC, T_back)
    both = seen[1]
    assert both.num_object_points > 0 and np.isfinite(both.h_map).all()
    assert "extra_view_azimuths_rad" not in run_record(HarnessConfig())  # old run directories still resume
    assert run_record(harness)["extra_view_azimuths_rad"] == (math.pi,)


def test_the_extra_cameras_points_lie_where_the_protocol_cameras_do(world) -> None:  # noqa: ANN001
    pytest.importorskip("pybullet")
    from scipy.spatial import cKDTree

    from bayesgrasp_core.perception import object_points_S
    from sim_bridge.sim.harness import HarnessConfig, camera_pose_W, extra_camera_poses_W, observe

    cfg = replace(HarnessConfig(), extra_view_azimuths_rad=(math.pi,))
    cfg.noise = replace(cfg.noise, enabled=False)
    world.new_scene(cfg.scene, seed=3002)
    T_front, (T_back,) = camera_pose_W(cfg, world.workspace), extra_camera_poses_W(cfg, world.workspace)
    front, back = observe(world, cfg, T_front), observe(world, cfg, T_back)
    p_front = object_points_S(front.depth_m, front.mask, front.K, T_front, world.workspace.T_WS)
    p_back = object_points_S(back.depth_m, back.mask, back.K, T_back, world.workspace.T_WS)
    gap_m = cKDTree(p_front).query(p_back)[0]
    assert np.percentile(gap_m, 10) < 0.003  # the surfaces both cameras see (the tops) coincide
    assert abs(p_front[:, 2].max() - p_back[:, 2].max()) < 0.003


def test_two_camera_latency_benchmark_times_both_settings_and_refuses_a_one_camera_frame(tmp_path) -> None:  # noqa: ANN001
    import json
    from pathlib import Path

    from bayesgrasp_core.benchmarks import two_camera_latency

    out = tmp_path / "two.json"
    assert two_camera_latency.main(["--repeats", "1", "--threads", "1", "--num-samples", "0", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    for name in ("one_camera", "two_cameras"):
        assert result[name]["stages_ms"]["frame_to_map"]["p50"] > 0.0
    assert result["frame_to_map_p50_ratio"] > 0.0 and result["posterior_chains"] == 0
    assert len(result["object_points_per_camera"]) == 2 and min(result["object_points_per_camera"]) > 0
    one = np.load(Path(__file__).parent / "fixtures" / "scene_test_seed0.npz")
    np.savez(tmp_path / "one.npz", depth_mm=one["depth_mm"], K=one["K"], T_WC=one["T_WC"], T_WS=one["T_WS"])
    with pytest.raises(ValueError, match=r"needs depth_mm \(2, H, W\)"):
        two_camera_latency.main(["--frame", str(tmp_path / "one.npz"), "--repeats", "1", "--out", str(out)])
