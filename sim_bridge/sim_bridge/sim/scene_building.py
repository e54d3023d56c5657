"""Building a :class:`~sim_bridge.sim.world.SimWorld` scene: packed or piled objects on the table, then cleanup.

Scenes follow the VGN protocol (Breyer et al. 2020; ../shared/notes/benchmark-protocol.md):

* **packed**: N objects upright (the URDF's own up) with yaw ~ U(0, 2 pi), x, y ~ U(0.08, 0.22) m in S, scale
  ~ U(scale range); each placed just above the table (its lowest point at the table top), up to 12 tries, a try
  rejected if it touches a placed object; then the scene settles.
* **pile**: N objects dropped from 0.2 m with random orientation into a box of the workspace's footprint, which is
  removed after they settle.

Objects that come to rest outside the workspace footprint are removed before the scene counts.
Scale: random_urdfs objects span about 3 x 9 x 12 cm at their URDF scale and the Franka hand opens 8 cm; the
default scale U(0.6, 0.8) makes them 2-10 cm: mostly graspable across one side, rarely trivially small.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pybullet as pb

from sim_bridge.sim.geometry import invert_transform, transform_points
from sim_bridge.sim.objects import resolve_object_set
from sim_bridge.sim.scene_geometry import SceneGeometry, SceneObject

__all__ = ["SceneConfig", "SceneBuilding"]


@dataclass
class SceneConfig:
    """What a new scene holds."""

    scene_type: str = "packed"
    """"packed" or "pile"."""
    num_objects: int = 5
    """Objects to place (fewer may remain if placement fails or some fall out)."""
    object_set: str | list[str] = "train"
    """"train", "test", a list of URDF paths, or a file listing them."""
    scale_range: tuple[float, float] = (0.6, 0.8)
    """Global scaling of each object, uniform in this range (packed); pile uses the same."""
    xy_range_m: tuple[float, float] = (0.08, 0.22)
    """Packed placement range of x and y in S."""
    max_placement_tries: int = 12
    """Tries per object before it is skipped (packed)."""
    pile_drop_height_m: float = 0.2
    """Drop height above the table (pile)."""
    settle_time_s: float = 1.0
    """Simulated time to settle after placement."""
    lateral_friction: float = 1.0
    """Friction of objects and table."""

    def __post_init__(self) -> None:
        if self.scene_type not in ("packed", "pile"):
            raise ValueError(f"scene_type must be 'packed' or 'pile', got {self.scene_type!r}")
        if self.num_objects < 0:
            raise ValueError("num_objects must be >= 0")
        if not 0 < self.scale_range[0] <= self.scale_range[1]:
            raise ValueError(f"bad scale_range {self.scale_range}")


class SceneBuilding(SceneGeometry):
    """Scene placement and removal, mixed into :class:`~sim_bridge.sim.world.SimWorld` (which provides the physics:
    ``_reset_physics`` and ``settle``)."""

    if TYPE_CHECKING:
        def _reset_physics(self) -> None: ...

        def settle(self, duration_s: float, max_speed_m_s: float = 0.01) -> None: ...

    def new_scene(self, config: SceneConfig, seed: int | None = None) -> int:
        """Clear the world and build a scene; returns the number of objects that remain in the workspace."""
        urdfs = resolve_object_set(config.object_set)  # first: a bad set leaves the current scene untouched
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self._reset_physics()
        chosen = [urdfs[i] for i in self.rng.integers(0, len(urdfs), size=config.num_objects)]
        if config.scene_type == "packed":
            self._place_packed(chosen, config)
        else:
            self._place_pile(chosen, config)
        self.remove_outside_workspace()
        return len(self.objects)

    def _load_object(self, urdf: str, scale: float, position_W: np.ndarray, quat_xyzw: np.ndarray,
                     friction: float) -> SceneObject:
        # implicit cylinders: otherwise the loader meshes them and their exact shape is lost to occupancy
        body = pb.loadURDF(urdf, position_W.tolist(), quat_xyzw.tolist(), globalScaling=scale,
                           flags=pb.URDF_USE_IMPLICIT_CYLINDER, physicsClientId=self.client)
        for link in range(-1, pb.getNumJoints(body, physicsClientId=self.client)):
            pb.changeDynamics(body, link, lateralFriction=friction, physicsClientId=self.client)
        obj = SceneObject(body, urdf, scale, self._collision_shapes(body))
        self.objects[body] = obj
        return obj

    def _lowest_point_W(self, obj: SceneObject) -> float:
        aabb_min, _ = pb.getAABB(obj.body_id, -1, physicsClientId=self.client)
        lows = [aabb_min[2]]
        for link in range(pb.getNumJoints(obj.body_id, physicsClientId=self.client)):
            lows.append(pb.getAABB(obj.body_id, link, physicsClientId=self.client)[0][2])
        return min(lows)

    def _touches_others(self, obj: SceneObject) -> bool:
        pb.performCollisionDetection(physicsClientId=self.client)
        for other in self.objects:
            if other != obj.body_id and pb.getClosestPoints(obj.body_id, other, 0.0, physicsClientId=self.client):
                return True
        return False

    def _place_packed(self, urdfs: list[str], config: SceneConfig) -> None:
        ws = self.workspace
        table_z_W = transform_points(ws.T_WS, np.array([[0.0, 0.0, ws.table_height_S_m]]))[0, 2]
        for urdf in urdfs:
            scale = float(self.rng.uniform(*config.scale_range))
            for _ in range(config.max_placement_tries):
                x, y = self.rng.uniform(*config.xy_range_m, size=2)
                yaw = float(self.rng.uniform(0.0, 2.0 * math.pi))
                quat = np.array([0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)])
                pos_W = transform_points(ws.T_WS, np.array([[x, y, ws.table_height_S_m + 0.2]]))[0]
                obj = self._load_object(urdf, scale, pos_W, quat, config.lateral_friction)
                # lower it so that its lowest point sits 2 mm above the table
                lift = self._lowest_point_W(obj) - table_z_W - 0.002
                pos, orn = pb.getBasePositionAndOrientation(obj.body_id, physicsClientId=self.client)
                pb.resetBasePositionAndOrientation(obj.body_id, [pos[0], pos[1], pos[2] - lift], orn,
                                                   physicsClientId=self.client)
                if not self._touches_others(obj):
                    break
                self.remove_object(obj.body_id)
            self.settle(config.settle_time_s)

    def _place_pile(self, urdfs: list[str], config: SceneConfig) -> None:
        ws = self.workspace
        box_ids = self._add_pile_box()
        for urdf in urdfs:
            scale = float(self.rng.uniform(*config.scale_range))
            xy = self.rng.uniform(0.3 * ws.size_m, 0.7 * ws.size_m, size=2)
            q = self.rng.normal(size=4)
            q /= np.linalg.norm(q)
            pos_W = transform_points(ws.T_WS, np.array([[xy[0], xy[1], ws.table_height_S_m + config.pile_drop_height_m]]))[0]
            self._load_object(urdf, scale, pos_W, q, config.lateral_friction)
            self.settle(0.5 * config.settle_time_s)
        self.settle(config.settle_time_s)
        for b in box_ids:
            pb.removeBody(b, physicsClientId=self.client)
        self.settle(config.settle_time_s)

    def _add_pile_box(self) -> list[int]:
        ws = self.workspace
        wall_half = [0.5 * ws.size_m, 0.005, 0.15]
        ids = []
        for x, y, yaw in [(0.5, 0.0, 0.0), (0.5, 1.0, 0.0), (0.0, 0.5, 0.5 * math.pi), (1.0, 0.5, 0.5 * math.pi)]:
            centre_S = np.array([x * ws.size_m, y * ws.size_m, ws.table_height_S_m + wall_half[2]])
            shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=wall_half, physicsClientId=self.client)
            pos = transform_points(ws.T_WS, centre_S[None])[0]
            ids.append(pb.createMultiBody(0.0, shape, -1, pos.tolist(), [0, 0, math.sin(yaw / 2), math.cos(yaw / 2)],
                                          physicsClientId=self.client))
        return ids

    def remove_object(self, body_id: int) -> None:
        """Remove one object from the world."""
        pb.removeBody(body_id, physicsClientId=self.client)
        self.objects.pop(body_id, None)

    def object_position_S(self, body_id: int) -> np.ndarray:
        """Base (centre of mass) position of an object in S, (3,)."""
        pos, _ = pb.getBasePositionAndOrientation(body_id, physicsClientId=self.client)
        return transform_points(invert_transform(self.workspace.T_WS), np.array([pos]))[0]

    def remove_outside_workspace(self) -> list[int]:
        """Remove objects whose centre lies outside the workspace footprint or below the table; return their ids."""
        ws = self.workspace
        gone = []
        for body in list(self.objects):
            p = self.object_position_S(body)
            if not (0.0 <= p[0] <= ws.size_m and 0.0 <= p[1] <= ws.size_m and p[2] > ws.table_height_S_m - 0.01):
                self.remove_object(body)
                gone.append(body)
        return gone
