"""Training data of several cameras: datagen's extra frames (sim_bridge.sim.extra_views), their pooled U-Net clouds
(train.recloud --views all) and the per-point rays the training reads (train.common.RAY_FILL, encode_scenes)."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from bayesgrasp_core.frames import camera_centre_S
from bayesgrasp_core.models.convonet import ConvONet, ConvONetConfig
from bayesgrasp_core.perception import CloudConfig
from bayesgrasp_core.train.common import RAY_FILL, RAY_ORIGINS_KEY, load_scenes
from bayesgrasp_core.train.ratio import encode_scenes
from bayesgrasp_core.train.recloud import begun_by_another_unet, recloud_shard, recloud_shard_views
from helpers.block_scene import K, BlockMask, block_shard, camera_down

def test_the_pooled_cloud_takes_both_cameras_points_each_with_its_own_ray() -> None:
    out, kept = recloud_shard_views(block_shard(views=True), BlockMask(), CloudConfig(num_points=64))
    one, _ = recloud_shard(block_shard(views=False), BlockMask(), CloudConfig(num_points=64))
    assert kept == 0 and out["points_valid"][0] == 2 * one["points_valid"][0]
    origins = np.unique(out[RAY_ORIGINS_KEY][0], axis=0)
    assert out[RAY_ORIGINS_KEY].shape == (1, 64, 3) and out[RAY_ORIGINS_KEY].dtype == np.float32
    np.testing.assert_allclose(origins, [[0.15, 0.15, 0.6], [0.25, 0.15, 0.6]], atol=1e-6)
    first = out[RAY_ORIGINS_KEY][0, :, 0] < 0.2  # the first camera's points lie under it, the second's under it
    assert 0 < first.sum() < 64
    assert np.all(np.abs(out["points_S"][0, first, 0] - 0.15) < 0.04)
    assert np.all(np.abs(out["points_S"][0, ~first, 0] - 0.25) < 0.04)
    with pytest.raises(KeyError, match="extra cameras"):
        recloud_shard_views(block_shard(views=False), BlockMask(), CloudConfig(num_points=64))


def test_one_directory_never_mixes_one_camera_and_pooled_clouds(tmp_path) -> None:  # noqa: ANN001
    from bayesgrasp_core.train.recloud import BEGUN_FILE

    out = tmp_path / "out"
    out.mkdir()
    (out / BEGUN_FILE).write_text(json.dumps({"segmenter_sha256": "a" * 64}))  # written before views were named
    assert begun_by_another_unet(out, "a" * 64) is None
    assert "--views first, not all" in begun_by_another_unet(out, "a" * 64, "all")
    (out / BEGUN_FILE).write_text(json.dumps({"segmenter_sha256": "a" * 64, "views": "all"}))
    assert begun_by_another_unet(out, "a" * 64, "all") is None


def test_one_camera_shards_get_their_cameras_rays_beside_pooled_ones(tmp_path) -> None:  # noqa: ANN001
    pooled, _ = recloud_shard_views(block_shard(views=True), BlockMask(), CloudConfig(num_points=64))
    single, _ = recloud_shard(block_shard(views=False), BlockMask(), CloudConfig(num_points=64))
    for name, arrays in (("a", pooled), ("b", single)):
        (tmp_path / name).mkdir()
        np.savez(tmp_path / name / "shard_00000.npz", schema_version=np.int32(2), **arrays)
    keys = ["points_S", "T_WC", "T_WS"]
    data = load_scenes([tmp_path / "a", tmp_path / "b"], keys, fill=RAY_FILL)
    np.testing.assert_array_equal(data[RAY_ORIGINS_KEY][0], pooled[RAY_ORIGINS_KEY][0])
    np.testing.assert_allclose(data[RAY_ORIGINS_KEY][1], np.broadcast_to([0.15, 0.15, 0.6], (64, 3)), atol=1e-6)
    assert RAY_ORIGINS_KEY not in load_scenes([tmp_path / "b"], keys)  # no fill asked: no rays


def test_one_cameras_rays_encode_as_its_viewpoint() -> None:
    torch.manual_seed(0)
    net = ConvONet(ConvONetConfig(resolution=16, feature_dim=8, hidden_dim=16, unet_depth=2, view_inputs=True)).eval()
    points = np.random.default_rng(0).uniform(0.05, 0.25, (3, 128, 3)).astype(np.float32)
    T_WC, T_WS = np.stack([camera_down(0.1 * k) for k in range(3)]), np.stack([np.eye(4)] * 3)
    rays = RAY_FILL[RAY_ORIGINS_KEY]({"points_S": points, "T_WC": T_WC, "T_WS": T_WS})
    a = encode_scenes(net, points, T_WC=T_WC, T_WS=T_WS)
    b = encode_scenes(net, points, T_WC=T_WC, T_WS=T_WS, ray_origins_S=rays)
    far = rays.copy()
    far[:, ::2] = camera_centre_S(camera_down(0.9), np.eye(4))  # half the points seen from elsewhere
    c = encode_scenes(net, points, T_WC=T_WC, T_WS=T_WS, ray_origins_S=far.astype(np.float32))
    assert all(torch.equal(x, y) for x, y in zip(a.as_tuple(), b.as_tuple()))
    assert not torch.allclose(a.as_tuple()[0], c.as_tuple()[0])


def test_datagen_records_the_camera_across_the_workspace_and_keeps_the_first_views_arrays(world) -> None:  # noqa: ANN001
    from sim_bridge.sim.datagen import DataConfig, generate_scene
    from sim_bridge.sim.world import SimWorld

    cfg = DataConfig(grasps_per_scene=4)
    both = generate_scene(world, replace(cfg, extra_view_azimuths_rad=(math.pi,)), 11)
    other = SimWorld(seed=0)  # the fixture's twin: the same noise generator
    try:
        plain = generate_scene(other, cfg, 11)
    finally:
        other.close()
    assert set(both) - set(plain) == {"view_depth_mm", "view_mask", "view_T_WC"}
    for key, value in plain.items():
        np.testing.assert_array_equal(value, both[key], err_msg=key)
    assert both["view_depth_mm"].shape == (1, 480, 640) and both["view_depth_mm"].dtype == np.uint16
    assert both["view_mask"][0].sum() > 500
    first, second = both["T_WC"][:3, 3], both["view_T_WC"][0, :3, 3]
    centre_xy = world.workspace.T_WS[:2, 3] + 0.15  # the workspace is 0.3 m square, S at its corner
    np.testing.assert_allclose(first[:2] + second[:2], 2 * centre_xy, atol=1e-9)  # mirrored about the centre
    assert abs(first[2] - second[2]) < 1e-9
    with pytest.raises(ValueError, match="finite"):
        DataConfig(extra_view_azimuths_rad=(math.nan,))


def test_test_figures_sets_weights_beside_each_other_on_one_camera_and_pooled_sets(tmp_path) -> None:  # noqa: ANN001
    from bayesgrasp_core.grasp_models import DEFAULT_WEIGHTS_DIR
    from bayesgrasp_core.train.test_figures import main, render

    rng = np.random.default_rng(0)
    for name, pooled in (("one", False), ("two", True)):
        arrays, _ = (recloud_shard_views if pooled else recloud_shard)(block_shard(views=pooled), BlockMask(),
                                                                        CloudConfig(num_points=64))
        arrays.update(occ_points_S=rng.uniform(0.0, 0.3, (1, 32, 3)).astype(np.float32),
                      occ_labels=rng.random((1, 32)) < 0.3,
                      grasp_h=np.concatenate([rng.uniform(0.05, 0.25, (1, 8, 3)), np.ones((1, 8, 1)),
                                              np.zeros((1, 8, 1))], axis=2).astype(np.float32),
                      grasp_success=np.arange(8)[None] % 2 == 0)
        (tmp_path / name).mkdir()
        np.savez(tmp_path / name / "shard_00000.npz", schema_version=np.int32(2), **arrays)
    out = tmp_path / "figures.json"
    assert main(["--weights", "shipped", str(DEFAULT_WEIGHTS_DIR), "--test", "one camera", str(tmp_path / "one"),
                 "--test", "pooled", str(tmp_path / "two"), "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert [(r["weights"], r["test"]) for r in result["rows"]] == [("shipped", "one camera"), ("shipped", "pooled")]
    for row in result["rows"]:
        assert 0.0 <= row["iou_uniform_queries"] <= 1.0 and 0.0 <= row["ensemble_auc"] <= 1.0 and row["trials"] == 8
    assert len(render(result)) == 4 + 2
    with pytest.raises(SystemExit):
        main(["--weights", "shipped", str(tmp_path / "none"), "--test", "one", str(tmp_path / "one"), "--out", str(out)])


def test_table_scale_iou_sets_the_four_clouds_side_by_side(tmp_path) -> None:  # noqa: ANN001
    from bayesgrasp_core.grasp_models import DEFAULT_WEIGHTS_DIR
    from bayesgrasp_core.train.table_scale_iou import SETTINGS, main, render

    rng = np.random.default_rng(0)
    arrays = block_shard(views=True)
    arrays["mask"] = BlockMask().mask(arrays["depth_mm"][0])[None]
    arrays["view_mask"] = arrays["mask"][:, None]
    arrays["view_depth_mm"] = np.round(arrays["view_depth_mm"] * 1.02).astype(np.uint16)  # the second frame scaled
    arrays.update(occ_points_S=rng.uniform(0.0, 0.3, (1, 32, 3)).astype(np.float32), occ_labels=rng.random((1, 32)) < 0.3)
    data = tmp_path / "data"
    data.mkdir()
    np.savez(data / "shard_00000.npz", schema_version=np.int32(2), **arrays)
    out = tmp_path / "iou.json"
    assert main(["--weights", str(DEFAULT_WEIGHTS_DIR), "--data", str(data), "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert list(result["settings"]) == list(SETTINGS) and result["scenes"] == 1
    assert result["scale_mean"] == pytest.approx(1.01, abs=2e-3)  # frames scaled by 1 and 1.02
    assert len(render(result)) == 4 + len(SETTINGS)
    arrays["view_mask"][:] = True  # the second camera sees no table: no scene is left
    np.savez(data / "shard_00000.npz", schema_version=np.int32(2), **arrays)
    with pytest.raises(SystemExit):
        main(["--weights", str(DEFAULT_WEIGHTS_DIR), "--data", str(data), "--out", str(out)])
