"""Procedurally generated training objects: boxes, cylinders, spheres, capsules and thin plates of random size.

random_urdfs (the default sets) are blocky compounds of similar size; a model trained on them alone meets round,
thin, small and tall objects for the first time in a user's cell. ``procedural_object_set(count, seed)`` writes
``count`` single-primitive URDFs (kinds in turn, dimensions uniform in the ranges of :class:`ShapeRanges`, before
the scene's own scaling; mass 0.1 kg like random_urdfs, inertia of the solid primitive) into a cache directory and
returns their paths; the same (count, seed) always gives the same files, on any machine, so data generation on a
Ray cluster regenerates them identically. Object set names (:func:`sim_bridge.sim.objects.resolve_object_set`):
``procedural`` (500 of these) and ``train+procedural`` (random_urdfs' 899 training objects and these 500; a scene
draws each of the 1,399 files with equal probability).
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["ShapeRanges", "KINDS", "procedural_object_set", "shape_cache_dir"]

KINDS = ("box", "cylinder", "sphere", "capsule", "plate")
MASS_KG = 0.1
FRICTION = 1.0


@dataclass(frozen=True)
class ShapeRanges:
    """Dimension ranges in metres (before the scene's scaling, U(0.6, 0.8) by default)."""

    box_side: tuple[float, float] = (0.03, 0.10)
    box_height: tuple[float, float] = (0.03, 0.15)
    cylinder_radius: tuple[float, float] = (0.015, 0.05)
    cylinder_height: tuple[float, float] = (0.03, 0.16)
    sphere_radius: tuple[float, float] = (0.02, 0.045)
    capsule_radius: tuple[float, float] = (0.015, 0.04)
    capsule_length: tuple[float, float] = (0.02, 0.10)
    plate_side: tuple[float, float] = (0.05, 0.14)
    plate_thickness: tuple[float, float] = (0.008, 0.02)


def shape_cache_dir() -> Path:
    """Where generated URDFs go: $BAYESGRASP_SHAPES_DIR, else ~/.cache/bayesgrasp/shapes."""
    return Path(os.environ.get("BAYESGRASP_SHAPES_DIR", Path.home() / ".cache" / "bayesgrasp" / "shapes"))


def _geometry(kind: str, rng: np.random.Generator, r: ShapeRanges) -> tuple[str, tuple[float, float, float]]:
    """URDF geometry element and the solid's inertia diagonal per unit mass."""
    if kind in ("box", "plate"):
        if kind == "box":
            x, y, z = rng.uniform(*r.box_side), rng.uniform(*r.box_side), rng.uniform(*r.box_height)
        else:
            x, y, z = rng.uniform(*r.plate_side), rng.uniform(*r.plate_side), rng.uniform(*r.plate_thickness)
        return (f'<box size="{x:.4f} {y:.4f} {z:.4f}"/>',
                ((y * y + z * z) / 12, (x * x + z * z) / 12, (x * x + y * y) / 12))
    if kind == "cylinder":
        rad, h = rng.uniform(*r.cylinder_radius), rng.uniform(*r.cylinder_height)
        side = (3 * rad * rad + h * h) / 12
        return f'<cylinder radius="{rad:.4f}" length="{h:.4f}"/>', (side, side, rad * rad / 2)
    if kind == "sphere":
        rad = rng.uniform(*r.sphere_radius)
        return f'<sphere radius="{rad:.4f}"/>', (0.4 * rad * rad,) * 3
    rad, length = rng.uniform(*r.capsule_radius), rng.uniform(*r.capsule_length)
    side = (3 * rad * rad + (length + 2 * rad) ** 2) / 12  # a cylinder of the capsule's length (close enough)
    return f'<capsule radius="{rad:.4f}" length="{length:.4f}"/>', (side, side, rad * rad / 2)


def _urdf(name: str, geometry: str, inertia: tuple[float, float, float]) -> str:
    ixx, iyy, izz = (MASS_KG * v for v in inertia)
    return f"""<?xml version="1.0"?>
<robot name="{name}">
  <link name="base">
    <contact><lateral_friction value="{FRICTION}"/></contact>
    <inertial><origin xyz="0 0 0"/><mass value="{MASS_KG}"/><inertia ixx="{ixx:.3e}" ixy="0" ixz="0" iyy="{iyy:.3e}" iyz="0" izz="{izz:.3e}"/></inertial>
    <visual><geometry>{geometry}</geometry></visual>
    <collision><geometry>{geometry}</geometry></collision>
  </link>
</robot>
"""


def procedural_object_set(count: int = 500, seed: int = 0, ranges: ShapeRanges | None = None,
                          directory: Path | None = None) -> list[str]:
    """Paths of `count` generated URDFs (written once, atomically; deterministic in count, seed and ranges)."""
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    r = ranges if ranges is not None else ShapeRanges()
    digest = hashlib.sha256(repr(r).encode()).hexdigest()[:8]
    root = (directory or shape_cache_dir()) / f"procedural_n{count}_seed{seed}_{digest}"
    rng = np.random.default_rng(seed)
    paths = []
    root.mkdir(parents=True, exist_ok=True)
    for i in range(count):
        kind = KINDS[i % len(KINDS)]
        geometry, inertia = _geometry(kind, rng, r)
        path = root / f"{i:04d}_{kind}.urdf"
        text = _urdf(f"{kind}_{i:04d}", geometry, inertia)
        if not path.is_file() or path.read_text() != text:
            tmp = path.with_suffix(f".tmp{os.getpid()}")
            tmp.write_text(text)
            os.replace(tmp, path)
        paths.append(str(path))
    return paths
