r"""Loading the simulated Franka Emika Panda into a pybullet client: its joint and link name mapping, limits and poses.

ROS-free: this module knows pybullet and numpy only.

Model
-----
The arm is pybullet_data's ``franka_panda/panda.urdf``, loaded with a fixed base in the caller's physics client
(every pybullet call names ``physicsClientId``; the default client is never used implicitly). Its joint names are
those of example-robot-data's Panda, the model Pinocchio loads for planning
(:func:`~sim_bridge.sim.arm_config.pinocchio_panda_urdf_path`): ``panda_joint1`` ... ``panda_joint7`` for the arm,
``panda_finger_joint1`` / ``panda_finger_joint2`` for the fingers.

The base frame ``panda_link0`` is placed at ``T_W_base`` (4x4, metres). pybullet's ``loadURDF`` places the *link
frame* of the base at the given pose (``getBasePositionAndOrientation`` reports the base's inertial frame instead,
0.05 m above it for this URDF), so no inertial correction is needed; :meth:`PandaModel.link_pose_W` reads URDF link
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
"""

from __future__ import annotations

import numpy as np
import pybullet

from sim_bridge.sim.arm_config import ARM_JOINT_NAMES, FINGER_JOINT_NAMES, PandaArmConfig
from sim_bridge.sim.geometry import matrix_to_quat_xyzw, quat_xyzw_to_matrix

__all__ = ["PandaModel", "check_finite", "validate_transform"]


def validate_transform(T: np.ndarray, name: str, atol: float = 1e-6) -> np.ndarray:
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


def check_finite(x: np.ndarray, name: str) -> None:
    """A ValueError naming ``name`` unless every value of x is finite."""
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} has non-finite values")


def _check_client(client: int, config: PandaArmConfig) -> None:
    """A ValueError unless ``client`` is connected and steps at ``1 / config.control_rate_hz``."""
    if not pybullet.isConnected(physicsClientId=client):
        raise ValueError(f"pybullet client {client} is not connected")
    step_s = pybullet.getPhysicsEngineParameters(physicsClientId=client)["fixedTimeStep"]
    if abs(step_s - config.dt_s) > config.time_step_tolerance_s:
        raise ValueError(
            f"the physics client's time step is {step_s} s but the arm controls at "
            f"{config.control_rate_hz} Hz (step {config.dt_s} s): set "
            "pybullet.setTimeStep(1 / control_rate_hz) or change PandaArmConfig.control_rate_hz")


class PandaModel:
    """The Panda's URDF loaded with a fixed base in a pybullet client: joint and link indices, limits, state and poses.

    Args:
        client_id: the pybullet physics client (``pybullet.connect``'s return value) the arm lives in.
        T_W_base: (4, 4) pose of ``panda_link0`` in the world frame W, metres.
        config: the settings; default :class:`~sim_bridge.sim.arm_config.PandaArmConfig`'s.

    Raises:
        ValueError: on a bad ``T_W_base``, a client whose time step is not ``1 / control_rate_hz``, or a URDF
            without the expected joints and TCP link.
    """

    def __init__(self, client_id: int, T_W_base: np.ndarray, config: PandaArmConfig | None = None) -> None:
        self._config = config if config is not None else PandaArmConfig()
        self._client = int(client_id)
        _check_client(self._client, self._config)
        self._T_W_base = validate_transform(T_W_base, "T_W_base")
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

    def contacts(self) -> list[tuple[str, int]]:
        """(robot link name, other body's unique id) of every contact point of the robot with another body, as of
        the last physics step's collision detection (one entry per contact point; ``panda_link0`` for the base)."""
        names = {index: name for name, index in self._link_index.items()}
        points = pybullet.getContactPoints(bodyA=self._body, physicsClientId=self._client)
        return [(names.get(p[3], "panda_link0"), int(p[2])) for p in points if p[2] != self._body]

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower (7,), upper (7,)) arm joint position limits from the loaded URDF, rad (copies)."""
        return self._lower.copy(), self._upper.copy()

    @property
    def velocity_limits(self) -> np.ndarray:
        """(7,) arm joint velocity limits from the loaded URDF, rad/s (a copy)."""
        return self._vmax.copy()

    # ------------------------------------------------------------------------------------------------ state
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

    # ------------------------------------------------------------------------------------------------ limits
    def _check_within_limits(self, q: np.ndarray, name: str) -> None:
        """q (N, 7) rad inside the URDF's position limits (with limit_tolerance), else a ValueError naming the point."""
        tol = self._config.limit_tolerance
        bad = (q < self._lower - tol) | (q > self._upper + tol)
        if np.any(bad):
            k, j = (int(v[0]) for v in np.nonzero(bad))
            raise ValueError(
                f"{name}: point {k} has {ARM_JOINT_NAMES[j]} = {q[k, j]:.4f} rad outside its limits "
                f"[{self._lower[j]:.4f}, {self._upper[j]:.4f}] rad")
