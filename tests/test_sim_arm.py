"""The simulated Panda arm (sim_bridge/sim_bridge/sim/arm.py): names and kinematics against the example-robot-data
model Pinocchio loads, trajectory tracking, input validation, the gripper. ROS-free, seeded, pybullet DIRECT.
"""

from __future__ import annotations

import ast
import math
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pinocchio as pin
import pybullet
import pytest

from sim_bridge.sim import arm as arm_mod
from sim_bridge.sim.arm import PandaArm, PandaArmConfig

ARM_PY = Path(arm_mod.__file__)

GRAVITY_M_S2 = -9.81
POS_TOL_M = 1e-3
ROT_TOL_RAD = 1e-3


def _base_pose() -> np.ndarray:
    """A base pose off the origin and yawed, so that a frame mistake cannot hide behind the identity."""
    yaw = 0.6
    T = np.eye(4)
    T[:3, :3] = [[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = [0.3, -0.2, 0.1]
    return T


def _quintic(q0: np.ndarray, q1: np.ndarray, duration_s: float,
             n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rest-to-rest quintic from q0 (7,) to q1 (7,): times (n,), positions (n, 7), velocities (n, 7)."""
    t = np.linspace(0.0, duration_s, n)
    s = t / duration_s
    pos = q0 + (q1 - q0) * (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None]
    vel = (q1 - q0) * ((30 * s**2 - 60 * s**3 + 30 * s**4) / duration_s)[:, None]
    return t, pos, vel


def _rotation_angle(R: np.ndarray) -> float:
    return float(np.linalg.norm(pin.log3(R)))


@pytest.fixture
def client() -> Iterator[int]:
    cid = pybullet.connect(pybullet.DIRECT)
    try:
        pybullet.setGravity(0.0, 0.0, GRAVITY_M_S2, physicsClientId=cid)
        yield cid
    finally:
        pybullet.disconnect(physicsClientId=cid)


@pytest.fixture
def arm(client: int) -> PandaArm:
    return PandaArm(client, _base_pose())


@pytest.fixture(scope="module")
def pin_model() -> pin.Model:
    return pin.buildModelFromUrdf(str(arm_mod.pinocchio_panda_urdf_path()))


def test_module_imports_no_ros() -> None:
    tree = ast.parse(ARM_PY.read_text())
    roots = {alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import)
             for alias in node.names}
    roots |= {node.module.split(".")[0] for node in ast.walk(tree)
              if isinstance(node, ast.ImportFrom) and node.module}
    assert roots <= {"__future__", "dataclasses", "importlib", "math", "pathlib", "site", "sys", "numpy",
                     "pybullet", "pybullet_data", "sim_bridge", "bayesgrasp_core"}, roots


def test_pinocchio_urdf_is_example_robot_data() -> None:
    path = arm_mod.pinocchio_panda_urdf_path()
    assert path.is_file()
    assert path.parts[-4:] == ("robots", "panda_description", "urdf", "panda.urdf")
    assert "example-robot-data" in path.parts


def test_joint_names_match_pinocchio(arm: PandaArm, pin_model: pin.Model) -> None:
    pin_joints = list(pin_model.names)[1:]  # [0] is "universe"
    assert arm.joint_names == pin_joints[:7] == [f"panda_joint{i}" for i in range(1, 8)]
    positions, velocities, names = arm.joint_state()
    assert names == pin_joints == arm.joint_names + ["panda_finger_joint1", "panda_finger_joint2"]
    assert positions.shape == velocities.shape == (9,)
    np.testing.assert_allclose(positions[:7], arm.config.q_ready, atol=1e-12)
    np.testing.assert_allclose(positions[7:], 0.5 * arm.config.gripper_max_width_m, atol=1e-12)


def test_forward_kinematics_match_pinocchio(arm: PandaArm, pin_model: pin.Model) -> None:
    data = pin_model.createData()
    T_W_base = _base_pose()
    lo, hi = arm.joint_limits
    lo = np.maximum(lo, pin_model.lowerPositionLimit[:7])  # the Pinocchio limits are the tighter ones
    hi = np.minimum(hi, pin_model.upperPositionLimit[:7])
    rng = np.random.default_rng(0)
    offsets = []
    for _ in range(5):
        q = rng.uniform(lo, hi)
        width = float(rng.uniform(0.0, arm.config.gripper_max_width_m))
        arm.reset(q, width)
        pin.framesForwardKinematics(pin_model, data, np.concatenate([q, [0.5 * width, 0.5 * width]]))

        def pin_pose_W(frame: str) -> np.ndarray:
            return T_W_base @ data.oMf[pin_model.getFrameId(frame)].homogeneous

        for frame in ("panda_link1", "panda_link4", "panda_link8", "panda_hand", "panda_leftfinger"):
            D = np.linalg.inv(pin_pose_W(frame)) @ arm.link_pose_W(frame)
            assert np.linalg.norm(D[:3, 3]) < POS_TOL_M, (frame, D[:3, 3])
            assert _rotation_angle(D[:3, :3]) < ROT_TOL_RAD, frame
        np.testing.assert_allclose(arm.tcp_pose_W(), arm.link_pose_W("panda_grasptarget"), atol=0.0)
        offsets.append(np.linalg.inv(pin_pose_W("panda_hand_tcp")) @ arm.tcp_pose_W())

    # pybullet's panda_grasptarget = Pinocchio's panda_hand_tcp . Trans(0, 0, 0.0016): constant, no rotation.
    expected = np.eye(4)
    expected[2, 3] = arm_mod.GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M
    assert arm_mod.GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M == pytest.approx(0.0016, abs=1e-12)
    for D in offsets:
        np.testing.assert_allclose(D, expected, atol=1e-6)
        np.testing.assert_allclose(D, offsets[0], atol=1e-6)


def test_follows_quintic_with_velocities(arm: PandaArm, pin_model: pin.Model) -> None:
    q0 = np.asarray(arm.config.q_ready)
    q1 = q0 + np.array([0.8, 0.5, -0.6, 0.7, 0.9, -0.5, 1.0])
    t, pos, vel = _quintic(q0, q1, 2.0, 21)
    start = time.perf_counter()
    report = arm.follow_trajectory(t, pos, vel)
    wall_s = time.perf_counter() - start
    print(f"2 s quintic (Hermite): max {report.max_error_rad:.2e} rad, rms {report.rms_error_rad:.2e} rad, "
          f"final {report.final_error_rad:.2e} rad, {report.steps} steps, wall {wall_s:.3f} s")
    assert report.steps == 480 and report.duration_s == pytest.approx(2.0)
    assert report.reached
    assert report.final_error_rad < 1e-3
    assert 0.0 < report.max_error_rad < 1e-3  # measured 4.2e-5
    assert report.rms_error_rad <= report.max_error_rad
    assert report.max_error_per_joint_rad.shape == (7,)
    assert wall_s < 5.0  # measured ~0.02 s on 2 cores
    np.testing.assert_allclose(arm.arm_positions(), q1, atol=1e-3)

    # The TCP ends where Pinocchio puts it for q1 (up to the documented 1.6 mm TCP offset).
    data = pin_model.createData()
    pin.framesForwardKinematics(pin_model, data, np.concatenate([q1, [0.04, 0.04]]))
    T_tcp = _base_pose() @ data.oMf[pin_model.getFrameId("panda_hand_tcp")].homogeneous
    T_tcp[:3, 3] += T_tcp[:3, 2] * arm_mod.GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M
    assert np.linalg.norm(arm.tcp_pose_W()[:3, 3] - T_tcp[:3, 3]) < POS_TOL_M


def test_follows_linear_and_starts_from_current_state(arm: PandaArm) -> None:
    q0 = np.asarray(arm.config.q_ready)
    q1 = q0 + np.array([-0.4, 0.3, 0.2, 0.4, -0.3, 0.3, -0.5])
    t, pos, _ = _quintic(q0, q1, 2.0, 41)
    report = arm.follow_trajectory(t, pos)  # linear interpolation between dense waypoints
    assert report.reached and report.max_error_rad < 2e-3  # measured 1.5e-4: velocity jumps at waypoints
    # times_s[0] > 0: the trajectory starts from the measured configuration, here a single far waypoint.
    report = arm.follow_trajectory(np.array([1.5]), q0[None, :])
    assert report.reached and report.steps == 360
    np.testing.assert_allclose(arm.arm_positions(), q0, atol=1e-3)


def test_weak_motors_do_not_reach(client: int) -> None:
    # 1 N m per joint cannot carry the arm against gravity: the report must say so, not claim success.
    arm = PandaArm(client, np.eye(4), PandaArmConfig(max_forces_nm=(1.0,) * 7))
    q0 = np.asarray(arm.config.q_ready)
    t, pos, vel = _quintic(q0, q0 + 0.3, 1.0, 11)
    report = arm.follow_trajectory(t, pos, vel)
    assert not report.reached
    assert report.final_error_rad > arm.config.reached_tolerance_rad
    assert report.max_error_rad >= report.final_error_rad


def test_bad_inputs_raise(arm: PandaArm, client: int) -> None:
    q0 = np.asarray(arm.config.q_ready)
    q1 = q0 + 0.2
    t, pos, vel = _quintic(q0, q1, 1.0, 5)
    lo, hi = arm.joint_limits
    out_of_limits = pos.copy()
    out_of_limits[2, 3] = hi[3] + 0.1
    cases = {
        "outside its limits": (t, out_of_limits, None),
        "strictly increasing": (t[[0, 2, 1, 3, 4]], pos, None),
        "start at >= 0": (t - 0.5, pos, None),
        "positions must have shape": (t, pos[:, :6], None),
        "times_s must have shape": (t[:, None], pos, None),
        "velocities must have the shape": (t, pos, vel[:-1]),
        "non-finite": (t, np.where(np.arange(7) == 2, np.nan, pos), None),
        "from the current configuration": (t, pos + 0.1, None),
        "rad/s": (t / 100.0, pos, None),  # 0.2 rad in 10 ms is far beyond the velocity limits
        "zero duration": (np.array([0.0]), q0[None, :], None),
    }
    for message, (times_s, positions, velocities) in cases.items():
        with pytest.raises(ValueError, match=message):
            arm.follow_trajectory(times_s, positions, velocities)
    # A rejected trajectory moves nothing.
    assert pybullet.getNumBodies(physicsClientId=client) == 1
    np.testing.assert_allclose(arm.arm_positions(), q0, atol=1e-12)

    with pytest.raises(ValueError, match="outside its limits"):
        arm.reset(np.where(np.arange(7) == 0, lo[0] - 0.01, q0))
    with pytest.raises(ValueError, match="shape"):
        arm.reset(q0[:6])
    with pytest.raises(ValueError, match="gripper width"):
        arm.set_gripper(0.09)
    with pytest.raises(ValueError, match="gripper width"):
        arm.set_gripper(-0.01)
    with pytest.raises(ValueError, match="non-negative integer"):
        arm.step(-1)
    with pytest.raises(ValueError, match="4x4"):
        PandaArm(client, np.eye(3))
    with pytest.raises(ValueError, match="proper rotation"):
        PandaArm(client, np.diag([1.0, 1.0, -1.0, 1.0]))


def test_time_step_must_match_control_rate(client: int) -> None:
    pybullet.setTimeStep(1.0 / 100.0, physicsClientId=client)
    with pytest.raises(ValueError, match="time step"):
        PandaArm(client, np.eye(4))


@pytest.mark.parametrize("width_m", [0.0, 0.02, 0.055, 0.08])
def test_set_gripper_reaches_width(client: int, width_m: float) -> None:
    arm = PandaArm(client, np.eye(4), PandaArmConfig())
    q_before = arm.arm_positions()
    arm.set_gripper(width_m)
    assert arm.gripper_target_m == width_m
    arm.step(120)  # 0.5 s
    assert abs(arm.gripper_width() - width_m) < 2e-3
    positions, _, _ = arm.joint_state()
    np.testing.assert_allclose(positions[7:], 0.5 * width_m, atol=1e-3)
    np.testing.assert_allclose(arm.arm_positions(), q_before, atol=1e-4)  # the arm holds still meanwhile
