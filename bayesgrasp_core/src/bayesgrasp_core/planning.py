r"""Motion planning for the Franka Panda: a top-down grasp in, joint trajectories out (no ROS).

Pipeline (:func:`plan_grasp_motion`)::

    q_current --(RRTConnect, or the straight line)--> q_pregrasp --(line)--> q_grasp --(line)--> q_lift

each segment then time-parametrized by Ruckig and sampled at a fixed period.

Robot model
-----------
example-robot-data's Panda URDF (``panda.urdf``, found without importing ``example_robot_data``, which has no Python
module in 6.x) is loaded by Pinocchio with its collision geometry (convex-hull meshes of 100-150 vertices per link,
boxes for the fingers). The two finger joints are locked at the open position (:attr:`PlanningConfig.finger_open_m`)
with ``pinocchio.buildReducedModel``, so :math:`q \in \mathbb{R}^7` (``panda_joint1..7``).

The TCP [E] is ``panda_hand_tcp`` moved :data:`GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M` = 1.6 mm along its own z (the
approach axis), so that it coincides with the simulator's ``panda_grasptarget`` (0.105 m along ``panda_hand`` z,
whereas Franka's nominal TCP is 0.1034 m):

.. math:: T_{W,E}(q) = T_{W,\mathrm{base}}\;\mathrm{FK}_{\mathrm{panda\_hand\_tcp}}(q)\;\mathrm{Trans}(0, 0, 0.0016).

``panda_link0`` is the base; :attr:`PlanningConfig.T_W_base` is identity by default (the base at the world origin).

Inverse kinematics (:func:`solve_ik`)
-------------------------------------
Damped least squares on the SE(3) logarithm of the error expressed in the current TCP frame:

.. math::
    e = \log_6\!\big(T_{W,E}(q)^{-1}\,T^\star\big) \in \mathbb{R}^6,\qquad
    J_e = J_{\log_6}(T_{W,E}^{-1} T^\star)\; J_E^{\mathrm{local}}(q),

.. math::
    \Delta q = J_e^\top (J_e J_e^\top + \lambda^2 I_6)^{-1}\, e,\qquad
    q \leftarrow \mathrm{clip}\big(q + \alpha\,\mathrm{clip}(\Delta q, \pm\Delta_{\max}),\; q_{\min} + m,\; q_{\max} - m\big),

with :math:`m` the joint-limit margin. Converged when :math:`\lVert p - p^\star\rVert \le` 1 mm and
:math:`\lVert \log_3(R^\top R^\star)\rVert \le` 0.01 rad. It is run from several seeds (the caller's, the Panda
ready pose, the ready pose with joint 7 turned to the target's yaw, seeded random perturbations of the
caller's seed and the ready pose); the converged solution (optionally also collision-free) nearest
to the caller's seed (Euclidean in joint space) is returned.

Collision checking (:class:`StateValidityChecker`)
--------------------------------------------------
One Pinocchio ``GeometryModel`` holds the robot's collision geometry, the table and the obstacle cloud, and one
``pinocchio.computeCollisions(..., stop_at_first_collision=True)`` call (all in C++/coal) answers a query:

* **self-collision**: the links are grouped into bodies ``link0 .. link7, hand`` (hand = ``panda_hand`` and both
  fingers, rigid once the fingers are locked); every pair of geometries whose bodies are not adjacent in the chain
  is checked (84 pairs). No SRDF is used. Measured on the example-robot-data meshes: none of these pairs touch at the
  ready pose; over 500 uniform random configurations the most frequent colliding pairs are link5-hand (8 %) and
  link5-link7 (6 %), genuine contacts near :math:`q_6 \approx 0`; so no pair had to be disabled.
* **table**: a ``coal.Box`` whose top face is at :math:`z_W` = :attr:`PlanningConfig.table_top_z_m`, spanning the
  base and the workspace (x_W in [0.35, 0.65], y_W in [-0.15, 0.15]); checked against every geometry except
  ``panda_link0``, which stands on it. A coal security margin (:attr:`PlanningConfig.table_margin_m`) applies.
* **obstacle cloud** :math:`(N, 3)` in W: turned into a ``coal.OcTree`` (``coal.makeOctree``, voxel edge
  :attr:`PlanningConfig.cloud_voxel_m`) so that each link mesh is tested against the
  occupied voxels by coal's octree-vs-BVH collision, with a security margin :attr:`PlanningConfig.cloud_margin_m`.
  ``link0`` is not checked against the cloud (it cannot move, and points on it are the robot itself).
  The grasped object is in the cloud: for the **hand and fingers only**, points within
  :attr:`PlanningConfig.ignore_cloud_within_m` of the grasp TCP position are dropped (a second octree);
  ``link1 .. link7`` always see the whole cloud. One checker with that rule serves all three segments.

A configuration is valid iff it lies within the (shrunk) joint limits and is collision-free. A straight joint-space
segment is valid iff its states at joint-space (L2) spacing :attr:`PlanningConfig.validity_resolution_rad` are
(the same discretisation OMPL's discrete motion validator uses with the resolution we give it).

Measured on this 2-core CPU (500 random configurations near the ready pose): about 80 us per validity check with
self-collision and the table only, 90-115 us with a 1k- to 20k-point cloud; a checker with a 20k-point cloud
builds in about 7 ms (two octrees).

Path planning (:func:`plan_path`)
---------------------------------
The straight joint-space line is tried first; if invalid, OMPL's RRTConnect in a 7-D ``RealVectorStateSpace``
bounded by the shrunk joint limits, with the checker above (OMPL 2.x nanobind API), then OMPL's path simplifier.

Time parametrization (:func:`time_parametrize`)
-----------------------------------------------
Segment by segment, rest to rest: Ruckig's open-source build accepts no intermediate positions (it says so: "maximum
number of waypoints 0"), so each pair of consecutive waypoints gets a jerk-limited, time-optimal rest-to-rest
profile. The profile is computed for the path parameter :math:`s \in [0, 1]` of :math:`q(s) = q_k + s\,d`,
:math:`d = q_{k+1} - q_k`, with :math:`v_s = \min_i v_i/|d_i|` (likewise acceleration and jerk), the Panda's limits
scaled by :attr:`PlanningConfig.dynamics_scale`: every joint respects its limits and the motion stays exactly on
the straight joint-space line that was collision-checked. (Ruckig's own 7-DoF phase synchronization was tried
first: it left the line by up to 9 mrad.)
The concatenation is sampled at :attr:`PlanningConfig.sample_period_s`, the exact end state appended. The robot
stops at each waypoint (simple and safe; slower than a blended trajectory).

Failure handling: :func:`plan_grasp_motion` raises nothing for planning failures; it returns a :class:`GraspMotion`
with ``success=False`` and a human-readable ``reason``.
"""

from __future__ import annotations

import functools
import importlib.metadata
import itertools
import site
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

__all__ = [
    "GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M",
    "PANDA_READY_Q",
    "PANDA_MAX_VELOCITY",
    "PANDA_MAX_ACCELERATION",
    "PANDA_MAX_JERK",
    "PlanningConfig",
    "PandaKinematics",
    "IKResult",
    "StateValidityChecker",
    "Trajectory",
    "GraspMotion",
    "panda_urdf_path",
    "load_panda",
    "forward_kinematics",
    "solve_ik",
    "interpolate_segment",
    "plan_path",
    "time_parametrize",
    "top_down_grasp_pose",
    "plan_grasp_motion",
]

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
# Collision bodies along the chain; the hand and both fingers are one rigid body once the fingers are locked.
_BODY_ORDER: tuple[str, ...] = tuple(f"panda_link{i}" for i in range(8)) + ("panda_hand",)
_HAND_LINKS: tuple[str, ...] = ("panda_hand", "panda_leftfinger", "panda_rightfinger")
_BASE_LINK = "panda_link0"
_NDOF = 7

_ERD_PANDA_SUBPATH = Path("robots") / "panda_description" / "urdf" / "panda.urdf"
_ERD_SHARE_SUBPATH = Path("cmeel.prefix") / "share" / "example-robot-data"


# ----------------------------------------------------------------------------------------------------------------
# configuration
# ----------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlanningConfig:
    """All settings of the planning module. Units: metres, radians, seconds.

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


# ----------------------------------------------------------------------------------------------------------------
# robot model
# ----------------------------------------------------------------------------------------------------------------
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


@dataclass
class PandaKinematics:
    """The reduced (7-DoF) Pinocchio model, its collision model and the TCP frame.

    Attributes:
        model: ``pinocchio.Model`` with nq = 7 (fingers locked).
        collision_model: ``pinocchio.GeometryModel`` of the robot only (no pairs); copied by each checker.
        tcp_frame_id: id of the TCP frame (``panda_hand_tcp`` + ``tcp_offset_z_m`` along z).
        q_min / q_max: (7,) joint limits of the URDF, radians (not shrunk).
    """

    model: object
    collision_model: object
    tcp_frame_id: int
    q_min: np.ndarray
    q_max: np.ndarray

    def limits(self, margin: float) -> tuple[np.ndarray, np.ndarray]:
        """(7,), (7,) joint limits shrunk by ``margin`` radians on each side."""
        return self.q_min + margin, self.q_max - margin


@functools.lru_cache(maxsize=4)
def load_panda(finger_open_m: float = DEFAULT_CONFIG.finger_open_m,
               tcp_offset_z_m: float = DEFAULT_CONFIG.tcp_offset_z_m) -> PandaKinematics:
    """Load (once per argument pair, cached) the example-robot-data Panda with locked fingers and the TCP frame.

    Args:
        finger_open_m: finger joint position at which both fingers are locked (metres).
        tcp_offset_z_m: TCP offset along ``panda_hand_tcp``'s z (metres).
    """
    import pinocchio as pin

    urdf = panda_urdf_path()
    share_dir = urdf.parents[len(_ERD_PANDA_SUBPATH.parts)]  # .../share (package://example-robot-data/...)
    full, geom = pin.buildModelsFromUrdf(str(urdf), package_dirs=[str(share_dir), str(share_dir.parent)],
                                         geometry_types=pin.GeometryType.COLLISION)
    q_ref = pin.neutral(full)
    locked = []
    for name in FINGER_JOINTS:
        jid = full.getJointId(name)
        q_ref[full.joints[jid].idx_q] = finger_open_m
        locked.append(jid)
    model, collision_model = pin.buildReducedModel(full, geom, locked, q_ref)
    names = [model.names[i] for i in range(1, model.njoints)]
    if tuple(names) != ARM_JOINTS or model.nq != _NDOF:
        raise RuntimeError(f"unexpected reduced Panda model: joints {names}")
    nominal = model.frames[model.getFrameId(NOMINAL_TCP_FRAME)]
    offset = pin.SE3(np.eye(3), np.array([0.0, 0.0, tcp_offset_z_m]))
    tcp_id = model.addFrame(pin.Frame(TCP_FRAME, nominal.parentJoint, model.getFrameId(NOMINAL_TCP_FRAME),
                                      nominal.placement * offset, pin.FrameType.OP_FRAME))
    return PandaKinematics(model=model, collision_model=collision_model, tcp_frame_id=int(tcp_id),
                           q_min=np.array(model.lowerPositionLimit, dtype=float),
                           q_max=np.array(model.upperPositionLimit, dtype=float))


def _kin(config: PlanningConfig) -> PandaKinematics:
    return load_panda(config.finger_open_m, config.tcp_offset_z_m)


def forward_kinematics(q: np.ndarray, config: PlanningConfig = DEFAULT_CONFIG) -> np.ndarray:
    """T_W_tcp(q).

    Args:
        q: (7,) joint positions, radians.
        config: planning settings (base pose, TCP offset, fingers).

    Returns:
        (4, 4) homogeneous pose of the TCP in W (metres).
    """
    import pinocchio as pin

    kin = _kin(config)
    data = kin.model.createData()
    pin.framesForwardKinematics(kin.model, data, np.asarray(q, dtype=float))
    return config.base_pose() @ data.oMf[kin.tcp_frame_id].homogeneous


# ----------------------------------------------------------------------------------------------------------------
# inverse kinematics
# ----------------------------------------------------------------------------------------------------------------
@dataclass
class IKResult:
    """Result of :func:`solve_ik`.

    Attributes:
        q: (7,) the solution (or, on failure, the best iterate over all seeds), radians.
        success: converged within both tolerances (and valid, if a validity function was given).
        position_error_m: ||p(q) - p*|| in metres.
        rotation_error_rad: angle of R(q)^T R* in radians.
        iterations: DLS iterations of the seed that produced ``q``.
        reason: why it failed ("" on success).
    """

    q: np.ndarray
    success: bool
    position_error_m: float
    rotation_error_rad: float
    iterations: int
    reason: str = ""


def _dls(kin: PandaKinematics, data: object, T_base_tcp_target: object, q0: np.ndarray, lo: np.ndarray,
         hi: np.ndarray, config: PlanningConfig) -> tuple[np.ndarray, float, float, int]:
    """One DLS run; returns (q (7,), position error m, rotation error rad, iterations)."""
    import pinocchio as pin

    model, fid = kin.model, kin.tcp_frame_id
    q = np.clip(np.asarray(q0, dtype=float), lo, hi)
    eye6 = np.eye(6)
    damp2 = config.ik_damping ** 2
    pos_err = rot_err = np.inf
    it = 0
    for it in range(config.ik_max_iterations + 1):
        pin.framesForwardKinematics(model, data, q)
        T_err = data.oMf[fid].actInv(T_base_tcp_target)
        err = pin.log6(T_err).vector
        pos_err = float(np.linalg.norm(T_err.translation))
        rot_err = float(np.linalg.norm(err[3:]))
        if pos_err <= config.ik_position_tol_m and rot_err <= config.ik_rotation_tol_rad:
            break
        if it == config.ik_max_iterations:
            break
        J = pin.Jlog6(T_err) @ pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL)
        dq = J.T @ np.linalg.solve(J @ J.T + damp2 * eye6, err)
        dq = np.clip(dq, -config.ik_max_step_rad, config.ik_max_step_rad)
        q = np.clip(q + config.ik_step_size * dq, lo, hi)
    return q, pos_err, rot_err, it


def _wrap_into(angle: float, lo: float, hi: float) -> float:
    """``angle`` + 2 pi k brought into [lo, hi] when possible, else clipped (radians)."""
    centred = (angle - lo) % (2 * np.pi) + lo
    return float(np.clip(centred, lo, hi))


def solve_ik(T_W_tcp: np.ndarray, q_seed: np.ndarray, config: PlanningConfig = DEFAULT_CONFIG,
             is_valid: Optional[Callable[[np.ndarray], bool]] = None) -> IKResult:
    """Inverse kinematics of the TCP by damped least squares from several seeds.

    Args:
        T_W_tcp: (4, 4) target TCP pose in W (metres).
        q_seed: (7,) seed configuration, radians; the returned solution is the converged one nearest to it.
        config: tolerances, limits, seeds.
        is_valid: optional predicate on (7,) configurations (e.g. :meth:`StateValidityChecker.is_valid`); converged
            solutions failing it are discarded.

    Returns:
        :class:`IKResult`; on failure ``q`` is the iterate with the smallest position error and ``reason`` says why.
    """
    import pinocchio as pin

    kin = _kin(config)
    lo, hi = kin.limits(config.joint_limit_margin_rad)
    T_target = np.linalg.solve(config.base_pose(), np.asarray(T_W_tcp, dtype=float))
    target = pin.SE3(T_target[:3, :3], T_target[:3, 3])
    q_seed = np.asarray(q_seed, dtype=float).reshape(_NDOF)
    ready = np.asarray(PANDA_READY_Q)
    rng = np.random.default_rng(config.ik_rng_seed)
    # the ready pose with joint 7 turned to the target's yaw about the (downward) TCP z; the TCP yaw in W
    # decreases as q7 increases when the hand points down, and the ready pose has yaw READY_TCP_YAW_RAD
    yaw = float(np.arctan2(T_target[1, 0], T_target[0, 0]))
    ready_yaw = ready.copy()
    ready_yaw[-1] = _wrap_into(ready[-1] + READY_TCP_YAW_RAD - yaw, lo[-1], hi[-1])
    seeds = [q_seed, ready, ready_yaw]
    for k in range(config.ik_num_random_seeds):
        centre = q_seed if k % 2 == 0 else ready
        seeds.append(centre + rng.normal(0.0, config.ik_random_seed_std_rad, _NDOF))
    data = kin.model.createData()
    best: Optional[IKResult] = None
    best_fail: Optional[IKResult] = None
    n_invalid = 0
    for seed in seeds:
        q, pe, re, it = _dls(kin, data, target, seed, lo, hi, config)
        converged = pe <= config.ik_position_tol_m and re <= config.ik_rotation_tol_rad
        if converged and (is_valid is None or is_valid(q)):
            if best is None or np.linalg.norm(q - q_seed) < np.linalg.norm(best.q - q_seed):
                best = IKResult(q=q, success=True, position_error_m=pe, rotation_error_rad=re, iterations=it)
        else:
            n_invalid += int(converged)
            if best_fail is None or pe < best_fail.position_error_m:
                best_fail = IKResult(q=q, success=False, position_error_m=pe, rotation_error_rad=re, iterations=it)
    if best is not None:
        return best
    assert best_fail is not None
    if n_invalid:
        best_fail.reason = f"IK solutions found from {n_invalid} seed(s) but all are in collision"
    else:
        best_fail.reason = (f"IK did not converge from {len(seeds)} seeds (closest error "
                            f"{100 * best_fail.position_error_m:.1f} cm, {best_fail.rotation_error_rad:.3f} rad)")
    return best_fail


# ----------------------------------------------------------------------------------------------------------------
# collision checking
# ----------------------------------------------------------------------------------------------------------------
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


# ----------------------------------------------------------------------------------------------------------------
# path planning
# ----------------------------------------------------------------------------------------------------------------
_OMPL_SEEDED = False


def _plan_path(q_start: np.ndarray, q_goal: np.ndarray, checker: StateValidityChecker,
               config: PlanningConfig) -> tuple[Optional[list[np.ndarray]], str]:
    """(waypoints or None, reason). See :func:`plan_path`."""
    q_start = np.asarray(q_start, dtype=float).reshape(_NDOF)
    q_goal = np.asarray(q_goal, dtype=float).reshape(_NDOF)
    if not checker.is_valid(q_start):
        return None, f"the start configuration is invalid (collisions: {checker.collisions(q_start)})"
    if not checker.is_valid(q_goal):
        return None, f"the goal configuration is invalid (collisions: {checker.collisions(q_goal)})"
    if checker.motion_valid(q_start, q_goal):
        return [q_start, q_goal], ""

    import ompl.base as ob
    import ompl.geometric as og
    import ompl.util as ou

    ou.setLogLevel(ou.LogLevel.LOG_WARN)
    global _OMPL_SEEDED
    if not _OMPL_SEEDED:  # OMPL takes a global seed only before its first random number, i.e. once per process
        ou.RNG.setSeed(config.ompl_rng_seed)
        _OMPL_SEEDED = True
    space = ob.RealVectorStateSpace(_NDOF)
    bounds = ob.RealVectorBounds(_NDOF)
    for i in range(_NDOF):
        bounds.setLow(i, float(checker.lo[i]))
        bounds.setHigh(i, float(checker.hi[i]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(lambda s: checker.is_valid(np.array([s[i] for i in range(_NDOF)])))
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(config.validity_resolution_rad / space.getMaximumExtent())
    start, goal = space.allocState(), space.allocState()
    for i in range(_NDOF):
        start[i] = float(q_start[i])
        goal[i] = float(q_goal[i])
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(og.RRTConnect(si))
    status = ss.solve(config.plan_time_limit_s)
    if not (bool(status) and ss.haveExactSolutionPath()):
        return None, (f"no collision-free path found within {config.plan_time_limit_s:.1f} s "
                      f"({status.asString() if hasattr(status, 'asString') else status})")
    ss.simplifySolution(config.simplify_time_limit_s)
    path = ss.getSolutionPath()
    waypoints = [np.array([path.getState(k)[i] for i in range(_NDOF)]) for k in range(path.getStateCount())]
    waypoints[0], waypoints[-1] = q_start, q_goal
    if not checker.path_valid(waypoints):  # OMPL and we discretise alike; guard anyway
        return None, "the planner's path failed the re-check at the validity resolution"
    return waypoints, ""


def plan_path(q_start: np.ndarray, q_goal: np.ndarray, cloud_W: Optional[np.ndarray] = None,
              config: PlanningConfig = DEFAULT_CONFIG,
              checker: Optional[StateValidityChecker] = None) -> Optional[list[np.ndarray]]:
    """A collision-free joint-space path: the straight line if valid, else RRTConnect + simplification.

    Args:
        q_start: (7,) start, radians.
        q_goal: (7,) goal, radians.
        cloud_W: (N, 3) obstacle points in W (metres) or None; ignored when ``checker`` is given.
        config: planning settings.
        checker: a prebuilt :class:`StateValidityChecker` (reused across calls to save its construction).

    Returns:
        A list of (7,) waypoints from q_start to q_goal (straight segments between them are valid), or None.
    """
    checker = checker if checker is not None else StateValidityChecker(config, cloud_W)
    return _plan_path(q_start, q_goal, checker, config)[0]


# ----------------------------------------------------------------------------------------------------------------
# time parametrization
# ----------------------------------------------------------------------------------------------------------------
@dataclass
class Trajectory:
    """A sampled joint trajectory.

    Attributes:
        times: (T,) seconds from the segment start, increasing, last = duration.
        q: (T, 7) positions, radians.
        dq: (T, 7) velocities, rad/s.
    """

    times: np.ndarray
    q: np.ndarray
    dq: np.ndarray

    @property
    def duration(self) -> float:
        """Seconds."""
        return float(self.times[-1])


def time_parametrize(waypoints: np.ndarray, config: PlanningConfig = DEFAULT_CONFIG
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Jerk-limited, rest-to-rest Ruckig profiles between consecutive waypoints, concatenated and sampled.

    Each segment is the 1-D path q(s) = q_k + s (q_{k+1} - q_k), s in [0, 1], and Ruckig times s with the limits
    v_s = min_i v_i / |d_i| (same for acceleration and jerk; only moving joints count), so every joint respects its
    own limit and the motion stays exactly on the collision-checked straight line.

    Args:
        waypoints: (K, 7) joint positions, radians, K >= 1.
        config: the limits, ``dynamics_scale`` and ``sample_period_s``.

    Returns:
        times (T,) in s from 0, q (T, 7) in rad, dq (T, 7) in rad/s; the last sample is exactly the last waypoint
        at rest.
    """
    import ruckig

    wps = np.asarray(waypoints, dtype=float).reshape(-1, _NDOF)
    if len(wps) == 1:
        return np.zeros(1), wps.copy(), np.zeros((1, _NDOF))
    scale = config.dynamics_scale
    v_max = scale * np.asarray(config.max_velocity, dtype=float)
    a_max = scale * np.asarray(config.max_acceleration, dtype=float)
    j_max = scale * np.asarray(config.max_jerk, dtype=float)
    otg = ruckig.Ruckig(1)
    inp = ruckig.InputParameter(1)
    segments, durations, starts_q, deltas = [], [], [], []
    for a, b in zip(wps[:-1], wps[1:]):
        d = b - a
        moving = np.abs(d) > 0.0
        if not np.any(moving):
            continue
        # the segment as a 1-D path q = a + s d, s in [0, 1]: per-joint limits become limits on s
        inp.current_position, inp.target_position = [0.0], [1.0]
        inp.current_velocity = inp.current_acceleration = [0.0]
        inp.target_velocity = inp.target_acceleration = [0.0]
        inp.max_velocity = [float(np.min(v_max[moving] / np.abs(d[moving])))]
        inp.max_acceleration = [float(np.min(a_max[moving] / np.abs(d[moving])))]
        inp.max_jerk = [float(np.min(j_max[moving] / np.abs(d[moving])))]
        traj = ruckig.Trajectory(1)
        result = otg.calculate(inp, traj)
        if result not in (ruckig.Result.Working, ruckig.Result.Finished):
            raise RuntimeError(f"Ruckig failed between waypoints: {result}")
        segments.append(traj)
        durations.append(float(traj.duration))
        starts_q.append(a)
        deltas.append(d)
    if not segments:
        return np.zeros(1), wps[-1:].copy(), np.zeros((1, _NDOF))
    starts = np.concatenate([[0.0], np.cumsum(durations)])
    total = float(starts[-1])
    times = np.arange(0.0, total, config.sample_period_s)
    times = np.append(times, total)
    q = np.empty((len(times), _NDOF))
    dq = np.empty((len(times), _NDOF))
    seg_idx = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(segments) - 1)
    for k, (t, i) in enumerate(zip(times, seg_idx)):
        pos, vel, _ = segments[i].at_time(min(t - starts[i], durations[i]))
        q[k] = starts_q[i] + pos[0] * deltas[i]
        dq[k] = vel[0] * deltas[i]
    q[-1], dq[-1] = wps[-1], 0.0
    return times, q, dq


# ----------------------------------------------------------------------------------------------------------------
# the grasp motion
# ----------------------------------------------------------------------------------------------------------------
@dataclass
class GraspMotion:
    """Result of :func:`plan_grasp_motion`.

    Attributes:
        success: all stages succeeded.
        reason: why not ("" on success).
        q_pregrasp / q_grasp / q_lift: (7,) IK solutions, radians (None when not reached).
        approach_path: (7,) waypoints from q_current to q_pregrasp (None when not planned).
        to_pregrasp / approach / lift: the three time-parametrized segments (None when not reached).
        timings_s: seconds per stage ("ik_pregrasp", "ik_grasp", "ik_lift", "checker", "plan_pregrasp",
            "check_approach", "check_lift", "time_parametrize", "total").
    """

    success: bool
    reason: str = ""
    q_pregrasp: Optional[np.ndarray] = None
    q_grasp: Optional[np.ndarray] = None
    q_lift: Optional[np.ndarray] = None
    approach_path: Optional[list[np.ndarray]] = None
    to_pregrasp: Optional[Trajectory] = None
    approach: Optional[Trajectory] = None
    lift: Optional[Trajectory] = None
    timings_s: dict[str, float] = field(default_factory=dict)


def top_down_grasp_pose(position_W: Sequence[float], yaw_rad: float) -> np.ndarray:
    """(4, 4) TCP pose in W with R = Rz(yaw) Rx(pi) (approach straight down) at ``position_W`` (3,) metres."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])  # Rz(yaw) @ diag(1, -1, -1)
    T[:3, 3] = position_W
    return T


def plan_grasp_motion(q_current: np.ndarray, T_W_grasp: np.ndarray, cloud_W: Optional[np.ndarray] = None,
                      config: PlanningConfig = DEFAULT_CONFIG) -> GraspMotion:
    """Pre-grasp, grasp and lift for a grasp pose: IK, a collision-free path, straight approach/lift, timing.

    The pre-grasp is the grasp moved ``pregrasp_offset_m`` back along the approach axis (TCP -z; +z_W for a
    top-down grasp); the lift is the grasp moved ``lift_m`` up along +z_W, same orientation. IK is seeded in chain
    (q_current -> pre-grasp -> grasp -> lift) and its solutions must be collision-free. current -> pre-grasp is
    :func:`plan_path`; pre-grasp -> grasp and grasp -> lift are straight joint-space lines, checked. Near the grasp
    the cloud is ignored for the hand and fingers (see the module docstring); the grasped object is not modelled
    during the lift.

    Args:
        q_current: (7,) current joints, radians.
        T_W_grasp: (4, 4) grasp TCP pose in W, metres.
        cloud_W: (N, 3) obstacle points in W (the scene, grasped object included), or None.
        config: planning settings.

    Returns:
        :class:`GraspMotion`; ``success=False`` with ``reason`` on any failure (nothing is raised for planning
        failures).
    """
    t_total = time.perf_counter()
    timings: dict[str, float] = {}
    T_grasp = np.asarray(T_W_grasp, dtype=float)
    T_pre = T_grasp.copy()
    T_pre[:3, 3] -= config.pregrasp_offset_m * T_grasp[:3, 2]
    T_lift = T_grasp.copy()
    T_lift[2, 3] += config.lift_m
    out = GraspMotion(success=False, timings_s=timings)

    def fail(reason: str) -> GraspMotion:
        out.reason = reason
        timings["total"] = time.perf_counter() - t_total
        return out

    t0 = time.perf_counter()
    checker = StateValidityChecker(config, cloud_W, ignore_center_W=T_grasp[:3, 3])
    timings["checker"] = time.perf_counter() - t0
    q_current = np.asarray(q_current, dtype=float).reshape(_NDOF)
    if not checker.is_valid(q_current):
        return fail(f"the current configuration is invalid (collisions: {checker.collisions(q_current)})")

    seed = q_current
    solutions = []
    for name, T in (("pre-grasp", T_pre), ("grasp", T_grasp), ("lift", T_lift)):
        t0 = time.perf_counter()
        ik = solve_ik(T, seed, config, is_valid=checker.is_valid)
        timings[f"ik_{name.replace('-', '')}"] = time.perf_counter() - t0
        if not ik.success:
            return fail(f"IK failed for the {name}: {ik.reason}")
        solutions.append(ik.q)
        seed = ik.q
    out.q_pregrasp, out.q_grasp, out.q_lift = solutions

    t0 = time.perf_counter()
    path, reason = _plan_path(q_current, out.q_pregrasp, checker, config)
    timings["plan_pregrasp"] = time.perf_counter() - t0
    if path is None:
        return fail(f"no path to the pre-grasp: {reason}")
    out.approach_path = path
    for key, label, a, b in (("check_approach", "pre-grasp -> grasp", out.q_pregrasp, out.q_grasp),
                             ("check_lift", "grasp -> lift", out.q_grasp, out.q_lift)):
        t0 = time.perf_counter()
        ok = checker.motion_valid(a, b)
        timings[key] = time.perf_counter() - t0
        if not ok:
            return fail(f"the straight {label} segment is in collision")

    t0 = time.perf_counter()
    out.to_pregrasp = Trajectory(*time_parametrize(np.asarray(path), config))
    out.approach = Trajectory(*time_parametrize(np.stack([out.q_pregrasp, out.q_grasp]), config))
    out.lift = Trajectory(*time_parametrize(np.stack([out.q_grasp, out.q_lift]), config))
    timings["time_parametrize"] = time.perf_counter() - t0
    out.success = True
    timings["total"] = time.perf_counter() - t_total
    return out
