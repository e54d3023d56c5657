"""Names, constants and settings of the simulated Franka Emika Panda, :class:`~sim_bridge.sim.arm.PandaArm`.

The joint names are example-robot-data's (the model Pinocchio loads for planning, :func:`pinocchio_panda_urdf_path`);
:data:`GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M` is the offset between the two URDFs' TCPs (see
:mod:`sim_bridge.sim.arm_model`). :class:`PandaArmConfig` holds every setting of the arm, its controller and its
gripper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import pybullet_data

from bayesgrasp_core.planning import panda_urdf_path

__all__ = [
    "ARM_JOINT_NAMES",
    "FINGER_JOINT_NAMES",
    "GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M",
    "NUM_ARM_JOINTS",
    "PandaArmConfig",
    "pinocchio_panda_urdf_path",
]

ARM_JOINT_NAMES: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
"""The 7 arm joints, base to flange: the example-robot-data / Pinocchio names."""

FINGER_JOINT_NAMES: tuple[str, ...] = ("panda_finger_joint1", "panda_finger_joint2")
"""The two prismatic finger joints; each opens by half the gripper width (metres)."""

GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M: float = 0.105 - 0.1034
"""pybullet ``panda_grasptarget`` minus example-robot-data ``panda_hand_tcp``, along ``panda_hand`` z (metres)."""

NUM_ARM_JOINTS = len(ARM_JOINT_NAMES)
"""The number of arm joints (7)."""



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
        position_gains: pybullet ``positionGain`` per arm joint (7,); default 0.3 (see
            :mod:`sim_bridge.sim.arm_trajectory` for the control law: the fraction of the position error corrected
            per step).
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
    position_gains: tuple[float, ...] = (0.3,) * NUM_ARM_JOINTS
    velocity_gains: tuple[float, ...] = (1.0,) * NUM_ARM_JOINTS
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
            if len(value) != NUM_ARM_JOINTS:
                raise ValueError(f"PandaArmConfig.{name} needs {NUM_ARM_JOINTS} values, got {len(value)}")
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

