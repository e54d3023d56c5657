"""The simulated Franka Emika Panda arm (7 revolute joints + a two-finger gripper) in a pybullet physics client.

ROS-free: this module knows pybullet and numpy only. The cell's ROS node wraps it.

:class:`PandaArm` is put together from three parts, each with its own module and explanation:

* :mod:`sim_bridge.sim.arm_model`: loading the URDF, the joint and link name mapping, limits, measured state and link
  poses, and how pybullet's URDF differs from the example-robot-data model Pinocchio plans with (TCP, limits,
  dynamics);
* :mod:`sim_bridge.sim.arm_trajectory`: the control law, trajectory interpolation and following, and
  :class:`TrackingReport`;
* :mod:`sim_bridge.sim.arm_gripper`: the two-finger gripper.

Its names, constants and settings (:class:`PandaArmConfig`) are in :mod:`sim_bridge.sim.arm_config`. Every name is
importable from here as before.
"""

from __future__ import annotations

import numpy as np
import pybullet

from sim_bridge.sim.arm_config import (
    ARM_JOINT_NAMES,
    FINGER_JOINT_NAMES,
    GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M,
    NUM_ARM_JOINTS,
    PandaArmConfig,
    pinocchio_panda_urdf_path,
)
from sim_bridge.sim.arm_gripper import PandaGripper
from sim_bridge.sim.arm_model import check_finite
from sim_bridge.sim.arm_trajectory import ContactStop, TrackingReport, TrajectoryFollower

__all__ = [
    "ContactStop",
    "ARM_JOINT_NAMES",
    "FINGER_JOINT_NAMES",
    "GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M",
    "PandaArm",
    "PandaArmConfig",
    "TrackingReport",
    "pinocchio_panda_urdf_path",
]


class PandaArm(TrajectoryFollower, PandaGripper):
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
        super().__init__(client_id, T_W_base, config)
        q_ready = np.asarray(self._config.q_ready, dtype=float)
        self._check_within_limits(q_ready[None, :], "PandaArmConfig.q_ready")
        self._gripper_target_m = self._config.gripper_max_width_m
        self.reset(q_ready, self._config.gripper_max_width_m)

    def reset(self, q: np.ndarray | None = None, gripper_width: float | None = None) -> None:
        """Teleport the arm to ``q`` and the gripper to ``gripper_width`` at zero velocity; motors hold there.

        Args:
            q: (7,) arm joint positions, rad; default ``config.q_ready``.
            gripper_width: total finger opening, metres, in [0, gripper_max_width_m]; default fully open.

        Raises:
            ValueError: on a wrong shape, a non-finite value, a joint outside its limits or a bad width.
        """
        q = np.asarray(self._config.q_ready if q is None else q, dtype=float)
        if q.shape != (NUM_ARM_JOINTS,):
            raise ValueError(f"q must have shape ({NUM_ARM_JOINTS},), got {q.shape}")
        check_finite(q, "q")
        self._check_within_limits(q[None, :], "q")
        width = self._config.gripper_max_width_m if gripper_width is None else float(gripper_width)
        self._check_width(width)
        for j, qj in zip(self._arm_idx, q):
            pybullet.resetJointState(self._body, j, float(qj), 0.0, physicsClientId=self._client)
        for j in self._finger_idx:
            pybullet.resetJointState(self._body, j, 0.5 * width, 0.0, physicsClientId=self._client)
        self._command_arm(q, np.zeros(NUM_ARM_JOINTS))
        self.set_gripper(width)
