"""Arm trajectories executed a slice at a time, so that sim_node keeps rendering, publishing and serving while one
runs (as a ros2_control JointTrajectoryController does), and a new trajectory preempts the running one.

Each call of :meth:`TrajectoryRunner.step` (sim_node's timer) simulates the next ``chunk_s`` of the active trajectory
with the simulator's own tracking (:meth:`SimCell.execute_arm` on the slice, which arms the cell's contact stop and,
after the last slice, settles the grasp bookkeeping; a contact stop ends the trajectory with its reason). A slice starts at the reference of the whole
trajectory at its start time (cubic Hermite with velocities, linear without, the same interpolation the arm uses),
so the reference is continuous across slices. A trajectory longer than ``max_duration_s`` or with more than
``max_points`` points is refused with the limit named. :mod:`sim_bridge.controllers` serves the FollowJointTrajectory
action over this runner (``generation`` tells a goal that its trajectory was replaced or cancelled; ``desired`` and
``last_report`` give its feedback and tolerance checks).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["TrajectoryLimits", "TrajectoryRunner"]

_TIME_EPS_S = 1e-6
_LAG_FRACTION = 0.5
"""A slice starts from the measured configuration when the arm lags its reference by more than this fraction of the
arm's start tolerance (a blocked arm), instead of being refused for starting away from it."""


@dataclass(frozen=True)
class TrajectoryLimits:
    max_duration_s: float = 300.0
    """Longest trajectory accepted (sim_node ``max_trajectory_duration_s``)."""
    max_points: int = 10_000
    """Most points accepted (``max_trajectory_points``)."""
    chunk_s: float = 0.2
    """Simulated seconds per step (``trajectory_chunk_s``): ~5 ms of CPU here, so other callbacks wait no longer."""


def _sample(times: np.ndarray, pos: np.ndarray, vel: np.ndarray | None, t: float) -> tuple[np.ndarray, np.ndarray | None]:
    """The reference (q, qd or None) at time t."""
    i = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2))
    h = times[i + 1] - times[i]
    s = min(max((t - times[i]) / h, 0.0), 1.0)
    p0, p1 = pos[i], pos[i + 1]
    if vel is None:
        return p0 + s * (p1 - p0), None
    v0, v1 = vel[i], vel[i + 1]
    s2, s3 = s * s, s * s * s
    q = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * v0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * h * v1
    qd = ((6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * h * v0 + (-6 * s2 + 6 * s) * p1 + (3 * s2 - 2 * s) * h * v1) / h
    return q, qd


class TrajectoryRunner:
    """The active arm trajectory of a SimCell (see the module docstring)."""

    def __init__(self, cell: object, limits: TrajectoryLimits, log: Callable[[str], None]) -> None:
        self.cell = cell
        self.limits = limits
        self.log = log
        self._traj: tuple[np.ndarray, np.ndarray, np.ndarray | None] | None = None
        self._t = 0.0
        self._max_error = 0.0
        self.generation = 0
        """Counts starts and cancels: an action goal whose trajectory was replaced sees it change."""
        self.last_report: object | None = None
        """The TrackingReport of the last simulated slice (per-joint errors for path tolerances)."""

    @property
    def active(self) -> bool:
        return self._traj is not None

    def check_size(self, n_points: int) -> None:
        """Raises ValueError when a trajectory of n_points is beyond max_points (checked before converting it)."""
        if n_points > self.limits.max_points:
            raise ValueError(f"{n_points} points, beyond max_trajectory_points = {self.limits.max_points}")

    def start(self, times: np.ndarray, positions: np.ndarray, velocities: np.ndarray | None) -> None:
        """Validate and make it the active trajectory (preempting the running one). Raises ValueError."""
        self.validate(times, positions, velocities)
        times = np.asarray(times, dtype=float)
        if times[0] > 0.0:  # from the measured configuration at rest, as the arm does
            times = np.concatenate([[0.0], times])
            positions = np.vstack([self.cell.arm.arm_positions(), positions])
            if velocities is not None:
                velocities = np.vstack([np.zeros(positions.shape[1]), velocities])
        if self._traj is not None:
            self.log(f"arm trajectory preempted at {self._t:.2f} s of {self._traj[0][-1]:.2f} s")
        self.cell.begin_arm_motion()
        self._traj, self._t, self._max_error = (times, positions, velocities), 0.0, 0.0
        self.generation += 1
        self.last_report = None

    def validate(self, times: np.ndarray, positions: np.ndarray, velocities: np.ndarray | None) -> None:
        """Raises ValueError with the reason when the trajectory cannot be started (nothing changes)."""
        times = np.asarray(times, dtype=float)
        self.check_size(len(times))
        if not np.isfinite(times).all() or times[0] < 0.0 or np.any(np.diff(times) <= 0.0) or times[-1] <= 0.0:
            raise ValueError("times_from_start must be finite, >= 0, strictly increasing and end after 0")
        if times[-1] > self.limits.max_duration_s:
            raise ValueError(f"duration {times[-1]:.1f} s is beyond max_trajectory_duration_s = "
                             f"{self.limits.max_duration_s} s")
        if not np.isfinite(positions).all() or (velocities is not None and not np.isfinite(velocities).all()):
            raise ValueError("positions and velocities must be finite")
        lower, upper = self.cell.arm.joint_limits
        if np.any(positions < lower) or np.any(positions > upper):
            bad = np.argwhere((positions < lower) | (positions > upper))[0]
            raise ValueError(f"waypoint {bad[0]} is outside the joint limits (joint {bad[1] + 1}: "
                             f"{positions[bad[0], bad[1]]:.4f} rad not in [{lower[bad[1]]:.4f}, {upper[bad[1]]:.4f}])")

    def cancel(self, reason: str) -> None:
        """Stop where the arm is (the simulator is not stepped between slices, so the arm holds its position)."""
        if self._traj is not None:
            self.log(f"arm trajectory cancelled at {self._t:.2f} s: {reason}")
            self.generation += 1
        self._traj = None

    def desired(self) -> tuple[float, np.ndarray, np.ndarray | None] | None:
        """(time from start s, q_ref (J,) rad, qd_ref (J,) rad/s or None) of the active trajectory now, or None."""
        if self._traj is None:
            return None
        times, pos, vel = self._traj
        q, qd = _sample(times, pos, vel, self._t)
        return self._t, q, qd

    @property
    def duration_s(self) -> float:
        """Duration of the active trajectory (0 when none)."""
        return float(self._traj[0][-1]) if self._traj is not None else 0.0

    def step(self) -> object | None:
        """Simulate the next slice; the final TrackingReport when the trajectory ends, else None."""
        if self._traj is None:
            return None
        times, pos, vel = self._traj
        t0, t1 = self._t, self._t + self.limits.chunk_s
        if t1 >= times[-1] - _TIME_EPS_S:  # the last slice (no sliver left by round-off)
            t1 = float(times[-1])
        inner = (times > t0) & (times < t1)
        q0, v0 = _sample(times, pos, vel, t0)
        q1, v1 = _sample(times, pos, vel, t1)
        sub_t = np.concatenate([[0.0], times[inner] - t0, [t1 - t0]])
        sub_q = np.vstack([q0, pos[inner], q1])
        sub_v = None if vel is None else np.vstack([v0, vel[inner], v1])
        arm = self.cell.arm
        if t0 > 0.0 and np.abs(q0 - arm.arm_positions()).max() > _LAG_FRACTION * arm.config.start_tolerance_rad:
            sub_t = sub_t + arm.config.dt_s  # the arm lags the reference (blocked?): start from where it is
        last = t1 >= times[-1]
        try:
            report = self.cell.execute_arm(sub_t, sub_q, sub_v, final=last)
        except ValueError as err:
            self.cancel(str(err))
            raise
        self._t = t1
        self._max_error = max(self._max_error, report.max_error_rad)
        self.last_report = report
        if last:
            self._traj = None
            return report
        return None

    @property
    def max_error_rad(self) -> float:
        return self._max_error
