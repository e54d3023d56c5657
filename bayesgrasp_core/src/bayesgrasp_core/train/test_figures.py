r"""Test-split figures of several weights on several test sets, side by side: the occupancy IoU and the ratio
ensemble's AUC (figures the training commands print for their own --test; issue 11).

``python -m bayesgrasp_core.train.test_figures --weights LABEL DIR [--weights LABEL DIR ...] --test LABEL DIR
[--test LABEL DIR ...] --out docs/benchmarks/X.json``

For each weights directory and each test set (a data-engine directory, e.g. ``data/test_2v_unet`` and its pooled
clouds ``data/test_2v_unet2v``): the occupancy network's IoU over the uniform queries and over all of them
(:func:`bayesgrasp_core.train.occupancy.occupancy_iou`; the planes of each scene's cloud, each point's ray from its own
camera where the set pools several, ``train.common.RAY_FILL``), and the ensemble's AUC of :math:`f_1` (the mean of
the members' :math:`\log r`, Eq. 5) on the set's trials. The calibration is left to the training commands: it needs
the base rate :math:`p(S=1 \mid P)` of the data each was trained on.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from bayesgrasp_core.grasp_models import GraspModels, WeightsError
from bayesgrasp_core.train.common import (RAY_FILL, RAY_ORIGINS_KEY, VIEW_KEYS, load_scenes, save_measurement,
                                          scene_viewpoints_S)
from bayesgrasp_core.train.occupancy import occupancy_iou
from bayesgrasp_core.train.ratio import encode_scenes, evaluate_ratios

__all__ = ["figures", "render", "main"]

NO_CALIBRATION_RATE = 0.5
"""The base rate handed to evaluate_ratios, whose ECE this module leaves out (its AUC does not depend on it)."""
KEYS = ["points_S", "occ_points_S", "occ_labels", "grasp_h", "grasp_success", *VIEW_KEYS]


def figures(models: GraspModels, scenes: dict[str, np.ndarray]) -> dict[str, float]:
    """IoU (uniform and all queries) and ensemble AUC of models on scenes (load_scenes' arrays of :data:`KEYS`,
    with the rays)."""
    view = scene_viewpoints_S(scenes["T_WC"], scenes["T_WS"]) if models.occupancy.config.view_inputs else None
    rays = scenes[RAY_ORIGINS_KEY] if view is not None else None
    iou = occupancy_iou(models.occupancy, scenes["points_S"], scenes["occ_points_S"], scenes["occ_labels"],
                        viewpoints=view, ray_origins=rays)
    planes = encode_scenes(models.occupancy, scenes["points_S"], T_WC=scenes["T_WC"], T_WS=scenes["T_WS"],
                           ray_origins_S=rays)
    ratio = evaluate_ratios(models.occupancy, list(models.ratio.members), planes, scenes["grasp_h"],
                            scenes["grasp_success"], NO_CALIBRATION_RATE)
    return {"iou_uniform_queries": iou["iou_uniform_queries"], "iou_all_queries": iou["iou_all_queries"],
            "ensemble_auc": ratio["ensemble"]["auc"], "scenes": int(len(scenes["points_S"])), "trials": ratio["test_trials"]}


def render(result: dict) -> list[str]:
    """Markdown lines: the measurement line and one row per weights and test set."""
    lines = [f"Measured {result['date']} on {result['machine']}: the test split's figures of each weights on each "
             "test set (`python -m bayesgrasp_core.train.test_figures`).", "",
             "| weights | test set | occupancy IoU, uniform queries | IoU, all queries | ensemble AUC | trials |",
             "|---|---|---|---|---|---|"]
    for row in result["rows"]:
        lines.append(f"| {row['weights']} | {row['test']} | {row['iou_uniform_queries']:.3f} | "
                     f"{row['iou_all_queries']:.3f} | {row['ensemble_auc']:.3f} | {row['trials']} |")
    return lines


def _pairs(parser: argparse.ArgumentParser, values: list[list[str]], flag: str) -> list[tuple[str, Path]]:
    pairs = []
    for label, path in values:
        if not Path(path).is_dir():
            parser.error(f"{flag} {label}: {path} is not a directory")
        pairs.append((label, Path(path)))
    return pairs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--weights", nargs=2, action="append", required=True, metavar=("LABEL", "DIR"))
    parser.add_argument("--test", nargs=2, action="append", required=True, metavar=("LABEL", "DIR"))
    parser.add_argument("--out", type=Path, required=True, help="the JSON to write")
    args = parser.parse_args(argv)
    weights, tests = _pairs(parser, args.weights, "--weights"), _pairs(parser, args.test, "--test")
    try:
        loaded = [(label, GraspModels.load(path)) for label, path in weights]
    except WeightsError as err:
        parser.error(str(err))
    sets = [(label, path, load_scenes(path, KEYS, fill=RAY_FILL)) for label, path in tests]
    rows = []
    for w_label, models in loaded:
        for t_label, path, scenes in sets:
            row = {"weights": w_label, "weights_fingerprint": models.fingerprint(), "test": t_label,
                   "test_dir": str(path), **figures(models, scenes)}
            rows.append(row)
            print(f"{w_label} on {t_label}: IoU {row['iou_uniform_queries']:.3f} / {row['iou_all_queries']:.3f}, "
                  f"AUC {row['ensemble_auc']:.3f}")
    save_measurement(args.out, {"rows": rows}, render)
    return 0


if __name__ == "__main__":
    sys.exit(main())
