r"""Which occupancy queries the camera could not see: behind the observed surface along the camera's rays.

A query :math:`x_S` maps to the camera's optical frame as :math:`x_C = T_{WC}^{-1} T_{WS} x_S` and to the pixel
:math:`(u, v) = (f_x x / z + c_x, f_y y / z + c_y)` (pinhole, OpenCV axes). It is **occluded** when the observed depth
there is shorter than its own by more than ``margin_m`` (something nearer hides it), when it projects outside the
image, or when the pixel has no reading; otherwise the camera saw it, or saw through it (free space in front of the
surface, or the surface itself within the margin).

One side view leaves the far side of every object occluded; the occupancy network must complete it from the visible
side, and the grasp's position prior p(o = 1 | x, P) (Sec. III-A of the paper) inherits its errors there. Weighting the
occupancy loss on the occluded queries (``bayesgrasp_core.train.occupancy --occluded-weight``) spends the training
where the single view leaves the shape unknown.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from bayesgrasp_core.frames import invert_transform, transform_points
from bayesgrasp_core.train.common import SCHEMA_VERSIONS

__all__ = ["DEFAULT_MARGIN_M", "occluded_queries", "occluded_queries_of"]

DEFAULT_MARGIN_M = 0.005
"""Depth by which a query must lie behind the observed surface to count as hidden (the sensor's noise is ~1-5 mm)."""


def occluded_queries(depth_m: np.ndarray, K: np.ndarray, T_WC: np.ndarray, T_WS: np.ndarray, queries_S: np.ndarray,
                     margin_m: float = DEFAULT_MARGIN_M) -> np.ndarray:
    """(Q,) bool for queries_S (Q, 3) in S (metres): True where the view of depth_m (H, W) metres (0 or non-finite:
    no reading), intrinsics K (3, 3) and camera pose T_WC (4, 4) in W did not see the point (see the module
    docstring); T_WS (4, 4) is the workspace pose in W."""
    x_C = transform_points(invert_transform(T_WC) @ T_WS, queries_S.astype(np.float64))
    z = x_C[:, 2]
    in_front = z > 1e-6
    u = np.where(in_front, K[0, 0] * x_C[:, 0] / np.where(in_front, z, 1.0) + K[0, 2], -1.0)
    v = np.where(in_front, K[1, 1] * x_C[:, 1] / np.where(in_front, z, 1.0) + K[1, 2], -1.0)
    h, w = depth_m.shape
    col, row = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
    inside = in_front & (col >= 0) & (col < w) & (row >= 0) & (row < h)
    observed = np.zeros(len(z))
    observed[inside] = depth_m[row[inside], col[inside]]
    reading = inside & np.isfinite(observed) & (observed > 0)
    return ~reading | (z > observed + margin_m)


def occluded_queries_of(directories: Sequence[Path | str], margin_m: float = DEFAULT_MARGIN_M) -> np.ndarray:
    """(S, Q) bool for every scene of the data sets, in ``load_scenes`` order: which of its occupancy queries
    (``occ_points_S``) its recorded frame (``depth_mm``, ``K``, ``T_WC``, ``T_WS``) did not see."""
    out = []
    for d in directories:
        for path in sorted(Path(d).glob("shard_*.npz")):
            with np.load(path) as data:
                if int(data["schema_version"]) not in SCHEMA_VERSIONS:
                    raise ValueError(f"{path}: schema {int(data['schema_version'])}, this code reads {SCHEMA_VERSIONS}")
                depth_m = data["depth_mm"].astype(np.float64) / 1000.0
                for i in range(len(depth_m)):
                    out.append(occluded_queries(depth_m[i], data["K"][i], data["T_WC"][i], data["T_WS"][i],
                                                data["occ_points_S"][i], margin_m))
    if not out:
        raise FileNotFoundError(f"no shard_*.npz in {', '.join(map(str, directories))}")
    return np.stack(out)
