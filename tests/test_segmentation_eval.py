"""bayesgrasp_core.train.segmentation_eval: pooled precision, recall and IoU of a U-Net's masks against true masks."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from bayesgrasp_core.train.segmentation_eval import main, mask_counts


class LeftHalf:
    """A stand-in U-Net: object logits +10 on the left half of the frame, -10 elsewhere."""

    config = SimpleNamespace(threshold=0.5)

    def __call__(self, depth: torch.Tensor) -> torch.Tensor:
        logits = torch.full(depth.shape, -10.0)
        logits[..., : depth.shape[-1] // 2] = 10.0
        return logits


def test_counts_pool_the_frames_and_never_count_a_pixel_without_reading() -> None:
    depth_mm = np.full((3, 4, 8), 600, dtype=np.uint16)
    depth_mm[0, 0, 0] = 0  # no reading: never predicted
    masks = np.zeros((3, 4, 8), dtype=bool)
    masks[:, :, 2:6] = True  # the true objects: columns 2-5
    c = mask_counts(LeftHalf(), depth_mm, masks)  # predicted: columns 0-3, less the pixel without reading
    assert c == {"predicted": 3 * 16 - 1, "true": 3 * 16, "intersection": 3 * 8, "union": 3 * 24 - 1}


def test_weights_must_come_as_label_and_directory(tmp_path) -> None:  # noqa: ANN001
    with pytest.raises(SystemExit):
        main(["--weights", str(tmp_path), "--data", str(tmp_path)])
