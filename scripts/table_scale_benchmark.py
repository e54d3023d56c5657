"""The benchmark with every frame's depth scale read off the table and undone (bayesgrasp_core.depth_scale), before
the correction is part of the served pipeline: a measurement driver (session 39).

    python scripts/table_scale_benchmark.py multiview|perception BENCHMARK_ARGS...

``multiview`` wraps the point extraction of ``bayesgrasp_core.multiview.fuse_frames`` (several cameras,
``--extra-view-azimuths``); ``perception`` wraps that of ``perception.depth_to_cloud_S`` (the one-camera posterior).
Each frame's points are moved back along their rays by ``table_depth_scale``; a frame that sees too little table
keeps its raw points. Everything else is ``python -m sim_bridge.sim.benchmark`` with the given arguments.
"""

import importlib
import sys

from bayesgrasp_core.depth_scale import rescale_points_S, table_depth_scale
from bayesgrasp_core.frames import camera_centre_S
from bayesgrasp_core.perception import PerceptionError

WHERE = {"multiview": "bayesgrasp_core.multiview", "perception": "bayesgrasp_core.perception"}


def patch(module_name: str) -> None:
    """Wrap the module's object_points_S so that each frame's depth scale is undone."""
    module = importlib.import_module(module_name)
    raw = module.object_points_S

    def undone(depth_m, mask, K, T_WC, T_WS, config=None):  # noqa: ANN001, ANN202 - object_points_S's signature
        points = raw(depth_m, mask, K, T_WC, T_WS, config)
        try:
            scale = table_depth_scale(depth_m, mask, K, T_WC, T_WS)
        except PerceptionError:
            return points
        return rescale_points_S(points, camera_centre_S(T_WC, T_WS), scale)

    module.object_points_S = undone


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] not in WHERE:
        sys.exit(f"usage: {sys.argv[0]} {'|'.join(WHERE)} BENCHMARK_ARGS...")
    patch(WHERE[sys.argv[1]])
    from sim_bridge.sim.benchmark import main

    sys.exit(main(sys.argv[2:]))
