"""Procedurally generated training objects: boxes, cylinders, spheres, capsules and thin plates of random size.

random_urdfs (the default sets) are blocky compounds of similar size; a model trained on them alone meets round,
thin, small and tall objects for the first time in a user's cell. ``procedural_object_set(count, seed)`` writes
``count`` single-primitive URDFs (kinds in turn, dimensions uniform in the ranges of :class:`ShapeRanges`, before
the scene's own scaling; mass 0.1 kg like random_urdfs, inertia of the solid primitive) into a cache directory and
returns their paths; the same (count, seed) always gives the same files, on any machine, so data generation on a
Ray cluster regenerates them identically. Object set names (:func:`sim_bridge.sim.objects.resolve_object_set`):
``procedural`` (500 of these) and ``train+procedural`` (random_urdfs' 899 training objects and these 500; a scene
draws each of the 1,399 files with equal probability).

**The held-out shape set** (``heldout``, :func:`heldout_object_set`: 100 objects, never trained or tuned on):
everyday-like *compounds* of several primitives in one rigid link, a way of building shapes that no training source
uses (random_urdfs are single meshes of convex blocks; the procedural set is one primitive each): mugs (a cylinder
and a box handle), dumbbells (two spheres on a bar), bottles (a body and a narrower neck), tees and ells (two
boxes), mushrooms (a stem and a sphere cap) and hammers (a handle and a head). Dimensions are drawn from their own
ranges (:class:`HeldoutRanges`), with another seed stream; the benchmark measures the full method and the oracle on
it (``--objects heldout``).
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["ShapeRanges", "HeldoutRanges", "KINDS", "HELDOUT_KINDS", "procedural_object_set", "heldout_object_set",
           "shape_cache_dir"]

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


def _urdf(name: str, geometry: str | list[tuple[str, tuple[float, float, float]]],
          inertia: tuple[float, float, float]) -> str:
    """One rigid link: a single geometry, or parts (geometry, origin xyz in metres) of a compound."""
    ixx, iyy, izz = (MASS_KG * v for v in inertia)
    parts = [(geometry, (0.0, 0.0, 0.0))] if isinstance(geometry, str) else geometry
    shapes = "".join(
        f'\n    <{tag}><origin xyz="{x:.4f} {y:.4f} {z:.4f}"/><geometry>{g}</geometry></{tag}>'
        for g, (x, y, z) in parts for tag in ("visual", "collision"))
    return f"""<?xml version="1.0"?>
<robot name="{name}">
  <link name="base">
    <contact><lateral_friction value="{FRICTION}"/></contact>
    <inertial><origin xyz="0 0 0"/><mass value="{MASS_KG}"/><inertia ixx="{ixx:.3e}" ixy="0" ixz="0" iyy="{iyy:.3e}" iyz="0" izz="{izz:.3e}"/></inertial>{shapes}
  </link>
</robot>
"""


def _write_set(root: Path, files: list[tuple[str, str]]) -> list[str]:
    """Write (file name, URDF text) pairs into root (atomically, only where the text differs); their paths."""
    root.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in files:
        path = root / name
        if not path.is_file() or path.read_text() != text:
            tmp = path.with_suffix(f".tmp{os.getpid()}")
            tmp.write_text(text)
            os.replace(tmp, path)
        paths.append(str(path))
    return paths


def procedural_object_set(count: int = 500, seed: int = 0, ranges: ShapeRanges | None = None,
                          directory: Path | None = None) -> list[str]:
    """Paths of `count` generated URDFs (written once, atomically; deterministic in count, seed and ranges)."""
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    r = ranges if ranges is not None else ShapeRanges()
    digest = hashlib.sha256(repr(r).encode()).hexdigest()[:8]
    root = (directory or shape_cache_dir()) / f"procedural_n{count}_seed{seed}_{digest}"
    rng = np.random.default_rng(seed)
    files = []
    for i in range(count):
        kind = KINDS[i % len(KINDS)]
        geometry, inertia = _geometry(kind, rng, r)
        files.append((f"{i:04d}_{kind}.urdf", _urdf(f"{kind}_{i:04d}", geometry, inertia)))
    return _write_set(root, files)


HELDOUT_KINDS = ("mug", "dumbbell", "bottle", "tee", "ell", "mushroom", "hammer")
HELDOUT_SEED = 7_000_003
"""The held-out set's own seed stream (never a training seed)."""
HELDOUT_INERTIA_SIDE_M = 0.1
"""Inertia of the compounds: that of a solid cube of this side (they are about that big; mass as the others)."""


@dataclass(frozen=True)
class HeldoutRanges:
    """Dimension ranges of the held-out compounds in metres (before the scene's scaling)."""

    body_radius: tuple[float, float] = (0.02, 0.045)
    body_height: tuple[float, float] = (0.04, 0.12)
    handle_thickness: tuple[float, float] = (0.008, 0.015)
    ball_radius: tuple[float, float] = (0.018, 0.035)
    bar_length: tuple[float, float] = (0.04, 0.09)
    bar_radius: tuple[float, float] = (0.008, 0.015)
    neck_ratio: tuple[float, float] = (0.3, 0.55)
    beam_length: tuple[float, float] = (0.06, 0.14)
    beam_width: tuple[float, float] = (0.015, 0.035)


def _box(x: float, y: float, z: float) -> str:
    return f'<box size="{x:.4f} {y:.4f} {z:.4f}"/>'


def _cyl(radius: float, length: float) -> str:
    return f'<cylinder radius="{radius:.4f}" length="{length:.4f}"/>'


def _compound(kind: str, rng: np.random.Generator, r: HeldoutRanges) -> list[tuple[str, tuple[float, float, float]]]:
    """The parts (geometry, origin) of one held-out compound; the link frame sits near the compound's middle."""
    u = rng.uniform
    if kind == "mug":
        rad, h, t = u(*r.body_radius), u(*r.body_height), u(*r.handle_thickness)
        return [(_cyl(rad, h), (0, 0, 0)), (_box(0.6 * rad, t, 0.7 * h), (rad + 0.3 * rad, 0, 0))]
    if kind == "dumbbell":
        ball, bar, rad = u(*r.ball_radius), u(*r.bar_length), u(*r.bar_radius)
        return [(_cyl(rad, bar), (0, 0, 0)), (f'<sphere radius="{ball:.4f}"/>', (0, 0, bar / 2)),
                (f'<sphere radius="{ball:.4f}"/>', (0, 0, -bar / 2))]
    if kind == "bottle":
        rad, h, k = u(*r.body_radius), u(*r.body_height), u(*r.neck_ratio)
        neck = 0.5 * h
        return [(_cyl(rad, h), (0, 0, -neck / 2)), (_cyl(k * rad, neck), (0, 0, h / 2))]
    if kind in ("tee", "ell"):
        a, b, w = u(*r.beam_length), u(*r.beam_length), u(*r.beam_width)
        depth = u(*r.beam_width)
        stem_x = 0.0 if kind == "tee" else (a - w) / 2
        return [(_box(a, w, depth), (0, 0, 0)), (_box(w, b, depth), (stem_x, (b + w) / 2, 0))]
    if kind == "mushroom":
        rad, h, cap = u(*r.bar_radius) * 1.5, u(*r.body_height) * 0.6, u(*r.body_radius)
        return [(_cyl(rad, h), (0, 0, -h / 2)), (f'<sphere radius="{cap:.4f}"/>', (0, 0, 0.3 * cap))]
    length, rad, head = u(*r.beam_length) * 1.2, u(*r.bar_radius), u(*r.beam_width)  # hammer, lying along x
    return [(_box(length, 2 * rad, 2 * rad), (0, 0, 0)), (_box(head, 3 * head, head), (length / 2, 0, 0))]


def heldout_object_set(count: int = 100, seed: int = HELDOUT_SEED, ranges: HeldoutRanges | None = None,
                       directory: Path | None = None) -> list[str]:
    """Paths of `count` held-out compound URDFs (kinds in turn; deterministic in count, seed and ranges)."""
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    r = ranges if ranges is not None else HeldoutRanges()
    digest = hashlib.sha256(repr(r).encode()).hexdigest()[:8]
    root = (directory or shape_cache_dir()) / f"heldout_n{count}_seed{seed}_{digest}"
    rng = np.random.default_rng(seed)
    files = []
    for i in range(count):
        kind = HELDOUT_KINDS[i % len(HELDOUT_KINDS)]
        parts = _compound(kind, rng, r)
        inertia = (HELDOUT_INERTIA_SIDE_M ** 2 / 6,) * 3
        files.append((f"{i:04d}_{kind}.urdf", _urdf(f"{kind}_{i:04d}", parts, inertia)))
    return _write_set(root, files)
