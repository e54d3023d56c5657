r"""The simulated Franka Emika Panda arm (7 revolute joints + a two-finger gripper) in a pybullet physics client.

ROS-free: this module knows pybullet and numpy only. The cell's ROS node wraps it.

Model
-----
The arm is pybullet_data's ``franka_panda/panda.urdf``, loaded with a fixed base in the caller's physics client
(every pybullet call names ``physicsClientId``; the default client is never used implicitly). Its joint names are
those of example-robot-data's Panda, the model Pinocchio loads for planning (:func:`pinocchio_panda_urdf_path`):
``panda_joint1`` ... ``panda_joint7`` for the arm, ``panda_finger_joint1`` / ``panda_finger_joint2`` for the fingers.

The base frame ``panda_link0`` is placed at ``T_W_base`` (4x4, metres). pybullet's ``loadURDF`` places the *link
frame* of the base at the given pose (``getBasePositionAndOrientation`` reports the base's inertial frame instead,
0.05 m above it for this URDF), so no inertial correction is needed; :meth:`PandaArm.link_pose_W` reads URDF link
frames (``worldLinkFramePosition``), never centres of mass.

Kinematics of the two URDFs, measured (see ``tests/test_sim_arm.py``)
---------------------------------------------------------------------
The joint origins and axes of the two files are identical, so for the same joint vector ``q`` the frames
``panda_link1`` ... ``panda_link8`` and ``panda_hand`` coincide (to ~1e-7 m, pybullet's float32 link-frame output).
They differ in three ways:

* **TCP.** pybullet's TCP link ``panda_grasptarget`` is 0.105 m along ``panda_hand``'s z; example-robot-data's
  ``panda_hand_tcp`` (Franka's nominal TCP) is 0.1034 m along it. So, for every ``q``,

  .. math::  T_{W,\mathrm{grasptarget}}(q) = T_{W,\mathrm{panda\_hand\_tcp}}(q)\,
             \mathrm{Trans}(0, 0, \mathtt{GRASPTARGET\_MINUS\_PINOCCHIO\_TCP\_Z\_M}),\qquad
             \mathtt{GRASPTARGET\_MINUS\_PINOCCHIO\_TCP\_Z\_M} = 0.105 - 0.1034 = 0.0016\ \mathrm{m},

  a pure translation of 1.6 mm along the approach axis, no rotation (constant over configurations).
* **Joint limits.** pybullet's file has wider limits than the real arm (e.g. joint 1: +-2.9671 rad vs +-2.8973 rad;
  joint 4 upper: 0.0 vs -0.0698 rad). This module validates against the limits of the URDF it loads (pybullet's).
  A planner that uses the Pinocchio model is stricter, so its output always passes here.
* **Dynamics.** pybullet's file carries placeholder inertias (0.1 kg m^2 on every link) and finger effort 20 N;
  pybullet recomputes inertia tensors from the collision shapes unless ``URDF_USE_INERTIA_FROM_FILE`` is set.
  The simulated dynamics are a plausible stand-in, not an identified model.

pybullet ignores the URDF ``<mimic>`` tag of ``panda_finger_joint2``: both fingers are driven, each to half the
commanded width.

Control
-------
Each physics step of ``dt = 1 / control_rate_hz`` (240 Hz, pybullet's default time step; the client's
``fixedTimeStep`` must equal it) the arm's joints get a ``POSITION_CONTROL`` target ``(P, V)``. pybullet's motor
(``btMultiBodyJointMotor``) is a velocity-level constraint solved together with gravity and contacts under a force
bound: it asks for the end-of-step joint velocity

.. math::  \dot q_{k+1} = k_p\,\frac{P - q_k}{dt} + k_d\,(V - \dot q_k) + \dot q_k,

applying at most ``max_forces_nm`` (the Panda's torque limits: 87 N m on joints 1-4, 12 N m on joints 5-7), with
``k_p`` / ``k_d`` = ``position_gains`` / ``velocity_gains``; then ``q_{k+1} = q_k + dt qdot_{k+1}`` (semi-implicit
Euler). With ``k_d = 1`` and the force bound not reached this is a kinematic servo,
``q_{k+1} = q_k + k_p (P - q_k) + dt V``. So the step ``[t_k, t_{k+1}]`` is commanded with the reference *at its
start*, ``P = q_ref(t_k)``, ``V = qdot_ref(t_k)``: the error then obeys ``e_{k+1} = (1 - k_p) e_k + O(dt^2 qddot)``
and has no steady-state lag. (Commanding the reference at ``t_{k+1}`` with its velocity would make the arm lead
by exactly ``dt qdot_ref``, 3.9e-3 rad at 0.94 rad/s, whatever the gain.) The measured errors are therefore tiny
(~4e-5 rad max on a 2 s quintic with velocities, ~5e-4 rad with linear interpolation, whose velocity jumps at the
waypoints): this simulates the Panda's joint controller as near-ideal, not its real tracking lag.

:meth:`PandaArm.follow_trajectory` samples a joint trajectory (``times_s`` (T,), ``positions`` (T, 7), optional
``velocities`` (T, 7)) at ``t_k = k dt`` (the last sample is exactly ``times_s[-1]``):

* without velocities, linear interpolation: on ``[t_i, t_{i+1}]`` with ``s = (t - t_i) / h``, ``h = t_{i+1} - t_i``,
  ``q(t) = (1 - s) p_i + s p_{i+1}`` and the velocity target is the segment slope ``(p_{i+1} - p_i) / h``;
* with velocities, cubic Hermite interpolation:
  ``q(t) = h00(s) p_i + h h10(s) v_i + h01(s) p_{i+1} + h h11(s) v_{i+1}`` with ``h00 = 2s^3 - 3s^2 + 1``,
  ``h10 = s^3 - 2s^2 + s``, ``h01 = -2s^3 + 3s^2``, ``h11 = s^3 - s^2``, and its exact time derivative as the
  velocity target (C^1 across waypoints).

If ``times_s[0] > 0`` the trajectory starts from the measured joint positions at t = 0 (with zero velocity), as a
ROS ``joint_trajectory_controller`` does; if ``times_s[0] == 0`` the first waypoint must be the current
configuration within ``start_tolerance_rad``. The whole sampled reference (not only the waypoints) is checked
against the URDF's position limits and ``velocity_limit_scale`` x its velocity limits before anything moves; a bad
input raises ``ValueError`` and leaves the simulation untouched.

After each step the tracking error ``e_{k+1} = q(t_{k+1}) - q_ref(t_{k+1})`` (7,) is recorded. After the last
sample the final waypoint is held for ``settle_time_s`` (default 0). :class:`TrackingReport` gives ``max |e|`` and
``RMS(e)`` over the trajectory steps and joints, the error at ``times_s[-1]`` and after settling, and
``reached = max_j |final error_j| <= reached_tolerance_rad``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet
import pybullet_data

from bayesgrasp_core.planning import panda_urdf_path
from sim_bridge.sim.geometry import matrix_to_quat_xyzw, quat_xyzw_to_matrix

__all__ = [
    "ARM_JOINT_NAMES",
    "FINGER_JOINT_NAMES",
    "GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M",
    "PandaArm",
    "PandaArmConfig",
    "TrackingReport",
    "pinocchio_panda_urdf_path",
]

ARM_JOINT_NAMES: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
"""The 7 arm joints, base to flange: the example-robot-data / Pinocchio names."""

FINGER_JOINT_NAMES: tuple[str, ...] = ("panda_finger_joint1", "panda_finger_joint2")
"""The two prismatic finger joints; each opens by half the gripper width (metres)."""

GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M: float = 0.105 - 0.1034
"""pybullet ``panda_grasptarget`` minus example-robot-data ``panda_hand_tcp``, along ``panda_hand`` z (metres)."""

_NUM_ARM_JOINTS = len(ARM_JOINT_NAMES)
_STEP_ROUNDING = 1e-9  # a duration within this many steps of a whole number of steps is that number


def _default_urdf_path() -> str:
    return str(Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf")


def pinocchio_panda_urdf_path() -> Path:
    """The example-robot-data Panda URDF (the model Pinocchio loads): :func:`bayesgrasp_core.planning.panda_urdf_path`."""
    return panda_urdf_path()


@dataclass(frozen=True)
class PandaArmConfig:
    """Settings of :class:`PandaArm`. Units: metres, radians, seconds, newtons, newton metres.

    Attributes:
        urdf_path: the arm's URDF; default pybullet_data's ``franka_panda/panda.urdf``.
        urdf_flags: pybullet ``loadURDF`` flags; default 0 (inertia recomputed from collision shapes, no
            self-collision).
        control_rate_hz: control and physics rate; default 240 Hz (pybullet's default step 1/240 s). The client's
            ``fixedTimeStep`` must equal ``1 / control_rate_hz``.
        time_step_tolerance_s: allowed mismatch between the client's time step and ``1 / control_rate_hz``;
            default 1e-9 s.
        tcp_link_name: the TCP link; default ``panda_grasptarget`` (0.105 m along ``panda_hand`` z).
        q_ready: the "ready" configuration (7,) rad; default (0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4), Franka's.
        position_gains: pybullet ``positionGain`` per arm joint (7,); default 0.3 (see the module docstring for
            the control law: the fraction of the position error corrected per step).
        velocity_gains: pybullet ``velocityGain`` per arm joint (7,); default 1.0.
        max_forces_nm: the motor force bound per arm joint (7,) N m; default the Panda's torque limits
            (87, 87, 87, 87, 12, 12, 12).
        gripper_max_width_m: the fully open gripper; default 0.08 m (0.04 m per finger).
        finger_force_n: the motor force bound per finger; default 20 N (the URDF's finger effort).
        finger_position_gain: pybullet ``positionGain`` of each finger; default 0.3.
        finger_velocity_gain: pybullet ``velocityGain`` of each finger; default 1.0.
        reached_tolerance_rad: :attr:`TrackingReport.reached` holds when every joint's final error is within it;
            default 0.005 rad (0.29 deg).
        start_tolerance_rad: when ``times_s[0] == 0`` the first waypoint may differ from the measured
            configuration by at most this, per joint; default 0.01 rad.
        settle_time_s: the final waypoint is held this long after the trajectory ends before the final error is
            measured; default 0 s (the final error is the error at ``times_s[-1]``).
        velocity_limit_scale: the sampled reference velocity may reach this multiple of the URDF's velocity
            limits; default 1.0.
        limit_tolerance: slack on the position (rad) and velocity (rad/s) limit checks for round-off; default 1e-9.
    """

    urdf_path: str = field(default_factory=_default_urdf_path)
    urdf_flags: int = 0
    control_rate_hz: float = 240.0
    time_step_tolerance_s: float = 1e-9
    tcp_link_name: str = "panda_grasptarget"
    q_ready: tuple[float, ...] = (0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4)
    position_gains: tuple[float, ...] = (0.3,) * _NUM_ARM_JOINTS
    velocity_gains: tuple[float, ...] = (1.0,) * _NUM_ARM_JOINTS
    max_forces_nm: tuple[float, ...] = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
    gripper_max_width_m: float = 0.08
    finger_force_n: float = 20.0
    finger_position_gain: float = 0.3
    finger_velocity_gain: float = 1.0
    reached_tolerance_rad: float = 0.005
    start_tolerance_rad: float = 0.01
    settle_time_s: float = 0.0
    velocity_limit_scale: float = 1.0
    limit_tolerance: float = 1e-9

    def __post_init__(self) -> None:
        for name in ("q_ready", "position_gains", "velocity_gains", "max_forces_nm"):
            value = getattr(self, name)
            if len(value) != _NUM_ARM_JOINTS:
                raise ValueError(f"PandaArmConfig.{name} needs {_NUM_ARM_JOINTS} values, got {len(value)}")
        positive = ("control_rate_hz", "gripper_max_width_m", "finger_force_n", "reached_tolerance_rad",
                    "velocity_limit_scale")
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise ValueError(f"PandaArmConfig.{name} must be > 0, got {getattr(self, name)}")
        for name in ("start_tolerance_rad", "settle_time_s", "limit_tolerance", "time_step_tolerance_s"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"PandaArmConfig.{name} must be >= 0, got {getattr(self, name)}")
        if min(self.max_forces_nm) <= 0.0:
            raise ValueError(f"PandaArmConfig.max_forces_nm must be > 0, got {self.max_forces_nm}")

    @property
    def dt_s(self) -> float:
        """The control / physics period 1 / control_rate_hz (s)."""
        return 1.0 / self.control_rate_hz


@dataclass(frozen=True)
class TrackingReport:
    """How well :meth:`PandaArm.follow_trajectory` tracked its reference.

    Attributes:
        max_error_rad: max over trajectory steps and joints of |q - q_ref| (rad).
        rms_error_rad: RMS over trajectory steps and joints of q - q_ref (rad).
        max_error_per_joint_rad: (7,) max over trajectory steps of |q_j - q_ref_j| (rad).
        end_error_rad: max over joints of |q - q_final| at ``times_s[-1]``, before settling (rad).
        final_error_rad: max over joints of |q - q_final| after ``settle_time_s`` (rad).
        final_error_per_joint_rad: (7,) signed q - q_final after settling (rad).
        duration_s: simulated time, trajectory plus settling (s).
        steps: physics steps taken, trajectory plus settling.
        reached: ``final_error_rad <= reached_tolerance_rad``.
    """

    max_error_rad: float
    rms_error_rad: float
    max_error_per_joint_rad: np.ndarray
    end_error_rad: float
    final_error_rad: float
    final_error_per_joint_rad: np.ndarray
    duration_s: float
    steps: int
    reached: bool


def _validate_transform(T: np.ndarray, name: str, atol: float = 1e-6) -> np.ndarray:
    """A homogeneous transform (4, 4) with an orthonormal, right-handed rotation; returned as float64."""
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"{name} must be a 4x4 homogeneous transform, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{name} has non-finite entries")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=atol) or np.linalg.det(R) <= 0.0:
        raise ValueError(f"{name}'s rotation block is not a proper rotation (R R^T != I or det R <= 0)")
    if not np.allclose(T[3], (0.0, 0.0, 0.0, 1.0), atol=atol):
        raise ValueError(f"{name}'s last row must be (0, 0, 0, 1), got {T[3]}")
    return T


class PandaArm:
    """A Franka Panda in a pybullet physics client, driven by joint position control at the control rate.

    Args:
        client_id: the pybullet physics client (``pybullet.connect``'s return value) the arm lives in.
        T_W_base: (4, 4) pose of ``panda_link0`` in the world frame W, metres.
        config: the settings; default :class:`PandaArmConfig`'s.

    The arm is reset to ``config.q_ready`` with the gripper fully open. It neither sets gravity nor steps the
    world on construction: the world (its owner) does that.

    Raises:
        ValueError: on a bad ``T_W_base``, a client whose time step is not ``1 / control_rate_hz``, or a URDF
            without the expected joints and TCP link.
    """

    def __init__(self, client_id: int, T_W_base: np.ndarray, config: PandaArmConfig | None = None) -> None:
        self._config = config if config is not None else PandaArmConfig()
        self._client = int(client_id)
        if not pybullet.isConnected(physicsClientId=self._client):
            raise ValueError(f"pybullet client {self._client} is not connected")
        step_s = pybullet.getPhysicsEngineParameters(physicsClientId=self._client)["fixedTimeStep"]
        if abs(step_s - self._config.dt_s) > self._config.time_step_tolerance_s:
            raise ValueError(
                f"the physics client's time step is {step_s} s but the arm controls at "
                f"{self._config.control_rate_hz} Hz (step {self._config.dt_s} s): set "
                "pybullet.setTimeStep(1 / control_rate_hz) or change PandaArmConfig.control_rate_hz")
        self._T_W_base = _validate_transform(T_W_base, "T_W_base")
        self._body = pybullet.loadURDF(
            self._config.urdf_path,
            basePosition=self._T_W_base[:3, 3].tolist(),
            baseOrientation=matrix_to_quat_xyzw(self._T_W_base[:3, :3]).tolist(),
            useFixedBase=True,
            flags=self._config.urdf_flags,
            physicsClientId=self._client,
        )

        joint_index: dict[str, int] = {}
        link_index: dict[str, int] = {}
        lower: dict[str, float] = {}
        upper: dict[str, float] = {}
        vmax: dict[str, float] = {}
        for j in range(pybullet.getNumJoints(self._body, physicsClientId=self._client)):
            info = pybullet.getJointInfo(self._body, j, physicsClientId=self._client)
            name = info[1].decode()
            joint_index[name] = j
            link_index[info[12].decode()] = j
            lower[name], upper[name], vmax[name] = float(info[8]), float(info[9]), float(info[11])
        missing = [n for n in ARM_JOINT_NAMES + FINGER_JOINT_NAMES if n not in joint_index]
        if missing:
            raise ValueError(f"{self._config.urdf_path} lacks the joints {missing}")
        if self._config.tcp_link_name not in link_index:
            raise ValueError(f"{self._config.urdf_path} has no link {self._config.tcp_link_name!r}")
        self._link_index = link_index
        self._arm_idx = [joint_index[n] for n in ARM_JOINT_NAMES]
        self._finger_idx = [joint_index[n] for n in FINGER_JOINT_NAMES]
        self._lower = np.array([lower[n] for n in ARM_JOINT_NAMES])
        self._upper = np.array([upper[n] for n in ARM_JOINT_NAMES])
        self._vmax = np.array([vmax[n] for n in ARM_JOINT_NAMES])
        self._finger_upper = np.array([upper[n] for n in FINGER_JOINT_NAMES])
        if np.any(self._finger_upper < 0.5 * self._config.gripper_max_width_m - self._config.limit_tolerance):
            raise ValueError(f"the URDF's finger travel {self._finger_upper} m is below half of "
                             f"gripper_max_width_m = {self._config.gripper_max_width_m} m")
        q_ready = np.asarray(self._config.q_ready, dtype=float)
        self._check_within_limits(q_ready[None, :], "PandaArmConfig.q_ready")
        self._gripper_target_m = self._config.gripper_max_width_m
        self.reset(q_ready, self._config.gripper_max_width_m)

    # ------------------------------------------------------------------------------------------------ properties
    @property
    def client_id(self) -> int:
        """The pybullet physics client the arm lives in."""
        return self._client

    @property
    def body_id(self) -> int:
        """The arm's pybullet body unique id."""
        return self._body

    @property
    def config(self) -> PandaArmConfig:
        """The settings."""
        return self._config

    @property
    def T_W_base(self) -> np.ndarray:
        """(4, 4) pose of ``panda_link0`` in W, metres (a copy)."""
        return self._T_W_base.copy()

    @property
    def joint_names(self) -> list[str]:
        """The 7 arm joint names, base to flange (``panda_joint1`` ... ``panda_joint7``)."""
        return list(ARM_JOINT_NAMES)

    @property
    def finger_link_indices(self) -> list[int]:
        """pybullet link indices of the two fingers (a link's index is its parent joint's)."""
        return list(self._finger_idx)

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower (7,), upper (7,)) arm joint position limits from the loaded URDF, rad (copies)."""
        return self._lower.copy(), self._upper.copy()

    @property
    def gripper_target_m(self) -> float:
        """The last commanded total finger opening, metres."""
        return self._gripper_target_m

    @property
    def velocity_limits(self) -> np.ndarray:
        """(7,) arm joint velocity limits from the loaded URDF, rad/s (a copy)."""
        return self._vmax.copy()

    # ------------------------------------------------------------------------------------------------ state
    def reset(self, q: np.ndarray | None = None, gripper_width: float | None = None) -> None:
        """Teleport the arm to ``q`` and the gripper to ``gripper_width`` at zero velocity; motors hold there.

        Args:
            q: (7,) arm joint positions, rad; default ``config.q_ready``.
            gripper_width: total finger opening, metres, in [0, gripper_max_width_m]; default fully open.

        Raises:
            ValueError: on a wrong shape, a non-finite value, a joint outside its limits or a bad width.
        """
        q = np.asarray(self._config.q_ready if q is None else q, dtype=float)
        if q.shape != (_NUM_ARM_JOINTS,):
            raise ValueError(f"q must have shape ({_NUM_ARM_JOINTS},), got {q.shape}")
        self._check_finite(q, "q")
        self._check_within_limits(q[None, :], "q")
        width = self._config.gripper_max_width_m if gripper_width is None else float(gripper_width)
        self._check_width(width)
        for j, qj in zip(self._arm_idx, q):
            pybullet.resetJointState(self._body, j, float(qj), 0.0, physicsClientId=self._client)
        for j in self._finger_idx:
            pybullet.resetJointState(self._body, j, 0.5 * width, 0.0, physicsClientId=self._client)
        self._command_arm(q, np.zeros(_NUM_ARM_JOINTS))
        self.set_gripper(width)

    def joint_state(self) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """The measured joint state, arm then fingers.

        Returns:
            positions (9,) (rad for the arm, metres for each finger), velocities (9,) (rad/s, m/s), and the 9
            names: ``panda_joint1`` ... ``panda_joint7``, ``panda_finger_joint1``, ``panda_finger_joint2``.
        """
        states = pybullet.getJointStates(self._body, self._arm_idx + self._finger_idx,
                                         physicsClientId=self._client)
        positions = np.array([s[0] for s in states], dtype=float)
        velocities = np.array([s[1] for s in states], dtype=float)
        return positions, velocities, list(ARM_JOINT_NAMES + FINGER_JOINT_NAMES)

    def arm_positions(self) -> np.ndarray:
        """(7,) measured arm joint positions, rad."""
        states = pybullet.getJointStates(self._body, self._arm_idx, physicsClientId=self._client)
        return np.array([s[0] for s in states], dtype=float)

    def gripper_width(self) -> float:
        """The measured total finger opening (sum of the two finger joints), metres."""
        states = pybullet.getJointStates(self._body, self._finger_idx, physicsClientId=self._client)
        return float(sum(s[0] for s in states))

    def link_pose_W(self, link_name: str) -> np.ndarray:
        """(4, 4) pose of the URDF frame of ``link_name`` (``panda_link0`` ... ``panda_grasptarget``) in W, metres.

        Raises:
            ValueError: if the URDF has no such link.
        """
        if link_name == "panda_link0":
            return self._T_W_base.copy()
        if link_name not in self._link_index:
            raise ValueError(f"no link {link_name!r}; links: {['panda_link0', *self._link_index]}")
        state = pybullet.getLinkState(self._body, self._link_index[link_name], computeForwardKinematics=True,
                                      physicsClientId=self._client)
        T = np.eye(4)
        T[:3, :3] = quat_xyzw_to_matrix(np.asarray(state[5]))
        T[:3, 3] = state[4]
        return T

    def tcp_pose_W(self) -> np.ndarray:
        """(4, 4) pose of the TCP ``config.tcp_link_name`` (``panda_grasptarget``) in W, metres; z is the approach."""
        return self.link_pose_W(self._config.tcp_link_name)

    # ------------------------------------------------------------------------------------------------ commands
    def set_gripper(self, width_m: float) -> None:
        """Command the total finger opening ``width_m`` (metres, in [0, gripper_max_width_m]) as a position target.

        Each finger is driven to ``width_m / 2`` with force bound ``finger_force_n``; the fingers move as the
        simulation steps (:meth:`step`, :meth:`follow_trajectory`).

        Raises:
            ValueError: on a non-finite width or one outside [0, gripper_max_width_m].
        """
        width = float(width_m)
        self._check_width(width)
        n = len(self._finger_idx)
        pybullet.setJointMotorControlArray(
            self._body, self._finger_idx, pybullet.POSITION_CONTROL,
            targetPositions=[0.5 * width] * n, targetVelocities=[0.0] * n,
            forces=[self._config.finger_force_n] * n,
            positionGains=[self._config.finger_position_gain] * n,
            velocityGains=[self._config.finger_velocity_gain] * n,
            physicsClientId=self._client)
        self._gripper_target_m = width

    def step(self, n: int = 1) -> None:
        """Advance the physics client by ``n`` >= 0 steps of ``config.dt_s`` with the current motor targets.

        Raises:
            ValueError: if ``n`` is not a non-negative integer.
        """
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise ValueError(f"n must be a non-negative integer, got {n!r}")
        for _ in range(int(n)):
            pybullet.stepSimulation(physicsClientId=self._client)

    def follow_trajectory(self, times_s: np.ndarray, positions: np.ndarray,
                          velocities: np.ndarray | None = None) -> TrackingReport:
        """Track a joint trajectory at the control rate and report the tracking error (see the module docstring).

        Args:
            times_s: (T,) strictly increasing waypoint times, seconds from now, ``times_s[0] >= 0``,
                ``times_s[-1] > 0``.
            positions: (T, 7) arm joint positions at the waypoints, rad.
            velocities: optional (T, 7) arm joint velocities at the waypoints, rad/s: cubic Hermite
                interpolation when given, linear otherwise.

        Returns:
            The :class:`TrackingReport`.

        Raises:
            ValueError: on wrong shapes, non-finite values, non-monotonic or negative times, a first waypoint at
                t = 0 away from the current configuration, or a reference outside the position or velocity limits.
        """
        cfg = self._config
        times = np.asarray(times_s, dtype=float)
        pos = np.asarray(positions, dtype=float)
        if times.ndim != 1 or times.shape[0] < 1:
            raise ValueError(f"times_s must have shape (T,) with T >= 1, got {times.shape}")
        n_points = times.shape[0]
        if pos.shape != (n_points, _NUM_ARM_JOINTS):
            raise ValueError(f"positions must have shape (T, {_NUM_ARM_JOINTS}) = ({n_points}, "
                             f"{_NUM_ARM_JOINTS}), got {pos.shape}")
        vel: np.ndarray | None = None
        if velocities is not None:
            vel = np.asarray(velocities, dtype=float)
            if vel.shape != pos.shape:
                raise ValueError(f"velocities must have the shape of positions {pos.shape}, got {vel.shape}")
            self._check_finite(vel, "velocities")
        self._check_finite(times, "times_s")
        self._check_finite(pos, "positions")
        if times[0] < 0.0:
            raise ValueError(f"times_s must start at >= 0 s, got times_s[0] = {times[0]}")
        if n_points > 1 and np.any(np.diff(times) <= 0.0):
            k = int(np.argmax(np.diff(times) <= 0.0))
            raise ValueError(f"times_s must be strictly increasing: times_s[{k}] = {times[k]} >= "
                             f"times_s[{k + 1}] = {times[k + 1]}")
        if times[-1] <= 0.0:
            raise ValueError("the trajectory has zero duration (times_s[-1] == 0)")
        self._check_within_limits(pos, "positions")
        if vel is not None:
            self._check_velocity_limits(vel, "velocities")

        q_now = self.arm_positions()
        if times[0] > 0.0:  # start from the measured configuration at rest, like a joint_trajectory_controller
            times = np.concatenate([[0.0], times])
            pos = np.vstack([q_now, pos])
            if vel is not None:
                vel = np.vstack([np.zeros(_NUM_ARM_JOINTS), vel])
        else:
            offset = np.abs(pos[0] - q_now)
            if np.any(offset > cfg.start_tolerance_rad):
                j = int(np.argmax(offset))
                raise ValueError(
                    f"the first waypoint is at t = 0 but {ARM_JOINT_NAMES[j]} is {offset[j]:.4f} rad from the "
                    f"current configuration (start_tolerance_rad = {cfg.start_tolerance_rad}); start the "
                    "trajectory at the current configuration or give the first waypoint a time > 0")

        dt = cfg.dt_s
        n_steps = max(1, int(math.ceil(times[-1] / dt - _STEP_ROUNDING)))
        t_samples = np.minimum(np.arange(n_steps + 1) * dt, times[-1])  # t_0 = 0 ... t_N = times_s[-1]
        q_ref, qd_ref = self._interpolate(times, pos, vel, t_samples)
        self._check_within_limits(q_ref, "the interpolated trajectory")
        self._check_velocity_limits(qd_ref, "the interpolated trajectory's velocity")

        errors = np.empty((n_steps, _NUM_ARM_JOINTS))
        for k in range(n_steps):  # the step [t_k, t_k+1] is commanded with the reference at t_k
            self._command_arm(q_ref[k], qd_ref[k])
            pybullet.stepSimulation(physicsClientId=self._client)
            errors[k] = self.arm_positions() - q_ref[k + 1]
        q_final = pos[-1]
        end_error = float(np.max(np.abs(self.arm_positions() - q_final)))
        settle_steps = int(round(cfg.settle_time_s / dt))
        self._command_arm(q_final, np.zeros(_NUM_ARM_JOINTS))
        self.step(settle_steps)
        final_per_joint = self.arm_positions() - q_final
        final_error = float(np.max(np.abs(final_per_joint)))
        return TrackingReport(
            max_error_rad=float(np.max(np.abs(errors))),
            rms_error_rad=float(np.sqrt(np.mean(errors ** 2))),
            max_error_per_joint_rad=np.max(np.abs(errors), axis=0),
            end_error_rad=end_error,
            final_error_rad=final_error,
            final_error_per_joint_rad=final_per_joint,
            duration_s=(n_steps + settle_steps) * dt,
            steps=n_steps + settle_steps,
            reached=final_error <= cfg.reached_tolerance_rad,
        )

    # ------------------------------------------------------------------------------------------------ helpers
    def _command_arm(self, q: np.ndarray, qd: np.ndarray) -> None:
        """POSITION_CONTROL targets q (7,) rad and qd (7,) rad/s for the arm joints."""
        pybullet.setJointMotorControlArray(
            self._body, self._arm_idx, pybullet.POSITION_CONTROL,
            targetPositions=q.tolist(), targetVelocities=qd.tolist(),
            forces=list(self._config.max_forces_nm),
            positionGains=list(self._config.position_gains),
            velocityGains=list(self._config.velocity_gains),
            physicsClientId=self._client)

    @staticmethod
    def _interpolate(times: np.ndarray, pos: np.ndarray, vel: np.ndarray | None,
                     t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sample the trajectory (times (T,), pos (T, 7), vel (T, 7) | None) at t (N,): (q (N, 7), qd (N, 7))."""
        if times.shape[0] == 1:  # a single waypoint at t = 0 can only be held
            return np.repeat(pos, t.shape[0], axis=0), np.zeros((t.shape[0], pos.shape[1]))
        i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.shape[0] - 2)
        h = (times[i + 1] - times[i])[:, None]
        s = ((t - times[i])[:, None] / h).clip(0.0, 1.0)
        p0, p1 = pos[i], pos[i + 1]
        if vel is None:
            return p0 + s * (p1 - p0), (p1 - p0) / h
        v0, v1 = vel[i], vel[i + 1]
        s2, s3 = s * s, s * s * s
        q = ((2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * v0
             + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * h * v1)
        qd = ((6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * h * v0
              + (-6 * s2 + 6 * s) * p1 + (3 * s2 - 2 * s) * h * v1) / h
        return q, qd

    @staticmethod
    def _check_finite(x: np.ndarray, name: str) -> None:
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{name} has non-finite values")

    def _check_within_limits(self, q: np.ndarray, name: str) -> None:
        """q (N, 7) rad inside the URDF's position limits (with limit_tolerance), else a ValueError naming the point."""
        tol = self._config.limit_tolerance
        bad = (q < self._lower - tol) | (q > self._upper + tol)
        if np.any(bad):
            k, j = (int(v[0]) for v in np.nonzero(bad))
            raise ValueError(
                f"{name}: point {k} has {ARM_JOINT_NAMES[j]} = {q[k, j]:.4f} rad outside its limits "
                f"[{self._lower[j]:.4f}, {self._upper[j]:.4f}] rad")

    def _check_velocity_limits(self, qd: np.ndarray, name: str) -> None:
        """qd (N, 7) rad/s within velocity_limit_scale x the URDF's velocity limits, else a ValueError."""
        vmax = self._config.velocity_limit_scale * self._vmax + self._config.limit_tolerance
        bad = np.abs(qd) > vmax
        if np.any(bad):
            k, j = (int(v[0]) for v in np.nonzero(bad))
            raise ValueError(
                f"{name}: point {k} has {ARM_JOINT_NAMES[j]} at {qd[k, j]:.4f} rad/s, beyond its limit "
                f"{vmax[j]:.4f} rad/s")

    def _check_width(self, width: float) -> None:
        tol = self._config.limit_tolerance
        if not math.isfinite(width) or width < -tol or width > self._config.gripper_max_width_m + tol:
            raise ValueError(f"gripper width {width} m is outside [0, {self._config.gripper_max_width_m}] m")
