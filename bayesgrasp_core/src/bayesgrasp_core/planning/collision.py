"""Collision checking: :class:`StateValidityChecker` and the segment discretisation :func:`interpolate_segment`.

A checker puts the robot's collision geometry, a table box and the obstacle cloud (two ``coal`` octrees: the whole
cloud for ``link1 .. link7``, the cloud minus the points near the grasp for the hand and fingers) into one Pinocchio
``GeometryModel``; a query is a joint-limit test plus one ``pinocchio.computeCollisions`` call. Self-collision pairs
are the geometries of bodies that are not neighbours in the chain (no SRDF). A straight joint-space segment is
valid iff its :func:`interpolate_segment` states at :attr:`PlanningConfig.validity_resolution_rad` are. Details
and measured timings: the package docstring, section "Collision checking".
"""

from __future__ import annotations

import itertools
from typing import Optional, Sequence

import numpy as np

from .config import DEFAULT_CONFIG, PlanningConfig
from .kinematics import _kin

# Collision bodies along the chain; the hand and both fingers are one rigid body once the fingers are locked.
_BODY_ORDER: tuple[str, ...] = tuple(f"panda_link{i}" for i in range(8)) + ("panda_hand",)
_HAND_LINKS: tuple[str, ...] = ("panda_hand", "panda_leftfinger", "panda_rightfinger")
_BASE_LINK = "panda_link0"


def _body_of(geom_name: str) -> str:
    """Link name of a collision geometry ``<link>_<k>``."""
    return geom_name.rsplit("_", 1)[0]


class StateValidityChecker:
    """Joint limits + self-collision + table + obstacle cloud, one ``computeCollisions`` call per query.

    Args:
        config: planning settings.
        cloud_W: (N, 3) obstacle points in W (metres), or None / empty for none.
        ignore_center_W: (3,) grasp TCP position in W; cloud points within ``config.ignore_cloud_within_m`` of it
            are ignored for the hand and the fingers. None: the hand sees the whole cloud.

    Attributes:
        num_checks: validity queries answered so far.
    """

    def __init__(self, config: PlanningConfig = DEFAULT_CONFIG, cloud_W: Optional[np.ndarray] = None,
                 ignore_center_W: Optional[np.ndarray] = None) -> None:
        import coal
        import pinocchio as pin

        self._pin = pin
        self.config = config
        kin = _kin(config)
        self.model = kin.model
        self.data = kin.model.createData()
        self.lo, self.hi = kin.limits(config.joint_limit_margin_rad)
        geom = kin.collision_model.copy()
        robot_ids = list(range(len(geom.geometryObjects)))
        bodies = [_body_of(geom.geometryObjects[i].name) for i in robot_ids]
        chain_index = [_BODY_ORDER.index("panda_hand" if b in _HAND_LINKS else b) for b in bodies]
        pairs: list[tuple[int, int, float]] = []
        if config.self_collision:
            for i, j in itertools.combinations(robot_ids, 2):
                if abs(chain_index[i] - chain_index[j]) > 1:
                    pairs.append((i, j, 0.0))
        self.num_self_pairs = len(pairs)

        T_base_W = np.linalg.inv(config.base_pose())
        # the table, a box whose top face is at table_top_z_m, placed in the base frame
        half = np.array([(config.table_max_xy_m[0] - config.table_min_xy_m[0]) / 2,
                         (config.table_max_xy_m[1] - config.table_min_xy_m[1]) / 2, config.table_thickness_m / 2])
        T_W_table = np.eye(4)
        T_W_table[:3, 3] = [(config.table_max_xy_m[0] + config.table_min_xy_m[0]) / 2,
                            (config.table_max_xy_m[1] + config.table_min_xy_m[1]) / 2,
                            config.table_top_z_m - half[2]]
        T_b_table = T_base_W @ T_W_table
        table_id = geom.addGeometryObject(pin.GeometryObject(
            "table", 0, 0, pin.SE3(T_b_table[:3, :3], T_b_table[:3, 3]), coal.Box(*(2 * half))))
        for i in robot_ids:
            if bodies[i] != _BASE_LINK:
                pairs.append((i, table_id, config.table_margin_m))

        # the cloud as octrees (in the base frame): the full one for the arm, the filtered one for the hand
        self.cloud_size = 0
        if cloud_W is not None and len(cloud_W):
            pts_W = np.asarray(cloud_W, dtype=float).reshape(-1, 3)
            pts_b = pts_W @ T_base_W[:3, :3].T + T_base_W[:3, 3]
            self.cloud_size = len(pts_b)
            if ignore_center_W is not None:
                keep = np.linalg.norm(pts_W - np.asarray(ignore_center_W, dtype=float), axis=1) \
                    > config.ignore_cloud_within_m
                pts_hand = pts_b[keep]
            else:
                pts_hand = pts_b
            arm_ids = [i for i in robot_ids if bodies[i] != _BASE_LINK and bodies[i] not in _HAND_LINKS]
            hand_ids = [i for i in robot_ids if bodies[i] in _HAND_LINKS]
            for name, pts, ids in (("cloud_arm", pts_b, arm_ids), ("cloud_hand", pts_hand, hand_ids)):
                if len(pts) == 0:
                    continue
                octree = coal.makeOctree(np.ascontiguousarray(pts), config.cloud_voxel_m)
                gid = geom.addGeometryObject(pin.GeometryObject(name, 0, 0, pin.SE3.Identity(), octree))
                pairs.extend((i, gid, config.cloud_margin_m) for i in ids)

        for i, j, _ in pairs:
            geom.addCollisionPair(pin.CollisionPair(i, j))
        self.geom = geom
        self.geom_data = pin.GeometryData(geom)
        for k, (_, _, margin) in enumerate(pairs):
            self.geom_data.collisionRequests[k].security_margin = margin
        self.num_checks = 0

    def is_valid(self, q: np.ndarray) -> bool:
        """True iff ``q`` (7,) is within the shrunk joint limits and collision-free."""
        q = np.asarray(q, dtype=float)
        self.num_checks += 1
        if np.any(q < self.lo) or np.any(q > self.hi):
            return False
        return not self._pin.computeCollisions(self.model, self.data, self.geom, self.geom_data, q, True)

    def collisions(self, q: np.ndarray) -> list[tuple[str, str]]:
        """All colliding geometry-name pairs at ``q`` (7,) (for diagnostics; slower than :meth:`is_valid`)."""
        self._pin.computeCollisions(self.model, self.data, self.geom, self.geom_data, np.asarray(q, float), False)
        out = []
        for k, cp in enumerate(self.geom.collisionPairs):
            if self.geom_data.collisionResults[k].isCollision():
                out.append((self.geom.geometryObjects[cp.first].name, self.geom.geometryObjects[cp.second].name))
        return out

    def motion_valid(self, q_a: np.ndarray, q_b: np.ndarray, resolution_rad: Optional[float] = None) -> bool:
        """True iff every state of :func:`interpolate_segment` (q_a, q_b) at ``resolution_rad`` is valid."""
        res = self.config.validity_resolution_rad if resolution_rad is None else resolution_rad
        return all(self.is_valid(q) for q in interpolate_segment(q_a, q_b, res))

    def path_valid(self, waypoints: Sequence[np.ndarray], resolution_rad: Optional[float] = None) -> bool:
        """True iff every segment between consecutive (7,) waypoints is :meth:`motion_valid`."""
        return all(self.motion_valid(a, b, resolution_rad) for a, b in zip(waypoints[:-1], waypoints[1:]))


def interpolate_segment(q_a: np.ndarray, q_b: np.ndarray, resolution_rad: float) -> np.ndarray:
    """States along the joint-space line from q_a to q_b, both included, spaced at most ``resolution_rad`` (L2).

    Returns:
        (K, 7) array, K = ceil(||q_b - q_a|| / resolution_rad) + 1 (at least 2).
    """
    q_a, q_b = np.asarray(q_a, dtype=float), np.asarray(q_b, dtype=float)
    n = max(1, int(np.ceil(np.linalg.norm(q_b - q_a) / resolution_rad)))
    s = np.linspace(0.0, 1.0, n + 1)[:, None]
    # clipped to the endpoints' box so that rounding never leaves it (e.g. both endpoints on a joint limit)
    return np.clip((1.0 - s) * q_a + s * q_b, np.minimum(q_a, q_b), np.maximum(q_a, q_b))
