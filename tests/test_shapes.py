"""Generated object sets: the procedural training shapes and the held-out compounds (deterministic, loadable, with
an exact occupancy of every part)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest

from sim_bridge.sim.geometry import invert_transform, transform_points
from sim_bridge.sim.objects import resolve_object_set
from sim_bridge.sim.shapes import HELDOUT_KINDS, heldout_object_set, procedural_object_set
from sim_bridge.sim.world import SceneConfig, SimWorld


def test_sets_are_deterministic_and_disjoint(tmp_path: Path) -> None:
    a = heldout_object_set(14, directory=tmp_path / "a")
    b = heldout_object_set(14, directory=tmp_path / "b")
    assert [Path(p).read_text() for p in a] == [Path(p).read_text() for p in b]
    assert [Path(p).name.split("_", 1)[1][:-5] for p in a[: len(HELDOUT_KINDS)]] == list(HELDOUT_KINDS)
    procedural = procedural_object_set(10, directory=tmp_path / "p")
    assert not {Path(p).read_text() for p in procedural} & {Path(p).read_text() for p in a}
    assert len(resolve_object_set("heldout")) == 100
    with pytest.raises(ValueError, match="heldout"):
        resolve_object_set("no-such-set")


@pytest.mark.parametrize("index", range(len(HELDOUT_KINDS)))
def test_heldout_compounds_load_with_the_occupancy_of_all_parts(tmp_path: Path, index: int) -> None:
    """Every part of a compound counts: the occupancy's volume lies between the largest part's and the sum of the
    parts' (overlaps make the union smaller than the sum)."""
    path = heldout_object_set(len(HELDOUT_KINDS), directory=tmp_path)[index]
    with SimWorld(seed=0) as world:
        world.new_scene(SceneConfig(object_set=[path], num_objects=1, scale_range=(1.0, 1.0)), seed=3)
        (body,) = world.objects
        volumes = []
        for data in pb.getCollisionShapeData(body, -1, physicsClientId=world.client):
            geom, dims = data[2], data[3]
            if geom == pb.GEOM_BOX:
                volumes.append(float(np.prod(dims)))
            elif geom == pb.GEOM_SPHERE:
                volumes.append(4 / 3 * math.pi * dims[0] ** 3)
            else:
                volumes.append(math.pi * dims[1] ** 2 * dims[0])
        assert len(volumes) >= 2
        lo, hi = (np.array(v) for v in pb.getAABB(body, -1, physicsClientId=world.client))
        T_SW = invert_transform(world.workspace.T_WS)
        lo_S, hi_S = transform_points(T_SW, lo[None])[0] - 0.005, transform_points(T_SW, hi[None])[0] + 0.005
        pts = np.random.default_rng(0).uniform(lo_S, hi_S, size=(300_000, 3))
        volume = world.occupancy_S(pts).mean() * np.prod(hi_S - lo_S)
        # overlapping parts (a mushroom's stem inside its cap) make the union smaller than the sum
        assert max(volumes) * 0.98 <= volume <= sum(volumes) * 1.02
