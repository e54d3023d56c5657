"""Time parametrization: :class:`Trajectory` and :func:`time_parametrize` (Ruckig, rest to rest, segment by segment).

Each straight segment between consecutive waypoints gets a jerk-limited, time-optimal 1-D Ruckig profile for its
path parameter, so the motion stays on the collision-checked line while every joint respects its (scaled) limits;
the concatenation is sampled at :attr:`PlanningConfig.sample_period_s`. Why segment by segment and how the limits
are mapped: the package docstring, section "Time parametrization".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import _NDOF, DEFAULT_CONFIG, PlanningConfig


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
