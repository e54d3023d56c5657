r"""A data set's object clouds re-made with a U-Net, so that the models learn from the clouds they serve (issue 11).

``python -m bayesgrasp_core.train.recloud --data data/round12_packed_top --weights weights/candidates/round12
--out data/round12_packed_top_unet``

The data engine's shards hold each scene's frame (``depth_mm``, the noisy depth rounded to millimetres, ``K``,
``T_WC``, ``T_WS``) and its object cloud ``points_S``, back-projected under the simulator's object mask. plan()
serves the cloud of the U-Net's mask instead (:func:`bayesgrasp_core.perception.depth_to_cloud_S` under
:meth:`bayesgrasp_core.posterior.Segmenter.mask`), and the two differ where the U-Net errs (docs/training.md, "The
occupancy gate, and what the segmentation costs"). This writes a copy of every shard whose ``points_S`` (and
``points_valid``, the valid object points it came from) are the weights' U-Net cloud of the same frame; every other
array (the occupancy queries and labels, the grasp trials) is the shard's. A scene whose U-Net mask leaves too few
points keeps its shard cloud and counts in ``kept_true_mask_this_run`` of the manifest's ``recloud`` entry.
Resumable: shards already written are skipped. ``recloud.json`` in the output, written before the first shard, names
the U-Net by the sha256 of its ``segmenter.safetensors`` (also in the manifest's entry): a resume into a directory
another U-Net began is refused, so that one directory never mixes two U-Nets' clouds (weights directories that share
their U-Net, as round 12's candidates do, share its directories).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bayesgrasp_core.perception import CloudConfig, PerceptionError, depth_to_cloud_S
from bayesgrasp_core.posterior import GraspModels, Segmenter, WeightsError

__all__ = ["recloud_shard", "segmenter_sha256", "main"]

SEGMENTER_FILE = "segmenter.safetensors"
BEGUN_FILE = "recloud.json"
"""Written into the output before its first shard: which U-Net (``segmenter_sha256``) makes its clouds."""


def recloud_shard(arrays: dict[str, np.ndarray], segmenter: Segmenter,
                  config: CloudConfig) -> tuple[dict[str, np.ndarray], int]:
    """One shard's arrays with ``points_S`` (S, N, 3) and ``points_valid`` (S,) re-made from the U-Net's masks of its
    frames; and how many scenes kept their shard cloud (too few points under the U-Net's mask)."""
    out = dict(arrays)
    points, valid = arrays["points_S"].copy(), arrays["points_valid"].copy()
    kept = 0
    for s in range(len(points)):
        depth_m = arrays["depth_mm"][s].astype(np.float64) / 1000.0
        try:
            cloud_S, n = depth_to_cloud_S(depth_m, segmenter.mask(depth_m), arrays["K"][s], arrays["T_WC"][s],
                                          arrays["T_WS"][s], config)
        except PerceptionError:
            kept += 1
            continue
        points[s], valid[s] = cloud_S, n
    out["points_S"], out["points_valid"] = points.astype(arrays["points_S"].dtype), valid
    return out, kept


def segmenter_sha256(weights_dir: Path) -> str:
    """sha256 (hex) of a weights directory's U-Net file: the same U-Net gives the same value wherever it lies."""
    return hashlib.sha256((weights_dir / SEGMENTER_FILE).read_bytes()).hexdigest()


def begun_by_another_unet(out: Path, sha256: str) -> str | None:
    """The reason a resume into ``out`` would mix two U-Nets' clouds, or None (a new directory, the same U-Net, or
    one written before the U-Net was named)."""
    begun = out / BEGUN_FILE
    if not begun.is_file():
        return None
    try:
        before = json.loads(begun.read_text())["segmenter_sha256"]
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        return f"{begun} is not readable ({err!r}); remove {out} to re-make it"
    if before == sha256:
        return None
    return (f"{out} holds clouds of another U-Net (segmenter sha256 {before[:12]}..., these weights' {sha256[:12]}...);"
            " remove it or choose another --out")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, required=True, help="a data-engine directory (shards and manifest)")
    parser.add_argument("--weights", type=Path, required=True, help="whose U-Net makes the clouds")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    shards = sorted(args.data.glob("shard_*.npz"))
    if not shards or not (args.data / "manifest.json").is_file():
        parser.error(f"{args.data}: no shard_*.npz and manifest.json (a data-engine directory)")
    if args.out.resolve() == args.data.resolve():
        parser.error("--out must differ from --data")
    try:
        models = GraspModels.load(args.weights)
    except (WeightsError, OSError) as err:
        parser.error(str(err))
    if not (args.weights / SEGMENTER_FILE).is_file():
        parser.error(f"{args.weights}: no {SEGMENTER_FILE} (the U-Net that makes the clouds)")
    sha256 = segmenter_sha256(args.weights)
    reason = begun_by_another_unet(args.out, sha256)
    if reason:
        parser.error(reason)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / BEGUN_FILE).write_text(json.dumps({"segmenter_sha256": sha256, "weights": str(args.weights)}))
    kept = 0
    for path in tqdm(shards, desc=f"recloud {args.data.name}", unit="shard"):
        target = args.out / path.name
        if target.exists():
            continue
        with np.load(path) as data:
            arrays = {k: data[k] for k in data.files}
        config = CloudConfig(num_points=arrays["points_S"].shape[1])
        arrays, k = recloud_shard(arrays, models.segmenter, config)
        kept += k
        np.savez_compressed(args.out / f".{path.name}", **arrays)  # written whole, then named: a resume never
        (args.out / f".{path.name}").rename(target)  # meets half a shard
    manifest = json.loads((args.data / "manifest.json").read_text())
    manifest["recloud"] = {"source": str(args.data), "weights": str(args.weights),
                           "weights_fingerprint": models.fingerprint(), "segmenter_sha256": sha256,
                           "kept_true_mask_this_run": kept}
    (args.out / "manifest.json").write_text(json.dumps(manifest, indent=2))
    print(f"wrote {args.out}: {len(shards)} shards, {kept} scenes kept their shard cloud in this run")
    return 0


if __name__ == "__main__":
    sys.exit(main())
