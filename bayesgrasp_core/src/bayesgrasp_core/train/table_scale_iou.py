r"""What each frame's depth scale error costs the occupancy network, one camera and two cameras pooled
(:mod:`bayesgrasp_core.depth_scale`; a measurement for the next lever of a cell with several cameras).

``python -m bayesgrasp_core.train.table_scale_iou --weights DIR --data data/test_2v --out docs/benchmarks/X.json``

On a data set recorded with further cameras (``datagen --extra-view-azimuths``), each scene's clouds under the
simulator's object masks: the first camera's alone and every camera's pooled (each point's ray from its own camera,
P drawn from the pool by :func:`bayesgrasp_core.perception.subsample_indices`), each as recorded and with every frame's
scale estimated from its table pixels and undone (:func:`~bayesgrasp_core.depth_scale.table_depth_scale`). For each,
the weights' occupancy IoU (:func:`bayesgrasp_core.train.occupancy.occupancy_iou`), and the estimated scales' spread.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bayesgrasp_core.depth_scale import TableScaleConfig, rescale_points_S, table_depth_scale
from bayesgrasp_core.frames import camera_centre_S
from bayesgrasp_core.grasp_models import GraspModels, WeightsError
from bayesgrasp_core.perception import CloudConfig, PerceptionError, object_points_S, subsample_indices
from bayesgrasp_core.train.common import MM, load_scenes, save_measurement, scene_viewpoints_S
from bayesgrasp_core.train.occupancy import occupancy_iou

__all__ = ["scene_clouds", "main"]

KEYS = ["occ_points_S", "occ_labels", "T_WC", "T_WS", "depth_mm", "K", "mask", "view_depth_mm", "view_mask",
        "view_T_WC"]
SETTINGS = ("first camera", "first camera, scale undone", "pooled", "pooled, scale undone")


def scene_clouds(arrays: dict[str, np.ndarray], s: int, cloud: CloudConfig,
                 table: TableScaleConfig) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], list[float]]:
    """Scene s's clouds (num_points, 3) and ray origins (num_points, 3) in S per setting of :data:`SETTINGS`, and
    each frame's estimated depth scale. Raises PerceptionError where a frame has no object or no table."""
    frames = [(arrays["depth_mm"][s], arrays["mask"][s], arrays["T_WC"][s]),
              *zip(arrays["view_depth_mm"][s], arrays["view_mask"][s], arrays["view_T_WC"][s])]
    raw, fixed, scales = [], [], []
    for depth_mm, mask, T_WC in frames:
        depth_m = depth_mm.astype(np.float64) * MM
        points = object_points_S(depth_m, mask, arrays["K"][s], T_WC, arrays["T_WS"][s], cloud)
        centre = camera_centre_S(T_WC, arrays["T_WS"][s])
        scale = table_depth_scale(depth_m, mask, arrays["K"][s], T_WC, arrays["T_WS"][s], table)
        scales.append(scale)
        origins = np.broadcast_to(centre, points.shape)
        raw.append((points, origins))
        fixed.append((rescale_points_S(points, centre, scale), origins))

    def drawn(parts: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
        pool, origins = np.concatenate([p for p, _ in parts]), np.concatenate([o for _, o in parts])
        idx = subsample_indices(len(pool), cloud)
        return pool[idx].astype(np.float32), origins[idx].astype(np.float32)

    clouds = dict(zip(SETTINGS, (drawn(raw[:1]), drawn(fixed[:1]), drawn(raw), drawn(fixed))))
    return clouds, scales


def render(result: dict) -> list[str]:
    """Markdown lines: the measurement line and one row per setting."""
    lines = [f"Measured {result['date']} on {result['machine']}: the occupancy IoU of `{result['weights']}` on "
             f"`{result['data']}` ({result['scenes']} scenes, the simulator's masks; `python -m "
             f"bayesgrasp_core.train.table_scale_iou`); the frames' estimated depth scales: mean "
             f"{result['scale_mean']:.4f}, standard deviation {result['scale_std']:.4f}.", "",
             "| cloud | IoU, uniform queries | IoU, all queries |", "|---|---|---|"]
    lines += [f"| {name} | {row['iou_uniform_queries']:.3f} | {row['iou_all_queries']:.3f} |"
              for name, row in result["settings"].items()]
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--weights", type=Path, required=True)
    parser.add_argument("--data", type=Path, required=True, help="a data set with further cameras' frames")
    parser.add_argument("--out", type=Path, required=True, help="the JSON to write")
    args = parser.parse_args(argv)
    try:
        models = GraspModels.load(args.weights)
        arrays = load_scenes(args.data, KEYS)
    except (WeightsError, FileNotFoundError) as err:
        parser.error(str(err))
    except KeyError as err:
        parser.error(f"{args.data}: {err.args[0]} (a data set made by datagen --extra-view-azimuths has every key "
                     "this reads)")
    cloud, table = CloudConfig(), TableScaleConfig()
    per_setting: dict[str, list] = {name: [] for name in SETTINGS}
    kept, scales = [], []
    for s in tqdm(range(len(arrays["K"])), desc="scenes", unit="scene"):
        try:
            clouds, frame_scales = scene_clouds(arrays, s, cloud, table)
        except PerceptionError:
            continue  # no object or no table in a frame: the scene is left out of every setting
        kept.append(s)
        scales += frame_scales
        for name in SETTINGS:
            per_setting[name].append(clouds[name])
    if not kept:
        parser.error(f"{args.data}: no scene whose every frame sees an object and the table")
    idx = np.array(kept)
    view = scene_viewpoints_S(arrays["T_WC"][idx], arrays["T_WS"][idx])
    settings = {}
    for name, rows in per_setting.items():
        points, origins = np.stack([p for p, _ in rows]), np.stack([o for _, o in rows])
        iou = occupancy_iou(models.occupancy, points, arrays["occ_points_S"][idx], arrays["occ_labels"][idx],
                            viewpoints=view if models.occupancy.config.view_inputs else None,
                            ray_origins=origins if models.occupancy.config.view_inputs else None)
        settings[name] = {"iou_uniform_queries": iou["iou_uniform_queries"], "iou_all_queries": iou["iou_all_queries"]}
    save_measurement(args.out, {"weights": str(args.weights), "weights_fingerprint": models.fingerprint(),
                                "data": str(args.data), "scenes": len(kept),
                                "scenes_left_out": len(arrays["K"]) - len(kept), "scale_mean": float(np.mean(scales)),
                                "scale_std": float(np.std(scales)), "settings": settings}, render)
    return 0


if __name__ == "__main__":
    sys.exit(main())
