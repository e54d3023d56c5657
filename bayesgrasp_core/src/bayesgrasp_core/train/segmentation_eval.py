r"""How good are the U-Nets' masks? Pooled precision, recall and IoU against the simulator's masks (issue 11).

``python -m bayesgrasp_core.train.segmentation_eval --weights
shipped=bayesgrasp_core/src/bayesgrasp_core/weights/default tuned=weights/candidates/round12_seg --data data/test_v2
data/gated_test_packed --out docs/benchmarks/segmentation.json``

Over every frame of a data directory (the shards' noisy depth ``depth_mm`` and true object mask ``mask``), with the
predicted mask :math:`\hat M` the U-Net's at its serving threshold on the pixels with a reading, and the pixel counts
pooled over the frames:

.. math:: \mathrm{precision} = \frac{|\hat M \cap M|}{|\hat M|}, \qquad
          \mathrm{recall} = \frac{|\hat M \cap M|}{|M|}, \qquad
          \mathrm{IoU} = \frac{|\hat M \cap M|}{|\hat M \cup M|}.

A predicted pixel that is no object's becomes a point of the object cloud plan() encodes (on the table, or behind
an object's silhouette): the posterior's models learned from clouds of the true mask (docs/training.md, "The occupancy
gate, and what the segmentation costs").
"""

from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path

import numpy as np
import torch

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.posterior import GraspModels, Segmenter, WeightsError
from bayesgrasp_core.train.common import load_scenes, save_json

__all__ = ["mask_counts", "evaluate", "main"]

BATCH = 8
"""Frames per forward pass."""


def mask_counts(segmenter: Segmenter, depth_mm: np.ndarray, masks: np.ndarray) -> dict[str, int]:
    """Pooled pixel counts over frames depth_mm (F, H, W) uint16 millimetres and true masks (F, H, W) bool: the
    predicted, the true and their intersection and union."""
    counts = {"predicted": 0, "true": 0, "intersection": 0, "union": 0}
    with torch.no_grad():
        for i in range(0, len(depth_mm), BATCH):
            depth = torch.from_numpy(depth_mm[i:i + BATCH].astype(np.float32) / 1000.0)
            pred = (torch.sigmoid(segmenter(depth)) > segmenter.config.threshold).numpy() & (depth.numpy() > 0)
            true = masks[i:i + BATCH].astype(bool)
            for key, value in (("predicted", pred), ("true", true), ("intersection", pred & true),
                               ("union", pred | true)):
                counts[key] += int(value.sum())
    return counts


def evaluate(segmenter: Segmenter, directory: Path, max_scenes: int | None = None) -> dict:
    """Precision, recall and IoU (see the module docstring) of one U-Net over one data directory's frames."""
    scenes = load_scenes(directory, ["depth_mm", "mask"], max_scenes)
    c = mask_counts(segmenter, scenes["depth_mm"], scenes["mask"])
    return {"frames": int(len(scenes["mask"])), "precision": c["intersection"] / max(c["predicted"], 1),
            "recall": c["intersection"] / max(c["true"], 1), "iou": c["intersection"] / max(c["union"], 1),
            "counts": c}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--weights", nargs="+", required=True, help="LABEL=DIR: the weights whose U-Net is measured")
    parser.add_argument("--data", nargs="+", type=Path, required=True, help="data directories (frames, true masks)")
    parser.add_argument("--max-scenes", type=int, default=None)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    labelled = [w.split("=", 1) for w in args.weights]
    if any(len(pair) != 2 or not all(pair) for pair in labelled):
        parser.error("--weights takes LABEL=DIR pairs")
    result = {"date": datetime.date.today().isoformat(), "machine": machine_description(),
              "command": "python -m bayesgrasp_core.train.segmentation_eval " + " ".join(
                  sys.argv[1:] if argv is None else argv), "rows": []}
    for label, directory in labelled:
        try:
            models = GraspModels.load(directory)
        except (WeightsError, OSError) as err:
            parser.error(str(err))
        for data in args.data:
            row = {"weights": label, "weights_dir": directory, "fingerprint": models.fingerprint(),
                   "data": str(data), **evaluate(models.segmenter, data, args.max_scenes)}
            result["rows"].append(row)
            print(f"{label} on {data}: precision {row['precision']:.3f}, recall {row['recall']:.3f}, "
                  f"IoU {row['iou']:.3f} ({row['frames']} frames)")
    if args.out is not None:
        save_json(args.out, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
