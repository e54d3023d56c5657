"""Tests of bayesgrasp_core.planning: IK, collision checking, RRTConnect, Ruckig timing, the grasp motion."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("ompl")
pytest.importorskip("ruckig")

from bayesgrasp_core import planning as P  # noqa: E402

CFG = P.PlanningConfig()
READY = np.array(P.PANDA_READY_Q)


def _pose_errors(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """(position error m, rotation angle rad) between two (4, 4) poses."""
    dp = float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]))
    c = (np.trace(T_a[:3, :3].T @ T_b[:3, :3]) - 1.0) / 2.0
    return dp, float(np.arccos(np.clip(c, -1.0, 1.0)))


def _wall_cloud(y: float = 0.0, height: float = 0.25, step: float = 0.01) -> np.ndarray:
    """(N, 3) points of a vertical wall y_W = y, x_W in [0.3, 0.7], z_W in [0, height]."""
    xs = np.arange(0.3, 0.7 + 1e-9, step)
    zs = np.arange(0.0, height + 1e-9, step)
    X, Z = np.meshgrid(xs, zs)
    return np.c_[X.ravel(), np.full(X.size, y), Z.ravel()]


@pytest.fixture(scope="module")
def wall_problem():
    """Start/goal either side of a wall: the straight line is blocked."""
    cloud = _wall_cloud()
    checker = P.StateValidityChecker(CFG, cloud)
    q_a = P.solve_ik(P.top_down_grasp_pose([0.5, -0.2, 0.12], 0.0), READY, CFG, checker.is_valid)
    q_b = P.solve_ik(P.top_down_grasp_pose([0.5, 0.2, 0.12], 0.0), q_a.q, CFG, checker.is_valid)
    assert q_a.success and q_b.success
    return cloud, checker, q_a.q, q_b.q


def test_tcp_offset_and_ready_pose():
    T = P.forward_kinematics(READY, CFG)
    # the ready pose points the hand straight down
    assert np.allclose(T[:3, 2], [0.0, 0.0, -1.0], atol=1e-6)
    assert P.GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M == pytest.approx(0.0016)
    cfg0 = P.PlanningConfig(tcp_offset_z_m=0.0)
    T0 = P.forward_kinematics(READY, cfg0)
    assert np.allclose(T[:3, 3] - T0[:3, 3], T0[:3, 2] * 0.0016, atol=1e-9)


def test_ik_reaches_top_down_poses_over_workspace():
    rng = np.random.default_rng(0)
    kin = P.load_panda()
    lo, hi = kin.limits(CFG.joint_limit_margin_rad)
    for _ in range(12):
        p = [rng.uniform(0.4, 0.6), rng.uniform(-0.1, 0.1), rng.uniform(0.02, 0.2)]
        T = P.top_down_grasp_pose(p, rng.uniform(-np.pi, np.pi))
        r = P.solve_ik(T, READY, CFG)
        assert r.success, r.reason
        dp, dr = _pose_errors(P.forward_kinematics(r.q, CFG), T)
        assert dp <= CFG.ik_position_tol_m + 1e-9 and dr <= CFG.ik_rotation_tol_rad + 1e-9
        assert r.position_error_m == pytest.approx(dp, abs=1e-6)
        assert np.all(r.q >= lo - 1e-12) and np.all(r.q <= hi + 1e-12)


def test_ik_prefers_solution_near_seed():
    T = P.top_down_grasp_pose([0.5, 0.0, 0.1], 0.2)
    r1 = P.solve_ik(T, READY, CFG)
    r2 = P.solve_ik(T, r1.q, CFG)
    assert r2.success and np.linalg.norm(r2.q - r1.q) < 1e-2


def test_ik_unreachable_fails_with_reason():
    r = P.solve_ik(P.top_down_grasp_pose([2.0, 0.0, 0.1], 0.0), READY, CFG)
    assert not r.success
    assert "IK" in r.reason and "cm" in r.reason
    assert r.position_error_m > 0.5


def test_table_collision():
    checker = P.StateValidityChecker(CFG)
    assert checker.is_valid(READY)
    q_above = P.solve_ik(P.top_down_grasp_pose([0.5, 0.0, 0.1], 0.0), READY, CFG)
    q_in = P.solve_ik(P.top_down_grasp_pose([0.5, 0.0, -0.05], 0.0), READY, CFG)
    assert q_above.success and q_in.success
    assert checker.is_valid(q_above.q)
    assert not checker.is_valid(q_in.q)
    assert any("table" in pair for pair in checker.collisions(q_in.q))
    # out of limits is invalid
    q_bad = READY.copy()
    q_bad[3] = 0.0
    assert not checker.is_valid(q_bad)


def test_cloud_collision_and_ignore_ball():
    T = P.top_down_grasp_pose([0.5, 0.0, 0.1], 0.0)
    q = P.solve_ik(T, READY, CFG).q
    # a small blob 6 cm above the TCP (inside the hand's palm): a collision, unless ignored around the grasp
    blob = np.random.default_rng(1).normal([0.5, 0.0, 0.16], 0.005, (200, 3))
    assert not P.StateValidityChecker(CFG, blob).is_valid(q)
    assert P.StateValidityChecker(CFG, blob, ignore_center_W=T[:3, 3]).is_valid(q)


def test_straight_line_when_free():
    checker = P.StateValidityChecker(CFG)
    q_goal = P.solve_ik(P.top_down_grasp_pose([0.5, 0.1, 0.15], 0.0), READY, CFG).q
    path = P.plan_path(READY, q_goal, None, CFG, checker=checker)
    assert path is not None and len(path) == 2


def test_planner_avoids_wall(wall_problem):
    cloud, checker, q_a, q_b = wall_problem
    assert not checker.motion_valid(q_a, q_b)
    path = P.plan_path(q_a, q_b, cloud, CFG)
    assert path is not None and len(path) >= 3
    assert np.allclose(path[0], q_a) and np.allclose(path[-1], q_b)
    # every state along the path, densely interpolated, is valid
    assert checker.path_valid(path, CFG.validity_resolution_rad / 2)
    # the hand went over the wall
    z_max = max(P.forward_kinematics(q, CFG)[2, 3]
                for a, b in zip(path[:-1], path[1:]) for q in P.interpolate_segment(a, b, 0.05))
    assert z_max > 0.25


def test_planner_reports_blocked_goal(wall_problem):
    cloud, _, q_a, _ = wall_problem
    # a goal inside the wall is invalid
    q_in = P.solve_ik(P.top_down_grasp_pose([0.5, 0.0, 0.1], 0.0), q_a, CFG).q
    assert P.plan_path(q_a, q_in, cloud, CFG) is None


def test_time_parametrization_limits(wall_problem):
    _, _, q_a, q_b = wall_problem
    wps = np.stack([q_a, 0.5 * (q_a + q_b) + 0.3, q_b])
    times, q, dq = P.time_parametrize(wps, CFG)
    assert times[0] == 0.0 and np.all(np.diff(times) > 0)
    assert np.allclose(q[0], wps[0]) and np.allclose(q[-1], wps[-1]) and np.allclose(dq[[0, -1]], 0.0)
    v_max = CFG.dynamics_scale * np.asarray(CFG.max_velocity)
    a_max = CFG.dynamics_scale * np.asarray(CFG.max_acceleration)
    dt = np.diff(times)[:, None]
    tol = 1e-6
    assert np.all(np.abs(dq) <= v_max * (1 + tol) + tol)
    assert np.all(np.abs(np.diff(q, axis=0) / dt) <= v_max * (1 + tol) + tol)  # mean-value theorem
    assert np.all(np.abs(np.diff(dq, axis=0) / dt) <= a_max * (1 + tol) + tol)
    # rest at the middle waypoint: the segments are rest-to-rest and straight lines
    k = int(np.argmin(np.linalg.norm(q - wps[1], axis=1)))
    assert np.linalg.norm(q[k] - wps[1]) < 1e-3
    seg = q[:k]  # samples strictly before the one nearest the middle waypoint: all on the first segment
    d = wps[1] - wps[0]
    off_line = seg - wps[0] - np.outer((seg - wps[0]) @ d / (d @ d), d)
    assert np.abs(off_line).max() < 1e-6


@pytest.mark.parametrize("yaw", [np.pi / 2, np.pi])
def test_plan_grasp_motion_end_to_end(yaw):
    rng = np.random.default_rng(2)
    # clutter next to the target, and the target object itself (in the cloud)
    obj = np.c_[rng.uniform(0.48, 0.52, 300), rng.uniform(-0.02, 0.02, 300), rng.uniform(0.0, 0.1, 300)]
    other = np.c_[rng.uniform(0.55, 0.65, 300), rng.uniform(0.08, 0.15, 300), rng.uniform(0.0, 0.06, 300)]
    cloud = np.vstack([obj, other])
    T = P.top_down_grasp_pose([0.5, 0.0, 0.08], yaw)
    m = P.plan_grasp_motion(READY, T, cloud, CFG)
    assert m.success, m.reason
    for traj in (m.to_pregrasp, m.approach, m.lift):
        assert traj.q.shape == traj.dq.shape and traj.q.shape[1] == 7 and len(traj.times) == len(traj.q)
    assert np.allclose(m.to_pregrasp.q[0], READY)
    assert np.allclose(m.to_pregrasp.q[-1], m.approach.q[0]) and np.allclose(m.approach.q[-1], m.lift.q[0])
    # the final lift state reaches the lift pose
    T_lift = T.copy()
    T_lift[2, 3] += CFG.lift_m
    dp, dr = _pose_errors(P.forward_kinematics(m.lift.q[-1], CFG), T_lift)
    assert dp <= CFG.ik_position_tol_m + 1e-9 and dr <= CFG.ik_rotation_tol_rad + 1e-9
    ik_lift = P.solve_ik(T_lift, m.q_grasp, CFG)
    assert np.allclose(m.lift.q[-1], ik_lift.q, atol=1e-3)
    # the grasp pose is reached at the end of the approach
    dp, _ = _pose_errors(P.forward_kinematics(m.approach.q[-1], CFG), T)
    assert dp <= CFG.ik_position_tol_m + 1e-9
    assert {"ik_pregrasp", "ik_grasp", "ik_lift", "plan_pregrasp", "time_parametrize", "total"} <= set(m.timings_s)


def test_plan_grasp_motion_unreachable_reason():
    m = P.plan_grasp_motion(READY, P.top_down_grasp_pose([2.0, 0.0, 0.08], 0.0), None, CFG)
    assert not m.success
    assert m.reason.startswith("IK failed for the pre-grasp")
