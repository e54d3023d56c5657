"""Ground-truth geometry of a :class:`~sim_bridge.sim.world.SimWorld` scene: the objects' collision shapes and queries.

Each object's collision shapes are read once when it is loaded (:meth:`SceneGeometry._collision_shapes`: convex mesh
parts, boxes, spheres, cylinders, capsules; cylinders are loaded implicit so their exact shape is kept) and stored in
its :class:`SceneObject` as shape frames relative to the link's centre of mass. The queries place them at the bodies'
current poses: :meth:`SceneGeometry.occupancy_S` (point inside any object) and
:meth:`SceneGeometry.sample_surface_S` (area-weighted points on the shapes' hull faces), both in the workspace frame S.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet as pb

from sim_bridge.sim.geometry import (
    WorkspaceConfig,
    invert_transform,
    make_transform,
    quat_xyzw_to_matrix,
    transform_points,
)
from sim_bridge.sim.objects import ConvexPart, Primitive, load_obj_parts

__all__ = ["SceneObject", "SceneGeometry"]


@dataclass
class SceneObject:
    """An object in the world: its pybullet body, URDF, scale and collision geometry (shape frames)."""

    body_id: int
    urdf: str
    scale: float
    shapes: list[tuple[int, np.ndarray, ConvexPart | Primitive]] = field(default_factory=list)
    """(link index, T_COM_shape (4, 4), shape) for every collision shape."""


class SceneGeometry:
    """Ground-truth geometry queries, mixed into :class:`~sim_bridge.sim.world.SimWorld` (which sets the attributes)."""

    client: int
    workspace: WorkspaceConfig
    rng: np.random.Generator
    objects: dict[int, SceneObject]

    def _collision_shapes(self, body: int) -> list[tuple[int, np.ndarray, ConvexPart | Primitive]]:
        shapes: list[tuple[int, np.ndarray, ConvexPart | Primitive]] = []
        for link in range(-1, pb.getNumJoints(body, physicsClientId=self.client)):
            for data in pb.getCollisionShapeData(body, link, physicsClientId=self.client):
                geom, dims, filename = data[2], data[3], data[4]
                T = make_transform(quat_xyzw_to_matrix(np.array(data[6])), np.array(data[5]))
                if geom == pb.GEOM_MESH:
                    name = filename.decode() if isinstance(filename, bytes) else filename
                    if not Path(name).is_file():
                        raise ValueError(f"collision mesh {name!r} of {self.objects.get(body)} is not a file")
                    shapes += [(link, T, part) for part in load_obj_parts(name, np.array(dims))]
                elif geom == pb.GEOM_BOX:
                    shapes.append((link, T, Primitive("box", tuple(0.5 * np.array(dims)))))
                elif geom == pb.GEOM_SPHERE:
                    shapes.append((link, T, Primitive("sphere", (dims[0],))))
                elif geom in (pb.GEOM_CYLINDER, pb.GEOM_CAPSULE):
                    kind = "cylinder" if geom == pb.GEOM_CYLINDER else "capsule"
                    shapes.append((link, T, Primitive(kind, (dims[0], dims[1]))))
                else:
                    raise ValueError(f"collision geometry type {geom} of body {body} is not supported for occupancy")
        return shapes

    def _shape_frames_W(self, obj: SceneObject) -> list[np.ndarray]:
        frames = []
        for link, T_com_shape, _ in obj.shapes:
            if link == -1:
                pos, orn = pb.getBasePositionAndOrientation(obj.body_id, physicsClientId=self.client)
            else:
                state = pb.getLinkState(obj.body_id, link, physicsClientId=self.client)
                pos, orn = state[0], state[1]
            frames.append(make_transform(quat_xyzw_to_matrix(np.array(orn)), np.array(pos)) @ T_com_shape)
        return frames

    def occupancy_S(self, points_S: np.ndarray) -> np.ndarray:
        """Ground truth: whether each point (N, 3) in S lies inside any object; boolean (N,)."""
        points_W = transform_points(self.workspace.T_WS, np.asarray(points_S, dtype=float))
        inside = np.zeros(len(points_W), dtype=bool)
        for obj in self.objects.values():
            for (_, _, shape), T_W_shape in zip(obj.shapes, self._shape_frames_W(obj)):
                local = transform_points(invert_transform(T_W_shape), points_W)
                inside |= shape.contains(local)
        return inside

    def sample_surface_S(self, n: int) -> np.ndarray:
        """n points on the objects' collision surfaces, area-weighted over all shapes' hull faces, in S, (n, 3).

        Points of a part that lie inside another part of the same object are kept (they are on a hull face); round
        primitives are sampled on an inscribed polyhedron (within 0.3 % of their radius). Empty (0, 3) without objects.
        """
        from scipy.spatial import ConvexHull

        triangles = []
        for obj in self.objects.values():
            for (_, _, shape), T_W_shape in zip(obj.shapes, self._shape_frames_W(obj)):
                part = shape if isinstance(shape, ConvexPart) else shape.surface_hull()
                hull = ConvexHull(part.vertices)
                shape_vertices = part.vertices
                tri = transform_points(T_W_shape, shape_vertices[hull.simplices].reshape(-1, 3)).reshape(-1, 3, 3)
                triangles.append(tri)
        if not triangles:
            return np.zeros((0, 3))
        tri = np.concatenate(triangles)
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        idx = self.rng.choice(len(tri), size=n, p=area / area.sum())
        r1, r2 = self.rng.random(n), self.rng.random(n)
        s = np.sqrt(r1)
        pts = (1 - s)[:, None] * tri[idx, 0] + (s * (1 - r2))[:, None] * tri[idx, 1] + (s * r2)[:, None] * tri[idx, 2]
        return transform_points(invert_transform(self.workspace.T_WS), pts)
