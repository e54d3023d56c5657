"""bayesgrasp_core.train.recloud: a shard's object clouds re-made under a U-Net's masks, everything else kept."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bayesgrasp_core.perception import CloudConfig
from bayesgrasp_core.train.recloud import main, recloud_shard


class BlockMask:
    """A stand-in U-Net: the block's pixels (rows 40-79, columns 60-99) as objects, or none."""

    def __init__(self, empty: bool = False) -> None:
        self.empty = empty

    def mask(self, depth_m: np.ndarray) -> np.ndarray:
        out = np.zeros(depth_m.shape, dtype=bool)
        if not self.empty:
            out[40:80, 60:100] = True
        return out


def _shard() -> dict[str, np.ndarray]:
    """One scene: a 4 cm block seen from above (depth 0.51 m on a 0.55 m table), a shard cloud of zeros."""
    K = np.array([[300.0, 0, 80], [0, 300.0, 60], [0, 0, 1]])
    T_WC = np.eye(4)
    T_WC[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking down
    T_WC[:3, 3] = [0.15, 0.15, 0.6]
    depth_mm = np.full((1, 120, 160), 550, dtype=np.uint16)
    depth_mm[0, 40:80, 60:100] = 510
    return {"depth_mm": depth_mm, "K": K[None], "T_WC": T_WC[None], "T_WS": np.eye(4)[None],
            "points_S": np.zeros((1, 64, 3), dtype=np.float32), "points_valid": np.array([7]),
            "grasp_success": np.array([[True, False]])}


def test_the_cloud_is_the_masks_and_the_rest_of_the_shard_is_kept() -> None:
    arrays = _shard()
    out, kept = recloud_shard(arrays, BlockMask(), CloudConfig(num_points=64))
    assert kept == 0 and out["points_S"].shape == (1, 64, 3) and out["points_S"].dtype == np.float32
    assert np.allclose(out["points_S"][0, :, 2], 0.09, atol=1e-6) and out["points_valid"][0] == 1600
    assert np.array_equal(out["grasp_success"], arrays["grasp_success"]) and arrays["points_valid"][0] == 7
    out, kept = recloud_shard(arrays, BlockMask(empty=True), CloudConfig(num_points=64))
    assert kept == 1 and np.array_equal(out["points_S"], arrays["points_S"])  # no object: the shard's cloud


def test_a_directory_without_shards_or_the_same_out_is_refused(tmp_path) -> None:  # noqa: ANN001
    with pytest.raises(SystemExit):
        main(["--data", str(tmp_path), "--weights", str(tmp_path), "--out", str(tmp_path / "out")])


def test_a_resume_into_another_unets_directory_is_refused(tmp_path) -> None:  # noqa: ANN001
    from bayesgrasp_core.train.recloud import BEGUN_FILE, begun_by_another_unet, segmenter_sha256

    weights = tmp_path / "weights"
    weights.mkdir()
    (weights / "segmenter.safetensors").write_bytes(b"unet a")
    sha_a = segmenter_sha256(weights)
    out = tmp_path / "out"
    assert begun_by_another_unet(out, sha_a) is None  # a new directory
    out.mkdir()
    (out / BEGUN_FILE).write_text(json.dumps({"segmenter_sha256": sha_a}))
    assert begun_by_another_unet(out, sha_a) is None  # the same U-Net resumes
    (weights / "segmenter.safetensors").write_bytes(b"unet b")
    reason = begun_by_another_unet(out, segmenter_sha256(weights))
    assert reason is not None and "another U-Net" in reason and sha_a[:12] in reason
    (out / BEGUN_FILE).write_text("{not json")
    assert "not readable" in begun_by_another_unet(out, sha_a)


def test_main_names_the_unet_before_the_first_shard_and_refuses_another(tmp_path, monkeypatch) -> None:  # noqa: ANN001
    import bayesgrasp_core.train.recloud as recloud

    data = tmp_path / "data"
    data.mkdir()
    np.savez_compressed(data / "shard_00000.npz", **_shard())
    (data / "manifest.json").write_text(json.dumps({"scenes": 1}))
    weights = tmp_path / "weights"
    weights.mkdir()
    (weights / "segmenter.safetensors").write_bytes(b"unet a")

    class Models:
        segmenter = BlockMask()

        def fingerprint(self) -> str:
            return "f" * 64

    monkeypatch.setattr(recloud.GraspModels, "load", staticmethod(lambda _path: Models()))
    out = tmp_path / "out"
    assert main(["--data", str(data), "--weights", str(weights), "--out", str(out)]) == 0
    begun = json.loads((out / recloud.BEGUN_FILE).read_text())
    manifest = json.loads((out / "manifest.json").read_text())
    assert begun["segmenter_sha256"] == manifest["recloud"]["segmenter_sha256"] == recloud.segmenter_sha256(weights)
    with np.load(out / "shard_00000.npz") as shard:
        assert shard["points_valid"][0] == 1600  # the stand-in U-Net's block
    (weights / "segmenter.safetensors").write_bytes(b"unet b")
    with pytest.raises(SystemExit):
        main(["--data", str(data), "--weights", str(weights), "--out", str(out)])
