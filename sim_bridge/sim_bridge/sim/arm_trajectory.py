r"""Trajectory following of the simulated Panda: joint position control at the control rate and the tracking report.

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

:meth:`~sim_bridge.sim.arm.PandaArm.follow_trajectory` samples a joint trajectory (``times_s`` (T,), ``positions``
(T, 7), optional ``velocities`` (T, 7)) at ``t_k = k dt`` (the last sample is exactly ``times_s[-1]``):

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

An optional ``stop_check`` is called after every trajectory step; a reason it returns stops the arm at once (its
measured position held) and raises :class:`ContactStop`: the simulated Panda's contact reflex that
:class:`~sim_bridge.sim.cell.SimCell` arms for the approach (``CellConfig.abort_on_contact``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pybullet

from sim_bridge.sim.arm_config import ARM_JOINT_NAMES, NUM_ARM_JOINTS
from sim_bridge.sim.arm_model import PandaModel, check_finite

__all__ = ["ContactStop", "TrackingReport", "TrajectoryFollower", "interpolate", "parse_waypoints"]

_STEP_ROUNDING = 1e-9  # a duration within this many steps of a whole number of steps is that number


class ContactStop(ValueError):
    """A trajectory stopped before its end because its ``stop_check`` named a reason (a contact stop): the arm
    holds where it stopped. A ``ValueError`` so that every caller that aborts a goal on a bad trajectory aborts it on
    this too; unlike a bad input, the simulation has moved."""


@dataclass(frozen=True)
class TrackingReport:
    """How well :meth:`~sim_bridge.sim.arm.PandaArm.follow_trajectory` tracked its reference.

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


def interpolate(times: np.ndarray, pos: np.ndarray, vel: np.ndarray | None,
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


def parse_waypoints(times_s: np.ndarray, positions: np.ndarray,
                    velocities: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Waypoints (times (T,), positions (T, 7), velocities (T, 7) | None) as float arrays, checked for shapes,
    finiteness and times (a ValueError otherwise); limits are checked by the caller."""
    times = np.asarray(times_s, dtype=float)
    pos = np.asarray(positions, dtype=float)
    if times.ndim != 1 or times.shape[0] < 1:
        raise ValueError(f"times_s must have shape (T,) with T >= 1, got {times.shape}")
    n_points = times.shape[0]
    if pos.shape != (n_points, NUM_ARM_JOINTS):
        raise ValueError(f"positions must have shape (T, {NUM_ARM_JOINTS}) = ({n_points}, "
                         f"{NUM_ARM_JOINTS}), got {pos.shape}")
    vel: np.ndarray | None = None
    if velocities is not None:
        vel = np.asarray(velocities, dtype=float)
        if vel.shape != pos.shape:
            raise ValueError(f"velocities must have the shape of positions {pos.shape}, got {vel.shape}")
        check_finite(vel, "velocities")
    check_finite(times, "times_s")
    check_finite(pos, "positions")
    if times[0] < 0.0:
        raise ValueError(f"times_s must start at >= 0 s, got times_s[0] = {times[0]}")
    if n_points > 1 and np.any(np.diff(times) <= 0.0):
        k = int(np.argmax(np.diff(times) <= 0.0))
        raise ValueError(f"times_s must be strictly increasing: times_s[{k}] = {times[k]} >= "
                         f"times_s[{k + 1}] = {times[k + 1]}")
    if times[-1] <= 0.0:
        raise ValueError("the trajectory has zero duration (times_s[-1] == 0)")
    return times, pos, vel


class TrajectoryFollower(PandaModel):
    """Arm motion of :class:`~sim_bridge.sim.arm.PandaArm`: stepping, joint targets and trajectory tracking."""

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
                          velocities: np.ndarray | None = None,
                          stop_check: Callable[[], str | None] | None = None) -> TrackingReport:
        """Track a joint trajectory at the control rate and report the tracking error (see the module docstring).

        Args:
            times_s: (T,) strictly increasing waypoint times, seconds from now, ``times_s[0] >= 0``,
                ``times_s[-1] > 0``.
            positions: (T, 7) arm joint positions at the waypoints, rad.
            velocities: optional (T, 7) arm joint velocities at the waypoints, rad/s: cubic Hermite
                interpolation when given, linear otherwise.
            stop_check: optional, called after every physics step of the trajectory (not of the settling); a
                returned reason stops the arm where it is (held at its measured position) and raises
                :class:`ContactStop` with that reason.

        Returns:
            The :class:`TrackingReport`.

        Raises:
            ValueError: on wrong shapes, non-finite values, non-monotonic or negative times, a first waypoint at
                t = 0 away from the current configuration, or a reference outside the position or velocity limits.
            ContactStop: when ``stop_check`` stopped the motion.
        """
        cfg = self._config
        times, pos, vel = parse_waypoints(times_s, positions, velocities)
        self._check_within_limits(pos, "positions")
        if vel is not None:
            self._check_velocity_limits(vel, "velocities")

        q_now = self.arm_positions()
        if times[0] > 0.0:  # start from the measured configuration at rest, like a joint_trajectory_controller
            times = np.concatenate([[0.0], times])
            pos = np.vstack([q_now, pos])
            if vel is not None:
                vel = np.vstack([np.zeros(NUM_ARM_JOINTS), vel])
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
        q_ref, qd_ref = interpolate(times, pos, vel, t_samples)
        self._check_within_limits(q_ref, "the interpolated trajectory")
        self._check_velocity_limits(qd_ref, "the interpolated trajectory's velocity")

        errors = np.empty((n_steps, NUM_ARM_JOINTS))
        for k in range(n_steps):  # the step [t_k, t_k+1] is commanded with the reference at t_k
            self._command_arm(q_ref[k], qd_ref[k])
            pybullet.stepSimulation(physicsClientId=self._client)
            errors[k] = self.arm_positions() - q_ref[k + 1]
            reason = stop_check() if stop_check is not None else None
            if reason is not None:
                self._command_arm(self.arm_positions(), np.zeros(NUM_ARM_JOINTS))
                raise ContactStop(f"{reason} at {(k + 1) * dt:.3f} s")
        q_final = pos[-1]
        end_error = float(np.max(np.abs(self.arm_positions() - q_final)))
        settle_steps = int(round(cfg.settle_time_s / dt))
        self._command_arm(q_final, np.zeros(NUM_ARM_JOINTS))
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

    def _check_velocity_limits(self, qd: np.ndarray, name: str) -> None:
        """qd (N, 7) rad/s within velocity_limit_scale x the URDF's velocity limits, else a ValueError."""
        vmax = self._config.velocity_limit_scale * self._vmax + self._config.limit_tolerance
        bad = np.abs(qd) > vmax
        if np.any(bad):
            k, j = (int(v[0]) for v in np.nonzero(bad))
            raise ValueError(
                f"{name}: point {k} has {ARM_JOINT_NAMES[j]} at {qd[k, j]:.4f} rad/s, beyond its limit "
                f"{vmax[j]:.4f} rad/s")
