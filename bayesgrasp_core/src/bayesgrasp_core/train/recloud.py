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

``--views all`` (data made with ``datagen --extra-view-azimuths``) pools the U-Net clouds of every recorded camera
instead, as the posterior serves several cameras (:func:`bayesgrasp_core.multiview.fuse_frames`), and adds
``ray_origins_S`` (S, N, 3) float32: each point's own camera centre in S (the occupancy network's rays start there).
A scene whose every mask is empty keeps its shard cloud, its rays from the first camera. ``recloud.json`` names the
views too: one directory never mixes one-camera and pooled clouds.

``--table-scale`` cuts each cloud as the served pipeline does since session 40, with each frame's depth scale read
off the table and undone (``CloudConfig.table_scale``, :mod:`bayesgrasp_core.depth_scale`; the data engine's table
top, 5 cm above S's origin); ``recloud.json`` names it, and one directory never mixes corrected and raw clouds.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bayesgrasp_core.depth_scale import TableScaleConfig
from bayesgrasp_core.frames import camera_centre_S
from bayesgrasp_core.multiview import CameraFrame, fuse_frames
from bayesgrasp_core.perception import CloudConfig, PerceptionError, depth_to_cloud_S
from bayesgrasp_core.posterior import GraspModels, Segmenter, WeightsError
from bayesgrasp_core.train.common import MM, RAY_ORIGINS_KEY

__all__ = ["recloud_shard", "recloud_shard_views", "segmenter_sha256", "VIEWS", "main"]

SEGMENTER_FILE = "segmenter.safetensors"
BEGUN_FILE = "recloud.json"
"""Written into the output before its first shard: which U-Net (``segmenter_sha256``) makes its clouds, of which views."""
VIEWS = ("first", "all")
"""--views: the shard's own frame (the protocol's one camera), or it pooled with the extra cameras' frames."""
VIEW_DEPTH_KEY, VIEW_POSE_KEY = "view_depth_mm", "view_T_WC"


def recloud_shard(arrays: dict[str, np.ndarray], segmenter: Segmenter,
                  config: CloudConfig) -> tuple[dict[str, np.ndarray], int]:
    """One shard's arrays with ``points_S`` (S, N, 3) and ``points_valid`` (S,) re-made from the U-Net's masks of its
    frames; and how many scenes kept their shard cloud (too few points under the U-Net's mask)."""
    out = dict(arrays)
    points, valid = arrays["points_S"].copy(), arrays["points_valid"].copy()
    kept = 0
    for s in range(len(points)):
        depth_m = arrays["depth_mm"][s].astype(np.float64) * MM
        try:
            cloud_S, n = depth_to_cloud_S(depth_m, segmenter.mask(depth_m), arrays["K"][s], arrays["T_WC"][s],
                                          arrays["T_WS"][s], config)
        except PerceptionError:
            kept += 1
            continue
        points[s], valid[s] = cloud_S, n
    out["points_S"], out["points_valid"] = points.astype(arrays["points_S"].dtype), valid
    return out, kept


def recloud_shard_views(arrays: dict[str, np.ndarray], segmenter: Segmenter,
                        config: CloudConfig) -> tuple[dict[str, np.ndarray], int]:
    """One shard's arrays with ``points_S`` (S, N, 3), ``points_valid`` (S,) and ``ray_origins_S`` (S, N, 3) pooled from
    the U-Net's masks of every camera's frame (the shard's and its ``view_*`` frames); and how many scenes kept their
    shard cloud (every mask empty, or too few points). Raises KeyError without the extra cameras' frames."""
    for key in (VIEW_DEPTH_KEY, VIEW_POSE_KEY):
        if key not in arrays:
            raise KeyError(f"no {key}: the shard has no extra cameras (datagen --extra-view-azimuths)")
    out = dict(arrays)
    points, valid = arrays["points_S"].copy(), arrays["points_valid"].copy()
    origins = np.broadcast_to(camera_centre_S(arrays["T_WC"], arrays["T_WS"])[:, None, :], points.shape).copy()
    kept = 0
    for s in range(len(points)):
        depths = [arrays["depth_mm"][s], *arrays[VIEW_DEPTH_KEY][s]]
        poses = [arrays["T_WC"][s], *arrays[VIEW_POSE_KEY][s]]
        frames = [CameraFrame(d.astype(np.float64) * MM, arrays["K"][s], T_WC) for d, T_WC in zip(depths, poses)]
        try:
            fused = fuse_frames(frames, [segmenter.mask(f.depth_m) for f in frames], arrays["T_WS"][s], config)
        except PerceptionError:
            kept += 1
            continue
        points[s], valid[s], origins[s] = fused.points_S, fused.num_object_points, fused.ray_origins_S
    out["points_S"], out["points_valid"] = points.astype(arrays["points_S"].dtype), valid
    out[RAY_ORIGINS_KEY] = origins.astype(np.float32)
    return out, kept


def segmenter_sha256(weights_dir: Path) -> str:
    """sha256 (hex) of a weights directory's U-Net file: the same U-Net gives the same value wherever it lies."""
    return hashlib.sha256((weights_dir / SEGMENTER_FILE).read_bytes()).hexdigest()


def begun_by_another_unet(out: Path, sha256: str, views: str = VIEWS[0], table_scale: bool = False) -> str | None:
    """The reason a resume into ``out`` would mix two U-Nets' clouds (or one-camera and pooled clouds, or raw and
    depth-scale corrected ones), or None (a new directory, the same U-Net, views and correction, or one written
    before the U-Net was named)."""
    begun = out / BEGUN_FILE
    if not begun.is_file():
        return None
    try:
        record = json.loads(begun.read_text())
        before = record["segmenter_sha256"]
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        return f"{begun} is not readable ({err!r}); remove {out} to re-make it"
    if record.get("views", VIEWS[0]) != views:
        return f"{out} holds clouds of --views {record.get('views', VIEWS[0])}, not {views}; choose another --out"
    if bool(record.get("table_scale", False)) != table_scale:
        held = "depth-scale corrected" if record.get("table_scale", False) else "raw"
        return f"{out} holds {held} clouds (--table-scale {'given' if table_scale else 'not given'}); choose another --out"
    if before == sha256:
        return None
    return (f"{out} holds clouds of another U-Net (segmenter sha256 {before[:12]}..., these weights' {sha256[:12]}...);"
            " remove it or choose another --out")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, required=True, help="a data-engine directory (shards and manifest)")
    parser.add_argument("--weights", type=Path, required=True, help="whose U-Net makes the clouds")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--views", choices=VIEWS, default=VIEWS[0],
                        help="first: the shard's own frame (default); all: pooled with its extra cameras' frames")
    parser.add_argument("--table-scale", action="store_true",
                        help="undo each frame's depth scale, read off the table, as the served pipeline does")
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
    reason = begun_by_another_unet(args.out, sha256, args.views, args.table_scale)
    if reason:
        parser.error(reason)
    if args.views == "all":
        with np.load(shards[0]) as first:
            if VIEW_DEPTH_KEY not in first.files:
                parser.error(f"{shards[0]}: no {VIEW_DEPTH_KEY}; --views all needs data made with datagen "
                             "--extra-view-azimuths")
    remake = recloud_shard_views if args.views == "all" else recloud_shard
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / BEGUN_FILE).write_text(json.dumps({"segmenter_sha256": sha256, "weights": str(args.weights),
                                                   "views": args.views, "table_scale": args.table_scale}))
    table = TableScaleConfig() if args.table_scale else None
    kept = 0
    for path in tqdm(shards, desc=f"recloud {args.data.name}", unit="shard"):
        target = args.out / path.name
        if target.exists():
            continue
        with np.load(path) as data:
            arrays = {k: data[k] for k in data.files}
        config = CloudConfig(num_points=arrays["points_S"].shape[1], table_scale=table)
        try:
            arrays, k = remake(arrays, models.segmenter, config)
        except KeyError as err:
            parser.error(f"{path}: {err.args[0]}")
        kept += k
        np.savez_compressed(args.out / f".{path.name}", **arrays)  # written whole, then named: a resume never
        (args.out / f".{path.name}").rename(target)  # meets half a shard
    manifest = json.loads((args.data / "manifest.json").read_text())
    manifest["recloud"] = {"source": str(args.data), "weights": str(args.weights),
                           "weights_fingerprint": models.fingerprint(), "segmenter_sha256": sha256,
                           "views": args.views, "table_scale": args.table_scale, "kept_true_mask_this_run": kept}
    (args.out / "manifest.json").write_text(json.dumps(manifest, indent=2))
    print(f"wrote {args.out}: {len(shards)} shards, {kept} scenes kept their shard cloud in this run")
    return 0


if __name__ == "__main__":
    sys.exit(main())
