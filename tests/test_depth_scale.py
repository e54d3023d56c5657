"""A frame's depth scale read off the table and undone (bayesgrasp_core.depth_scale), alone and as
``CloudConfig.table_scale`` inside the cloud extraction, the multi-camera fusion and the benchmark's methods."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from bayesgrasp_core.depth_scale import TableScaleConfig, rescale_points_S, table_depth_scale, undo_table_scale
from bayesgrasp_core.frames import camera_centre_S, make_transform
from bayesgrasp_core.multiview import CameraFrame, fuse_frames
from bayesgrasp_core.perception import CloudConfig, InsufficientPointsError, depth_to_cloud_S, object_points_S
from helpers.block_scene import K, BlockMask, block_shard, camera_down

BLOCK_TOP_S_M = 0.09
"""The block's top: 4 cm above the table (z_S = 0.05), 0.51 m below the camera."""
TABLE = TableScaleConfig(table_height_S_m=0.05)


def _frame() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The block scene's true depth (m), its object mask, T_WC and T_WS."""
    arrays = block_shard(views=False)
    true_m = arrays["depth_mm"][0].astype(np.float64) * 1e-3
    return true_m, BlockMask().mask(true_m), arrays["T_WC"][0], arrays["T_WS"][0]


def test_the_table_gives_back_a_frames_depth_scale_and_undoing_it_restores_the_points() -> None:
    true_m, mask, T_WC, T_WS = _frame()
    scaled_m = 1.03 * true_m
    scale = table_depth_scale(scaled_m, mask, K, T_WC, T_WS)
    assert scale == pytest.approx(1.03, abs=1e-9)
    assert table_depth_scale(true_m, mask, K, T_WC, T_WS) == pytest.approx(1.0, abs=1e-9)
    centre = camera_centre_S(T_WC, T_WS)
    seen = object_points_S(scaled_m, mask, K, T_WC, T_WS)
    np.testing.assert_allclose(rescale_points_S(seen, centre, scale), object_points_S(true_m, mask, K, T_WC, T_WS),
                               atol=1e-9)
    assert np.allclose(rescale_points_S(seen, centre, scale)[:, 2], BLOCK_TOP_S_M)
    with pytest.raises(InsufficientPointsError):
        table_depth_scale(scaled_m, mask, K, T_WC, T_WS, TableScaleConfig(min_table_pixels=10 ** 6))
    with pytest.raises(ValueError, match="finite and positive"):
        rescale_points_S(seen, centre, 0.0)


def test_the_cloud_extraction_undoes_the_scale_only_when_configured() -> None:
    true_m, mask, T_WC, T_WS = _frame()
    cfg = CloudConfig(num_points=64)
    raw, n_raw = depth_to_cloud_S(0.97 * true_m, mask, K, T_WC, T_WS, cfg)
    fixed, n_fixed = depth_to_cloud_S(0.97 * true_m, mask, K, T_WC, T_WS, replace(cfg, table_scale=TABLE))
    assert n_raw == n_fixed == int(mask.sum())
    assert np.allclose(fixed[:, 2], BLOCK_TOP_S_M, atol=1e-6)  # float32 cloud
    assert not np.allclose(raw[:, 2], BLOCK_TOP_S_M, atol=1e-2)  # 3 % of 0.51 m: 1.5 cm too near the camera


def test_a_frame_without_a_trusted_estimate_keeps_its_raw_points() -> None:
    true_m, mask, T_WC, T_WS = _frame()
    seen_m = 1.03 * true_m
    points = object_points_S(seen_m, mask, K, T_WC, T_WS)
    moved, scale = undo_table_scale(points, seen_m, mask, K, T_WC, T_WS, TABLE)
    assert scale == pytest.approx(1.03) and not np.allclose(moved, points)
    everything = np.ones_like(mask)  # every pixel an object: no table pixel
    assert undo_table_scale(points, seen_m, everything, K, T_WC, T_WS, TABLE)[1] is None
    far = 1.3 * true_m  # a 30 % "scale": rather a table not where the configuration says
    same, none = undo_table_scale(points, far, mask, K, T_WC, T_WS, TABLE)
    assert none is None and same is points
    level = make_transform(np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]]), np.array([0.15, 0.15, 0.05]))
    assert undo_table_scale(points, seen_m, mask, K, level, T_WS, TABLE)[1] is None  # looks along the table top
    with pytest.raises(ValueError, match="same"):
        undo_table_scale(points, seen_m, mask[:10], K, T_WC, T_WS, TABLE)


def test_two_cameras_with_different_scales_meet_once_each_is_undone() -> None:
    true_m, mask, T_WC, T_WS = _frame()
    frames = [CameraFrame(1.03 * true_m, K, T_WC), CameraFrame(0.96 * true_m, K, camera_down(0.16))]
    cfg = CloudConfig(num_points=256)
    raw = fuse_frames(frames, [mask, mask], T_WS, cfg)
    fixed = fuse_frames(frames, [mask, mask], T_WS, replace(cfg, table_scale=TABLE))
    assert np.ptp(raw.points_S[:, 2]) > 0.03  # the two tops 3.5 cm apart
    assert np.allclose(fixed.points_S[:, 2], BLOCK_TOP_S_M, atol=1e-6)
    assert fixed.points_per_frame == raw.points_per_frame


def test_the_benchmarks_table_scale_methods_are_their_bases_on_undone_clouds() -> None:
    from bayesgrasp_core.grasp_models import GraspModels
    from sim_bridge.sim.methods import METHODS, TABLE_SCALE_SUFFIX, make_policy

    models = GraspModels.load()
    scaled = [m for m in METHODS if m.endswith(TABLE_SCALE_SUFFIX)]
    assert "full_table_scale" in scaled and "one_ratio_table_scale" in scaled
    for method in scaled:
        base = make_policy(method.removesuffix(TABLE_SCALE_SUFFIX), models)
        policy = make_policy(method, models)
        assert base.config.cloud.table_scale is None
        assert policy.config.cloud.table_scale == TableScaleConfig(table_height_S_m=base.config.table_height_m)
        assert replace(policy.config, cloud=base.config.cloud) == base.config  # nothing else changed
        assert len(policy.models.ratio.members) == len(base.models.ratio.members)


def test_a_configuration_that_cannot_measure_is_refused_with_the_reason() -> None:
    from bayesgrasp_core.depth_scale import served_table_scale

    for bad in ({"table_height_S_m": float("nan")}, {"band_m": 0.0}, {"pixel_stride": 0}, {"min_table_pixels": 0},
                {"max_scale_error": -0.1}):
        with pytest.raises(ValueError):
            TableScaleConfig(**bad)
    assert served_table_scale(False, 0.05) is None
    assert served_table_scale(True, 0.07) == TableScaleConfig(table_height_S_m=0.07)
    with pytest.raises(ValueError, match="table_height_S_m must be finite"):
        served_table_scale(False, float("inf"))


def test_recloud_table_scale_cuts_the_training_clouds_as_served_and_never_mixes_them(tmp_path) -> None:  # noqa: ANN001
    import json

    from bayesgrasp_core.train.recloud import BEGUN_FILE, begun_by_another_unet, recloud_shard

    arrays = block_shard(views=False)
    arrays["depth_mm"] = np.round(arrays["depth_mm"] * 1.03).astype(np.uint16)  # the frame's depth scaled by 3 %
    cfg = CloudConfig(num_points=64)
    raw, _ = recloud_shard(arrays, BlockMask(), cfg)
    fixed, _ = recloud_shard(arrays, BlockMask(), replace(cfg, table_scale=TableScaleConfig()))
    assert np.allclose(fixed["points_S"][0][:, 2], BLOCK_TOP_S_M, atol=2e-3)  # millimetre depth rounding
    assert np.abs(raw["points_S"][0][:, 2] - BLOCK_TOP_S_M).min() > 0.01
    out = tmp_path / "clouds"
    out.mkdir()
    (out / BEGUN_FILE).write_text(json.dumps({"segmenter_sha256": "a" * 64, "views": "first", "table_scale": True}))
    assert begun_by_another_unet(out, "a" * 64, "first", table_scale=True) is None
    assert "depth-scale corrected" in begun_by_another_unet(out, "a" * 64, "first", table_scale=False)
    (out / BEGUN_FILE).write_text(json.dumps({"segmenter_sha256": "a" * 64}))  # written before session 40: raw
    assert "raw clouds" in begun_by_another_unet(out, "a" * 64, "first", table_scale=True)


def test_the_cost_benchmark_sets_every_pixel_beside_the_served_stride(tmp_path) -> None:  # noqa: ANN001
    import json

    from bayesgrasp_core.benchmarks.table_scale_cost import main, render

    arrays = block_shard(views=False)
    arrays["depth_mm"] = np.round(arrays["depth_mm"] * 1.02).astype(np.uint16)
    arrays["mask"] = BlockMask().mask(arrays["depth_mm"][0])[None]
    data = tmp_path / "data"
    data.mkdir()
    np.savez(data / "shard_00000.npz", **arrays)
    out = tmp_path / "cost.json"
    assert main(["--data", str(data), "--out", str(out), "--repeats", "2"]) == 0
    result = json.loads(out.read_text())
    assert result["frames"] == 1 and result["frames_without_table"] == 0 and result["pixel_stride"] == 2
    assert result["max_abs_scale_difference"] < 1e-3  # a flat table: both see 1.02 to the millimetre rounding
    assert set(result["ms"]) == {"served", "all"} and all(v["p50"] > 0 for v in result["ms"].values())
    assert len(render(result)) == 4 + 2
    with pytest.raises(SystemExit):
        main(["--data", str(tmp_path / "none"), "--out", str(out)])
