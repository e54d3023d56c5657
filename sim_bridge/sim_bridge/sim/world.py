"""The simulated cell without ROS: a pybullet world with a table, packed or piled objects, and a depth camera.

Scenes follow the VGN protocol (Breyer et al. 2020; ../shared/notes/benchmark-protocol.md):

* **packed**: N objects upright (the URDF's own up) with yaw ~ U(0, 2 pi), x, y ~ U(0.08, 0.22) m in S, scale
  ~ U(scale range); each placed just above the table (its lowest point at the table top), up to 12 tries, a try
  rejected if it touches a placed object; then the scene settles.
* **pile**: N objects dropped from 0.2 m with random orientation into a box of the workspace's footprint, which is
  removed after they settle.

Objects that come to rest outside the workspace footprint are removed before the scene counts.
Scale: random_urdfs objects span about 3 x 9 x 12 cm at their URDF scale and the Franka hand opens 8 cm; the
default scale U(0.6, 0.8) makes them 2-10 cm: mostly graspable across one side, rarely trivially small.

Camera (rendered with pybullet's TinyRenderer, CPU): the projection matrix is built from K as VGN does, metric
depth is ``z = f n / (f - (f - n) d)`` from the depth buffer d, pixels beyond the far plane read 0. The
ground-truth mask marks pixels whose first hit is an object. The "dex" noise model (Mahler et al. 2017, as in
VGN/GIGA): the whole frame multiplied by one draw of Gamma(k = 1000, theta = 0.001), plus a zero-mean Gaussian field
of sigma = 5 mm drawn on an (H/8, W/8) grid and upsampled bicubically (spatially correlated), on valid pixels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet as pb

from sim_bridge.sim.geometry import (
    CameraIntrinsics,
    WorkspaceConfig,
    invert_transform,
    make_transform,
    quat_xyzw_to_matrix,
    transform_points,
)
from sim_bridge.sim.objects import ConvexPart, Primitive, load_obj_parts, resolve_object_set

__all__ = ["SceneConfig", "NoiseConfig", "DepthFrame", "SimWorld", "SceneObject"]

SIM_TIME_STEP_S = 1.0 / 240.0
_TINY_RENDERER_ROW_OFFSET_PX = 1.0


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


@dataclass
class NoiseConfig:
    """The "dex" depth noise model (set enabled=False for noiseless depth)."""

    enabled: bool = True
    gamma_shape: float = 1000.0
    gamma_scale: float = 0.001
    gp_sigma_m: float = 0.005
    gp_downsample: int = 8


@dataclass
class SceneObject:
    """An object in the world: its pybullet body, URDF, scale and collision geometry (shape frames)."""

    body_id: int
    urdf: str
    scale: float
    shapes: list[tuple[int, np.ndarray, ConvexPart | Primitive]] = field(default_factory=list)
    """(link index, T_COM_shape (4, 4), shape) for every collision shape."""


@dataclass
class DepthFrame:
    """One camera frame: metric depth (H, W) float32 (0 = no reading), ground-truth object mask (H, W) bool,
    intrinsics K (3, 3), camera pose T_WC (4, 4) and the pybullet body id per pixel (H, W) int32 (-1 = none)."""

    depth_m: np.ndarray
    mask: np.ndarray
    K: np.ndarray
    T_WC: np.ndarray
    body_ids: np.ndarray


def _gl_projection(intr: CameraIntrinsics) -> list[float]:
    """OpenGL projection matrix (column-major list) that reproduces the pinhole K (VGN's construction).

    Measured here: with VGN's matrix TinyRenderer's image rows come out one pixel off (the rendered principal point
    is cy - 1; the table plane back-projects 1.1 mm off at 0.6 m); the row offset below makes the image exact
    (plane error 2e-7 m), which tests/test_sim.py checks.
    """
    n, f = intr.near_m, intr.far_m
    cy_render = intr.cy + _TINY_RENDERER_ROW_OFFSET_PX
    perspective = np.array([[intr.fx, 0.0, -intr.cx, 0.0], [0.0, intr.fy, -cy_render, 0.0],
                            [0.0, 0.0, n + f, n * f], [0.0, 0.0, -1.0, 0.0]])
    left, right, bottom, top = 0.0, float(intr.width), float(intr.height), 0.0
    ortho = np.diag([2.0 / (right - left), 2.0 / (top - bottom), -2.0 / (f - n), 1.0])
    ortho[0, 3] = -(right + left) / (right - left)
    ortho[1, 3] = -(top + bottom) / (top - bottom)
    ortho[2, 3] = -(f + n) / (f - n)
    return (ortho @ perspective).flatten(order="F").tolist()


def _gl_view(T_WC: np.ndarray) -> list[float]:
    """OpenGL view matrix (column-major list) of an optical camera pose T_WC."""
    view = invert_transform(T_WC)
    view[2, :] *= -1.0
    return view.flatten(order="F").tolist()


class SimWorld:
    """A pybullet DIRECT world holding the table, the objects and the camera (one per instance).

    Args:
        workspace: the workspace frame and size.
        seed: seed of the world's numpy generator (scenes, noise, viewpoints).
    """

    def __init__(self, workspace: WorkspaceConfig | None = None, seed: int = 0) -> None:
        self.workspace = workspace if workspace is not None else WorkspaceConfig()
        self.client = pb.connect(pb.DIRECT)
        self.rng = np.random.default_rng(seed)
        self.objects: dict[int, SceneObject] = {}
        self.table_id = -1
        self._reset_physics()

    # ------------------------------------------------------------------------------------------- lifecycle
    def close(self) -> None:
        """Disconnect the physics client."""
        if self.client >= 0:
            pb.disconnect(physicsClientId=self.client)
            self.client = -1

    def __enter__(self) -> "SimWorld":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _reset_physics(self) -> None:
        pb.resetSimulation(physicsClientId=self.client)
        pb.setGravity(0.0, 0.0, -9.81, physicsClientId=self.client)
        pb.setTimeStep(SIM_TIME_STEP_S, physicsClientId=self.client)
        self.objects.clear()
        ws = self.workspace
        half = np.array([0.6, 0.6, 0.025])
        # The table: a thick box whose top is the table plane (z_S = table height), larger than the workspace.
        top_W = transform_points(ws.T_WS, np.array([[0.5 * ws.size_m, 0.5 * ws.size_m, ws.table_height_S_m]]))[0]
        shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half.tolist(), physicsClientId=self.client)
        visual = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half.tolist(), rgbaColor=[0.6, 0.6, 0.6, 1],
                                      physicsClientId=self.client)
        self.table_id = pb.createMultiBody(0.0, shape, visual, (top_W - np.array([0.0, 0.0, half[2]])).tolist(),
                                           physicsClientId=self.client)
        pb.changeDynamics(self.table_id, -1, lateralFriction=1.0, physicsClientId=self.client)

    def step(self, n: int = 1) -> None:
        """Advance the simulation by n steps of 1/240 s."""
        for _ in range(n):
            pb.stepSimulation(physicsClientId=self.client)

    def settle(self, duration_s: float, max_speed_m_s: float = 0.01) -> None:
        """Step until every object is slower than max_speed (checked each 0.1 s) or for duration_s at most."""
        check_every = max(1, int(0.1 / SIM_TIME_STEP_S))
        for _ in range(max(1, int(duration_s / SIM_TIME_STEP_S / check_every))):
            self.step(check_every)
            speeds = [np.linalg.norm(pb.getBaseVelocity(b, physicsClientId=self.client)[0]) for b in self.objects]
            if not speeds or max(speeds) < max_speed_m_s:
                break

    # ----------------------------------------------------------------------------------------------- scenes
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

    # -------------------------------------------------------------------------------------------- occupancy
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

    # ----------------------------------------------------------------------------------------------- camera
    def render_depth(self, intrinsics: CameraIntrinsics, T_WC: np.ndarray, noise: NoiseConfig | None = None) -> DepthFrame:
        """Render a metric depth frame (float32 metres, 0 = no reading) with its ground-truth object mask."""
        _, _, _, depth_buffer, seg = pb.getCameraImage(
            intrinsics.width, intrinsics.height, viewMatrix=_gl_view(T_WC), projectionMatrix=_gl_projection(intrinsics),
            renderer=pb.ER_TINY_RENDERER, flags=pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
            physicsClientId=self.client)
        d = np.asarray(depth_buffer, dtype=np.float64).reshape(intrinsics.height, intrinsics.width)
        n, f = intrinsics.near_m, intrinsics.far_m
        depth = f * n / (f - (f - n) * d)
        depth[d >= 1.0 - 1e-7] = 0.0
        seg = np.asarray(seg, dtype=np.int64).reshape(intrinsics.height, intrinsics.width)
        body_ids = np.where(seg >= 0, seg & ((1 << 24) - 1), -1).astype(np.int32)
        mask = np.isin(body_ids, list(self.objects)) & (depth > 0)
        if noise is not None and noise.enabled:
            depth = self._dex_noise(depth, noise)
        return DepthFrame(depth.astype(np.float32), mask, intrinsics.K, T_WC.copy(), body_ids)

    def _dex_noise(self, depth: np.ndarray, noise: NoiseConfig) -> np.ndarray:
        import cv2

        h, w = depth.shape
        valid = depth > 0
        out = depth * self.rng.gamma(noise.gamma_shape, noise.gamma_scale)
        gh, gw = max(1, h // noise.gp_downsample), max(1, w // noise.gp_downsample)
        field_small = self.rng.normal(0.0, noise.gp_sigma_m, size=(gh, gw)).astype(np.float32)
        gp = cv2.resize(field_small, (w, h), interpolation=cv2.INTER_CUBIC)
        out[valid] += gp[valid]
        out[~valid] = 0.0
        return np.clip(out, 0.0, None)

    # ------------------------------------------------------------------------------------------------ state
    def save_state(self) -> int:
        """pybullet snapshot id (valid while no body is added or removed)."""
        return pb.saveState(physicsClientId=self.client)

    def restore_state(self, state_id: int) -> None:
        """Restore a snapshot taken by save_state."""
        pb.restoreState(stateId=state_id, physicsClientId=self.client)
