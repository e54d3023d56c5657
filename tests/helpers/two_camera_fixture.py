"""The two-camera test frame ``tests/fixtures/scene_test_seed0_two_cameras.npz`` (test_infer_two_cameras), cut from
the data engine's shard of test scene seed 0 with a second camera across the workspace:

    python -m sim_bridge.sim.datagen --out /tmp/fx2 --scenes 1 --seed 0 --objects test --workers 1 \
        --extra-view-azimuths 3.141592653589793
    python tests/helpers/two_camera_fixture.py /tmp/fx2/shard_00000.npz tests/fixtures/scene_test_seed0_two_cameras.npz

Keys: ``depth_mm`` (2, 480, 640) uint16 millimetres (0 = no reading), the first camera's frame then the second's;
``T_WC`` (2, 4, 4) their optical frames in W; ``K`` (3, 3) (both cameras'); ``T_WS`` (4, 4).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def cut(shard: Path, out: Path) -> None:
    """The first scene of shard (made with one extra view) as the fixture's arrays."""
    with np.load(shard) as s:
        if "view_depth_mm" not in s or s["view_depth_mm"].shape[1] != 1:
            raise SystemExit(f"{shard} has no single extra view (datagen --extra-view-azimuths RAD)")
        np.savez_compressed(out, depth_mm=np.stack([s["depth_mm"][0], s["view_depth_mm"][0, 0]]),
                            T_WC=np.stack([s["T_WC"][0], s["view_T_WC"][0, 0]]), K=s["K"][0], T_WS=s["T_WS"][0])


if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    cut(Path(sys.argv[1]), Path(sys.argv[2]))
