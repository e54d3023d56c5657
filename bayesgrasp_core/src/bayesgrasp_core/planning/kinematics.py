r"""Robot model and kinematics: :class:`PandaKinematics`, :func:`load_panda`, :func:`forward_kinematics`, IK.

:func:`load_panda` builds (cached per finger opening and TCP offset) the reduced 7-DoF Pinocchio model of
example-robot-data's Panda with both fingers locked, its collision geometry, and the TCP frame ``bayesgrasp_tcp``
(``panda_hand_tcp`` shifted along its z). :func:`forward_kinematics` gives :math:`T_{W,E}(q)`; :func:`solve_ik`
(result :class:`IKResult`) runs damped least squares on the SE(3) log error in the TCP frame from several seeds
and keeps the converged (optionally valid) solution nearest the caller's seed. The equations are in the package
docstring, sections "Robot model" and "Inverse kinematics".
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from .config import (
    _ERD_PANDA_SUBPATH,
    _NDOF,
    ARM_JOINTS,
    DEFAULT_CONFIG,
    FINGER_JOINTS,
    NOMINAL_TCP_FRAME,
    PANDA_READY_Q,
    READY_TCP_YAW_RAD,
    TCP_FRAME,
    PlanningConfig,
    panda_urdf_path,
)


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
