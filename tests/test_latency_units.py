"""Unit tests of issue 15's pieces, no ROS graph: the fused ratio heads, plan_points, the plan cache, the object
cloud input and frame freshness of DepthCamera, the visualisation messages, plan_latency's frame lookup."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header

from bayesgrasp_core.benchmarks import plan_latency
from bayesgrasp_core.fused_ensemble import ensemble_log_ratio, fused_heads
from bayesgrasp_core.models.ratio import RatioConfig, RatioEnsemble, RatioNet
from bayesgrasp_core.perception import depth_to_cloud_S
from bayesgrasp_core.posterior import GraspModels, GraspPosterior, PlanConfig, plan, plan_points
from bayesgrasp_ros.camera_input import DepthCamera
from bayesgrasp_ros.conversions import points_to_cloud_msg
from bayesgrasp_ros.plan_cache import PlanCache
from bayesgrasp_ros.visualisation import candidate_messages, markers
from bayesgrasp_core.candidates import CandidateConfig
from helpers.fixture_scene import DEPTH, FIXTURE, FIXTURE_PATH, VIEWPOINT_S, cloud, models  # noqa: F401 (fixtures)
from helpers.msg_strategies import grasp_requests, messages, object_clouds


def test_fused_heads_equal_the_ensemble_values_and_gradients(models: GraspModels, cloud: np.ndarray) -> None:
    post = GraspPosterior(models, cloud, viewpoint_S=VIEWPOINT_S)
    h = post.sample_prior(16, torch.Generator().manual_seed(0))[None].requires_grad_(True)
    psi = models.occupancy.point_features(post.planes, h[..., :3])
    reference = models.ratio(post.planes, psi, h)
    (g_ref,) = torch.autograd.grad(reference.sum(), h)
    h2 = h.detach().requires_grad_(True)
    fused = ensemble_log_ratio(models.ratio, post.planes, models.occupancy.point_features(post.planes, h2[..., :3]), h2)
    (g_fused,) = torch.autograd.grad(fused.sum(), h2)
    assert fused_heads(models.ratio) is not None
    torch.testing.assert_close(fused, reference, rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(g_fused, g_ref, rtol=1e-3, atol=1e-3)


@pytest.mark.parametrize("crop_kind,occupancy_inputs", [("xy", False), ("gripper", False), ("gripper", True)])
def test_fused_heads_equal_the_ensemble_for_either_crop(models: GraspModels, cloud: np.ndarray, crop_kind: str,
                                                        occupancy_inputs: bool) -> None:
    torch.manual_seed(1)
    ensemble = RatioEnsemble([RatioNet(RatioConfig(crop_kind=crop_kind, occupancy_inputs=occupancy_inputs))
                              for _ in range(3)])
    ensemble.bind_occupancy(models.occupancy)
    post = GraspPosterior(models, cloud, viewpoint_S=VIEWPOINT_S)
    h = post.sample_prior(8, torch.Generator().manual_seed(1))[None]
    psi = models.occupancy.point_features(post.planes, h[..., :3])
    assert fused_heads(ensemble) is not None
    torch.testing.assert_close(ensemble_log_ratio(ensemble, post.planes, psi, h), ensemble(post.planes, psi, h),
                               rtol=1e-4, atol=1e-4)


def test_an_ensemble_of_another_shape_falls_back_to_its_own_forward() -> None:
    member = RatioNet(RatioConfig())
    member.head = torch.nn.Sequential(torch.nn.Linear(81, 64), torch.nn.Tanh(), torch.nn.Linear(64, 2))
    assert fused_heads(RatioEnsemble([member])) is None


def test_plan_points_is_plan_after_its_cloud_stage(models: GraspModels) -> None:
    cfg = PlanConfig(posterior_chains=2, seed=3)
    full = plan(DEPTH, FIXTURE["K"], FIXTURE["T_WC"], FIXTURE["T_WS"], models, cfg, mask=FIXTURE["mask"])
    points, n = depth_to_cloud_S(DEPTH, FIXTURE["mask"], FIXTURE["K"], FIXTURE["T_WC"], FIXTURE["T_WS"], cfg.cloud)
    from_cloud = plan_points(points, models, cfg, n, viewpoint_S=VIEWPOINT_S)
    np.testing.assert_allclose(from_cloud.h_map, full.h_map, atol=1e-6)
    np.testing.assert_allclose(from_cloud.samples, full.samples, atol=1e-6)
    assert from_cloud.num_object_points == full.num_object_points
    assert {"encoding", "prior_sampling", "map", "frame_to_map"} <= set(from_cloud.timings_ms)


def test_plan_cache_computes_once_for_concurrent_requests() -> None:
    cache: PlanCache[int] = PlanCache(capacity=2)
    release, calls, answers = threading.Event(), [], []

    def compute() -> int:
        calls.append(1)
        release.wait(5.0)
        return 42

    threads = [threading.Thread(target=lambda: answers.append(cache.get("frame-1", compute))) for _ in range(6)]
    for t in threads:
        t.start()
    release.set()
    for t in threads:
        t.join()
    assert len(calls) == 1 and cache.computed == 1
    assert sorted(shared for _, shared in answers) == [False] + [True] * 5
    assert all(value == 42 for value, _ in answers)
    cache.get("frame-2", lambda: 2)
    cache.get("frame-3", lambda: 3)
    assert cache.get("frame-1", lambda: 7) == (7, False)  # evicted: capacity 2


def test_plan_cache_does_not_keep_a_failed_computation() -> None:
    cache: PlanCache[int] = PlanCache()

    def fail() -> int:
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError):
        cache.get("k", fail)
    assert cache.get("k", lambda: 1) == (1, False)


def _cloud_msg(points: np.ndarray, frame_id: str = "workspace", sec: int = 1) -> PointCloud2:
    header = Header(frame_id=frame_id)
    header.stamp.sec = sec
    return points_to_cloud_msg(points, header)


def test_object_cloud_becomes_a_frame_and_bad_clouds_a_reason(cloud: np.ndarray) -> None:
    warnings: list[str] = []
    camera = DepthCamera(warnings.append)
    camera.on_cloud(_cloud_msg(cloud, frame_id="camera_depth_optical_frame"))
    assert camera.frame is None and "not the workspace frame" in camera.last_input_error
    camera.max_cloud_points = 100
    camera.on_cloud(_cloud_msg(cloud))
    assert camera.frame is None and "max_cloud_points" in camera.last_input_error
    camera.max_cloud_points = 4096
    bad = cloud.copy()
    bad[:10] = np.nan
    camera.on_cloud(_cloud_msg(bad))
    assert camera.frame is not None and camera.frame.depth_m is None and camera.frame.points_S.shape == (2038, 3)
    camera.on_cloud(_cloud_msg(np.zeros((0, 3), dtype=np.float32), sec=2))
    assert camera.frame.points_S.shape == (0, 3)


def test_frame_freshness_waits_by_default_and_takes_a_recent_frame_on_request(cloud: np.ndarray) -> None:
    camera = DepthCamera(lambda text: None)
    camera.on_cloud(_cloud_msg(cloud))
    received = camera.frame.received_s
    assert camera.wait_for_frame(received + 0.01, 0.05) is None  # the default: a frame received after the request
    assert camera.wait_for_frame(received + 0.01, 0.05, max_age_s=1.0) is camera.frame
    assert camera.wait_for_frame(received + 2.0, 0.05, max_age_s=1.0) is None  # too old: waits, none comes


@settings(max_examples=150, derandomize=True, deadline=None, suppress_health_check=list(HealthCheck))
@given(msg=messages(PointCloud2))
def test_fuzzed_object_clouds_never_raise(msg: PointCloud2) -> None:
    camera = DepthCamera(lambda text: None)
    camera.on_cloud(msg)
    assert camera.frame is None or camera.frame.points_S.ndim == 2


def test_candidates_and_markers_from_a_plan(models: GraspModels, cloud: np.ndarray) -> None:
    result = plan_points(cloud, models, PlanConfig(posterior_chains=0), viewpoint_S=VIEWPOINT_S)
    header = Header(frame_id="workspace")
    best, candidates = candidate_messages(result, header, 5, CandidateConfig())
    assert 1 <= len(candidates) <= 5 and best.pose.header.frame_id == "workspace"
    array = markers(result, header, max_markers=4)
    assert [m.ns for m in array.markers[1:]] == ["map_gripper"] + ["samples"] * 4
    assert len(array.markers[1].points) == 8


def test_plan_latency_finds_the_fixture_or_asks_for_a_frame(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("BAYESGRASP_ROOT", raising=False)
    found = plan_latency.default_frame()  # beside the source tree (an editable install), not in tmp_path
    assert found is not None and found.resolve() == FIXTURE_PATH.resolve()
    with pytest.raises(SystemExit):
        plan_latency.main(["--frame", str(tmp_path / "missing.npz"), "--out", str(tmp_path / "x.json")])


@settings(max_examples=150, derandomize=True, deadline=None, suppress_health_check=list(HealthCheck))
@given(msg=object_clouds(points_to_cloud_msg(np.random.default_rng(0).uniform(0.05, 0.25, (64, 3)),
                                             Header(frame_id="workspace"))))
def test_hostile_object_clouds_never_raise_and_keep_only_finite_points(msg: PointCloud2) -> None:
    camera = DepthCamera(lambda text: None)
    camera.on_cloud(msg)
    assert camera.frame is None or bool(np.isfinite(camera.frame.points_S).all())


def test_a_cloud_counts_as_received_at_its_depth_frames_stamp(cloud: np.ndarray) -> None:
    camera = DepthCamera(lambda text: None)
    now = {"t": 100.5}
    camera.stamp_clock = lambda: now["t"]
    camera.on_cloud(_cloud_msg(cloud, sec=100))  # stamped 0.5 s ago on the stamps' clock
    import time as _time

    assert 0.5 <= _time.monotonic() - camera.frame.received_s < 0.5 + 0.4  # arithmetic, loose for a loaded CPU
    now["t"] = 1e9  # another clock: on arrival
    camera.on_cloud(_cloud_msg(cloud, sec=101))
    assert _time.monotonic() - camera.frame.received_s < 0.4


@settings(max_examples=100, derandomize=True, deadline=None, suppress_health_check=list(HealthCheck))
@given(request=grasp_requests(__import__("bayesgrasp_interfaces.srv", fromlist=["RequestGrasp"]).RequestGrasp.Request))
def test_max_frame_age_is_refused_exactly_when_negative_or_malformed(request: object) -> None:
    from bayesgrasp_ros.request_limits import check_frame_age

    age = request.max_frame_age
    valid = age.sec >= 0 and 0 <= age.nanosec < 1_000_000_000
    reason = check_frame_age(age.sec, age.nanosec)
    assert (reason is None) == valid
    assert reason is None or "max_frame_age" in reason
