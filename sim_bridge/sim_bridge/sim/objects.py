"""Object sets and exact ground-truth occupancy from the objects' collision geometry.

Default sets: pybullet_data's ``random_urdfs/000..999`` (procedurally generated blocky objects, each an .obj made
of convex parts), split by index: **000-899 train, 900-999 test** (fixed). Objects whose mesh has non-finite
vertices (measured: ``168``) are left out of both.

Occupancy: a point is occupied iff it lies inside any collision shape of any object. Bullet turns each ``o``
group of a dynamic body's .obj into a convex hull (a compound of hulls), so the same hulls decide contacts and
occupancy. Each hull is stored as half-spaces ``A p + b <= 0`` (scipy's Qhull) in the collision frame; boxes,
spheres and cylinders are tested analytically. Tests check volumes of primitives and meshes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull, QhullError

__all__ = ["ConvexPart", "Primitive", "default_object_set", "resolve_object_set", "load_obj_parts", "OBJECT_SETS"]

RANDOM_URDFS_TRAIN = range(0, 900)
RANDOM_URDFS_TEST = range(900, 1000)
OBJECT_SETS = ("train", "test")
GENERATED_SETS = ("procedural", "train+procedural")
"""Sets with generated shapes (sim_bridge.sim.shapes): training only."""
HELDOUT_SETS = ("heldout",)
"""Generated compounds kept out of training and tuning (sim_bridge.sim.shapes.heldout_object_set): evaluation only."""
_HULL_TOL_M = 1e-9


def _random_urdfs_dir() -> Path:
    import pybullet_data

    return Path(pybullet_data.getDataPath()) / "random_urdfs"


@dataclass(frozen=True)
class ConvexPart:
    """A convex hull as half-spaces: inside iff all(normals @ p + offsets <= 0). Coordinates in the shape frame."""

    normals: np.ndarray  # (F, 3)
    offsets: np.ndarray  # (F,)
    vertices: np.ndarray  # (V, 3) hull vertices, for surface sampling and extents

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Boolean (N,) for points (N, 3) in the shape frame."""
        return np.all(points @ self.normals.T + self.offsets <= _HULL_TOL_M, axis=1)

    def volume(self) -> float:
        """Volume of the hull, m^3."""
        return float(ConvexHull(self.vertices).volume)


@dataclass(frozen=True)
class Primitive:
    """A pybullet primitive collision shape: kind in {"box", "sphere", "cylinder", "capsule"} with its dimensions.

    box: half extents (3,); sphere: (radius,); cylinder / capsule: (height, radius), axis z.
    """

    kind: str
    dims: tuple[float, ...]

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Boolean (N,) for points (N, 3) in the shape frame."""
        if self.kind == "box":
            return np.all(np.abs(points) <= np.asarray(self.dims), axis=1)
        if self.kind == "sphere":
            return np.linalg.norm(points, axis=1) <= self.dims[0]
        height, radius = self.dims
        radial = np.linalg.norm(points[:, :2], axis=1)
        if self.kind == "cylinder":
            return (radial <= radius) & (np.abs(points[:, 2]) <= 0.5 * height)
        if self.kind == "capsule":
            z = np.clip(points[:, 2], -0.5 * height, 0.5 * height)
            return np.linalg.norm(points - np.stack([np.zeros_like(z), np.zeros_like(z), z], 1), axis=1) <= radius
        raise ValueError(f"unknown primitive {self.kind!r}")

    def surface_hull(self, resolution: int = 48) -> ConvexPart:
        """A convex hull of points on the surface (exact for boxes; a polyhedron inscribed in round shapes), used
        to sample surface points; occupancy itself stays analytic."""
        if self.kind == "box":
            corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * np.asarray(self.dims)
            part = _hull(corners.astype(float))
        elif self.kind == "sphere":
            i = np.arange(resolution * resolution) + 0.5
            phi, theta = np.arccos(1 - 2 * i / i.size), np.pi * (1 + 5**0.5) * i
            part = _hull(self.dims[0] * np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], 1))
        else:
            height, radius = self.dims
            a = np.linspace(0, 2 * np.pi, resolution, endpoint=False)
            ring = np.stack([radius * np.cos(a), radius * np.sin(a)], 1)
            rings = [np.column_stack([ring, np.full(resolution, z)]) for z in (-0.5 * height, 0.5 * height)]
            if self.kind == "capsule":
                rings += [np.array([[0.0, 0.0, -0.5 * height - radius], [0.0, 0.0, 0.5 * height + radius]])]
            part = _hull(np.concatenate(rings))
        assert part is not None
        return part


def _hull(vertices: np.ndarray) -> ConvexPart | None:
    try:
        hull = ConvexHull(vertices)
    except (QhullError, ValueError):
        return None  # a flat or degenerate group has no volume
    eq = hull.equations
    return ConvexPart(normals=eq[:, :3].copy(), offsets=eq[:, 3].copy(), vertices=vertices[hull.vertices].copy())


@lru_cache(maxsize=2048)
def _obj_groups(path: str) -> tuple[np.ndarray, ...]:
    """Vertices of each 'o'/'g' group of a Wavefront .obj (unscaled); one group if the file has none."""
    groups: list[list[list[str]]] = [[]]
    for line in Path(path).read_text().splitlines():
        if line.startswith(("o ", "g ")) and groups[-1]:
            groups.append([])
        elif line.startswith("v "):
            groups[-1].append(line.split()[1:4])
    return tuple(np.array(g, dtype=float) for g in groups if len(g) >= 4)  # one C-level parse per group


def load_obj_parts(path: str | Path, scale: np.ndarray) -> list[ConvexPart]:
    """The convex parts of an .obj mesh at a per-axis scale (3,), in the mesh frame."""
    parts = []
    for vertices in _obj_groups(str(path)):
        part = _hull(vertices * np.asarray(scale, dtype=float))
        if part is not None:
            parts.append(part)
    return parts


@lru_cache(maxsize=4)
def _valid_random_urdfs() -> tuple[int, ...]:
    root = _random_urdfs_dir()
    valid = []
    for i in range(1000):
        groups = _obj_groups(str(root / f"{i:03d}" / f"{i:03d}.obj"))
        if groups and all(np.isfinite(g).all() for g in groups):
            valid.append(i)
    return tuple(valid)


def default_object_set(name: str) -> list[str]:
    """URDF paths of a default set: "train" (random_urdfs 000-899) or "test" (900-999), invalid meshes left out."""
    if name not in OBJECT_SETS:
        raise ValueError(f"unknown object set {name!r}; use one of {OBJECT_SETS} or give URDF paths")
    indices = RANDOM_URDFS_TRAIN if name == "train" else RANDOM_URDFS_TEST
    root = _random_urdfs_dir()
    valid = set(_valid_random_urdfs())
    return [str(root / f"{i:03d}" / f"{i:03d}.urdf") for i in indices if i in valid]


def resolve_object_set(spec: str | list[str]) -> list[str]:
    """A default set name, a list of URDF paths, or a text file with one URDF path per line -> URDF paths."""
    if isinstance(spec, list):
        paths = spec
    elif spec in OBJECT_SETS:
        return default_object_set(spec)
    elif spec in GENERATED_SETS:
        from sim_bridge.sim.shapes import procedural_object_set

        return (default_object_set("train") if spec == "train+procedural" else []) + procedural_object_set()
    elif spec in HELDOUT_SETS:
        from sim_bridge.sim.shapes import heldout_object_set

        return heldout_object_set()
    elif Path(spec).suffix == ".urdf":
        paths = [spec]
    elif Path(spec).is_file():
        paths = [line.strip() for line in Path(spec).read_text().splitlines() if line.strip() and not line.startswith("#")]
    else:
        raise ValueError(f"object set {spec!r} is neither {OBJECT_SETS + GENERATED_SETS + HELDOUT_SETS}, a .urdf, nor a file listing "
                         f"URDFs")
    missing = [p for p in paths if not Path(p).is_file()]
    if missing:
        raise FileNotFoundError(f"object URDFs not found: {missing[:5]}")
    if not paths:
        raise ValueError("the object set is empty")
    return [str(Path(p).resolve()) for p in paths]
