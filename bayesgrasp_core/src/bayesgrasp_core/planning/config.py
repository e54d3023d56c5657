"""Settings and constants of the Panda planner: :class:`PlanningConfig`, the Panda's limits, and the URDF finder.

Holds the robot constants (the ready pose, Franka's velocity/acceleration/jerk limits, joint and frame names, the
TCP offset :data:`GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M` that puts the TCP on the simulator's ``panda_grasptarget``),
the frozen :class:`PlanningConfig` with its :data:`DEFAULT_CONFIG`, and :func:`panda_urdf_path`, which locates
example-robot-data's ``panda.urdf`` without importing ``example_robot_data`` (it has no Python module in 6.x).
Units: metres, radians, seconds. See the package docstring for how the settings enter each stage.
"""

from __future__ import annotations

import importlib.metadata
import site
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M: float = 0.105 - 0.1034
"""Simulator ``panda_grasptarget`` minus example-robot-data ``panda_hand_tcp`` along the TCP z axis (metres)."""

PANDA_READY_Q: tuple[float, ...] = (0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4)
"""The Panda's "ready" configuration (radians)."""
READY_TCP_YAW_RAD: float = 0.0
"""Yaw of the TCP x axis about z_base at :data:`PANDA_READY_Q` (the hand points down, x_E along x_base)."""

PANDA_MAX_VELOCITY: tuple[float, ...] = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
"""Franka's joint velocity limits (rad/s)."""
PANDA_MAX_ACCELERATION: tuple[float, ...] = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)
"""Franka's joint acceleration limits (rad/s^2)."""
PANDA_MAX_JERK: tuple[float, ...] = (7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0)
"""Franka's joint jerk limits (rad/s^3)."""

ARM_JOINTS: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS: tuple[str, ...] = ("panda_finger_joint1", "panda_finger_joint2")
NOMINAL_TCP_FRAME = "panda_hand_tcp"
TCP_FRAME = "bayesgrasp_tcp"
_NDOF = 7

_ERD_PANDA_SUBPATH = Path("robots") / "panda_description" / "urdf" / "panda.urdf"
_ERD_SHARE_SUBPATH = Path("cmeel.prefix") / "share" / "example-robot-data"


@dataclass(frozen=True)
class PlanningConfig:
    """All settings of the planning package. Units: metres, radians, seconds.

    Attributes:
        T_W_base: (4, 4) pose of ``panda_link0`` in W as nested tuples; default identity (base at the origin).
        finger_open_m: finger joint position at which the fingers are locked; default 0.04 m (fully open).
        tcp_offset_z_m: TCP offset from ``panda_hand_tcp`` along its z; default
            :data:`GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M` (1.6 mm, the simulator's ``panda_grasptarget``).
        joint_limit_margin_rad: the URDF joint limits are shrunk by this on each side; default 0.01 rad.
        ik_position_tol_m: IK position tolerance; default 1 mm.
        ik_rotation_tol_rad: IK rotation tolerance (angle of the residual rotation); default 0.01 rad.
        ik_max_iterations: DLS iterations per seed; default 300.
        ik_damping: DLS damping lambda; default 1e-2 (in units of the SE(3) log error).
        ik_step_size: DLS step scale alpha; default 1.0.
        ik_max_step_rad: per-joint clip of one DLS step; default 0.3 rad.
        ik_num_random_seeds: extra seeds around the caller's seed and the ready pose; default 6.
        ik_random_seed_std_rad: standard deviation of those perturbations; default 0.6 rad.
        ik_rng_seed: seed of the random-seed generator (deterministic IK); default 0.
        table_top_z_m: z_W of the table top; default 0.
        table_min_xy_m / table_max_xy_m: the table's extent in W (x, y); default (-0.3, -0.6) to (1.0, 0.6),
            covering the base and the workspace x_W in [0.35, 0.65], y_W in [-0.15, 0.15].
        table_thickness_m: the table box's thickness; default 0.05 m.
        table_margin_m: coal security margin robot-table; default 2 mm.
        cloud_voxel_m: octree voxel edge for the obstacle cloud; default 1 cm.
        cloud_margin_m: coal security margin robot-cloud; default 5 mm.
        ignore_cloud_within_m: around the grasp TCP position, cloud points closer than this are ignored for the hand
            and fingers (the grasped object is in the cloud); default 0.08 m.
        self_collision: check self-collision; default True.
        validity_resolution_rad: joint-space (L2) spacing of the states checked along a straight segment (and
            OMPL's motion-check resolution); default 0.02 rad.
        plan_time_limit_s: RRTConnect time limit; default 1.0 s.
        simplify_time_limit_s: OMPL path-simplification time limit; default 0.5 s.
        ompl_rng_seed: OMPL's global RNG seed, >= 1; default 1. OMPL accepts it only before it draws its first
            random number, so it is applied once per process (by the first plan that needs OMPL): plans are
            reproducible for a given sequence of calls in a fresh process, not call by call.
        pregrasp_offset_m: pre-grasp distance back along the approach axis (-z of the TCP); default 0.05 m.
        lift_m: lift height straight up in W after the grasp; default 0.10 m.
        max_velocity / max_acceleration / max_jerk: the Panda's limits (per joint, rad/s, rad/s^2, rad/s^3).
        dynamics_scale: factor applied to the three limits above; default 0.3 (slow and safe).
        sample_period_s: trajectory sampling period; default 0.01 s.
    """

    T_W_base: tuple[tuple[float, ...], ...] = tuple(tuple(float(v) for v in r) for r in np.eye(4))
    finger_open_m: float = 0.04
    tcp_offset_z_m: float = GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M
    joint_limit_margin_rad: float = 0.01
    ik_position_tol_m: float = 1e-3
    ik_rotation_tol_rad: float = 1e-2
    ik_max_iterations: int = 300
    ik_damping: float = 1e-2
    ik_step_size: float = 1.0
    ik_max_step_rad: float = 0.3
    ik_num_random_seeds: int = 6
    ik_random_seed_std_rad: float = 0.6
    ik_rng_seed: int = 0
    table_top_z_m: float = 0.0
    table_min_xy_m: tuple[float, float] = (-0.3, -0.6)
    table_max_xy_m: tuple[float, float] = (1.0, 0.6)
    table_thickness_m: float = 0.05
    table_margin_m: float = 0.002
    cloud_voxel_m: float = 0.01
    cloud_margin_m: float = 0.005
    ignore_cloud_within_m: float = 0.08
    self_collision: bool = True
    validity_resolution_rad: float = 0.02
    plan_time_limit_s: float = 1.0
    simplify_time_limit_s: float = 0.5
    ompl_rng_seed: int = 1
    pregrasp_offset_m: float = 0.05
    lift_m: float = 0.10
    max_velocity: tuple[float, ...] = PANDA_MAX_VELOCITY
    max_acceleration: tuple[float, ...] = PANDA_MAX_ACCELERATION
    max_jerk: tuple[float, ...] = PANDA_MAX_JERK
    dynamics_scale: float = 0.3
    sample_period_s: float = 0.01

    def base_pose(self) -> np.ndarray:
        """(4, 4) T_W_base as an array."""
        return np.asarray(self.T_W_base, dtype=float)


DEFAULT_CONFIG = PlanningConfig()


def panda_urdf_path() -> Path:
    """The example-robot-data Panda URDF, found without importing ``example_robot_data`` (no module in 6.x).

    Looks at the files of the installed ``example-robot-data`` distribution, then at
    ``<dir>/cmeel.prefix/share/example-robot-data`` for every ``dir`` on ``sys.path`` and in site-packages.

    Returns:
        Absolute path of ``.../example-robot-data/robots/panda_description/urdf/panda.urdf``.

    Raises:
        FileNotFoundError: if example-robot-data is not installed.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        dist = None
    suffix = str(_ERD_PANDA_SUBPATH).replace("\\", "/")
    if dist is not None:
        for f in dist.files or ():
            if str(f).replace("\\", "/").endswith(suffix):
                candidate = Path(str(dist.locate_file(f))).resolve()
                if candidate.is_file():
                    return candidate
    roots: list[str] = list(sys.path)
    try:
        roots += site.getsitepackages()
    except AttributeError:  # some virtualenv flavours lack it
        pass
    roots.append(site.getusersitepackages())
    for root in roots:
        candidate = Path(root or ".") / _ERD_SHARE_SUBPATH / _ERD_PANDA_SUBPATH
        if candidate.is_file():
            return candidate.resolve()
    raise FileNotFoundError(
        f"example-robot-data's Panda URDF ({_ERD_SHARE_SUBPATH / _ERD_PANDA_SUBPATH}) was not found: install the "
        "'example-robot-data' wheel")
