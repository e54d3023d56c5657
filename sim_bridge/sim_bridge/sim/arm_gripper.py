"""The Panda's two-finger gripper in pybullet: width commands and the measured opening.

The gripper width is the total finger opening (metres, in ``[0, gripper_max_width_m]``). pybullet ignores the URDF
``<mimic>`` tag of ``panda_finger_joint2``: both fingers are driven, each to half the commanded width, as position
targets with force bound ``finger_force_n`` (:class:`~sim_bridge.sim.arm_config.PandaArmConfig`).
"""

from __future__ import annotations

import math

import pybullet

from sim_bridge.sim.arm_model import PandaModel

__all__ = ["PandaGripper"]


class PandaGripper(PandaModel):
    """The gripper part of :class:`~sim_bridge.sim.arm.PandaArm` (which sets the first target on construction)."""

    _gripper_target_m: float

    @property
    def gripper_target_m(self) -> float:
        """The last commanded total finger opening, metres."""
        return self._gripper_target_m

    def gripper_width(self) -> float:
        """The measured total finger opening (sum of the two finger joints), metres."""
        states = pybullet.getJointStates(self._body, self._finger_idx, physicsClientId=self._client)
        return float(sum(s[0] for s in states))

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

    def _check_width(self, width: float) -> None:
        tol = self._config.limit_tolerance
        if not math.isfinite(width) or width < -tol or width > self._config.gripper_max_width_m + tol:
            raise ValueError(f"gripper width {width} m is outside [0, {self._config.gripper_max_width_m}] m")
