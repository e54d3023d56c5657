"""One camera description everywhere (bayesgrasp_core.camera_config): the loader and its errors, the defaults equal
today's camera in every command, and a non-default camera through the harness and the whole cell over ROS."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bayesgrasp_core.camera_config import (
    CameraConfig,
    CameraConfigError,
    camera_config_from_dict,
    depth_as_encoded,
    load_camera_file,
)

ROOT = Path(__file__).resolve().parents[1]
CAMERAS = ROOT / "sim_bridge" / "config" / "camera"
DEFAULT_FILE, EXAMPLE_FILE = CAMERAS / "default.yaml", CAMERAS / "example_16uc1_512x384.yaml"


def test_the_shipped_default_file_is_the_default_camera() -> None:
    assert load_camera_file(DEFAULT_FILE) == CameraConfig()
    assert camera_config_from_dict(None) == CameraConfig() == camera_config_from_dict({})


def test_the_example_file_and_the_round_trip_of_the_yaml_form() -> None:
    camera = load_camera_file(EXAMPLE_FILE)
    assert (camera.width, camera.height, camera.depth_encoding) == (512, 384, "16UC1")
    assert camera.K.tolist() == [[432.0, 0.0, 256.0], [0.0, 432.0, 192.0], [0.0, 0.0, 1.0]]
    assert (camera.near_m, camera.far_m, camera.noise.sigma_m, camera.noise.gamma_shape) == (0.2, 1.5, 0.003, 2000.0)
    assert camera.pose_W is not None and np.linalg.norm(camera.pose_W[3:]) == pytest.approx(1.0)
    assert camera_config_from_dict(camera.to_dict()) == camera
    assert camera_config_from_dict(CameraConfig().to_dict()) == CameraConfig()


def test_field_of_view_instead_of_k() -> None:
    camera = camera_config_from_dict({"width": 848, "height": 480, "fov_x_deg": 87.0})
    assert camera.fx == camera.fy == pytest.approx(424.0 / math.tan(math.radians(43.5)))
    assert (camera.cx, camera.cy) == (424.0, 240.0)


BAD = [
    ("widht: 640\n", "unknown key(s) ['widht']"),
    ("width: 640.5\nfov_x_deg: 60\n", "width: must be a positive integer"),
    ("width: 0\nfov_x_deg: 60\n", "width: must be a positive integer"),
    ("width: 320\nheight: 240\n", "width/height given without K or fov_x_deg"),
    ("K: [1, 2, 3]\n", "K: must be 3x3 numbers"),
    ("K: [[540, 1, 320], [0, 540, 240], [0, 0, 1]]\n", "zero skew"),
    ("K: [[540, 0, 320], [0, 540, 240], [0, 0, 1]]\nfov_x_deg: 60\n", "give K or fov_x_deg, not both"),
    ("K: [[540, 0, 900], [0, 540, 240], [0, 0, 1]]\n", "principal point (900.0, 240.0) lies outside"),
    ("K: [[-540, 0, 320], [0, 540, 240], [0, 0, 1]]\n", "focal lengths must be > 0"),
    ("fov_x_deg: 190\n", "fov_x_deg: must lie in (0, 180)"),
    ("depth_encoding: 8UC1\n", "depth_encoding: must be one of ('32FC1', '16UC1')"),
    ("near_m: 0\n", "near_m: must be > 0"),
    ("near_m: 0.5\nfar_m: 0.4\n", "far_m: must be greater than near_m"),
    ("far_m: fast\n", "far_m: must be a number"),
    ("noise: {enabled: yes please}\n", "noise.enabled: must be true or false"),
    ("noise: {sigma_m: -0.01}\n", "noise.sigma_m: must be >= 0"),
    ("noise: {gamma_shape: 0}\n", "noise.gamma_shape: must be > 0"),
    ("noise: {level: 3}\n", "noise: unknown key(s) ['level']"),
    ("pose: {pose_W: [0, 0, 1, 0, 0, 0]}\n", "pose.pose_W: needs 7 finite numbers"),
    ("pose: {pose_W: [0, 0, 1, 0, 0, 0, 2]}\n", "the quaternion must be unit (norm 2.0000)"),
    ("pose: {pose_W: [0, 0, .nan, 0, 0, 0, 1]}\n", "pose.pose_W: needs 7 finite numbers"),
    ("pose: {pose_W: [0, 0, 1, 0, 0, 0, 1], on_sphere: {radius_m: 1}}\n", "exactly one of on_sphere or pose_W"),
    ("pose: {on_sphere: {radius_m: -1}}\n", "pose.on_sphere.radius_m: must be > 0"),
    ("pose: {on_sphere: {polar_rad: 4}}\n", "pose.on_sphere.polar_rad: must lie in [0, pi]"),
    ("pose: {on_sphere: {elevation: 1}}\n", "pose.on_sphere: unknown key(s) ['elevation']"),
    ("- 640\n- 480\n", "must be a mapping"),
    ("width: [640\n", "not valid YAML"),
]


@pytest.mark.parametrize(("text", "reason"), BAD, ids=[b[1][:40] for b in BAD])
def test_a_bad_file_is_refused_naming_the_file_key_and_reason(tmp_path: Path, text: str, reason: str) -> None:
    path = tmp_path / "camera.yaml"
    path.write_text(text)
    with pytest.raises(CameraConfigError) as err:
        load_camera_file(path)
    assert str(err.value).startswith(f"{path}: ") and reason in str(err.value), str(err.value)


def test_a_missing_file_is_refused_with_the_reason(tmp_path: Path) -> None:
    with pytest.raises(CameraConfigError, match="cannot read the camera file: No such file or directory"):
        load_camera_file(tmp_path / "nope.yaml")


def test_depth_as_a_16_bit_camera_delivers_it() -> None:
    depth = np.array([[0.0, 0.12345, 0.5004, np.nan], [70.0, 1.0, 0.0006, 0.0004]], dtype=np.float32)
    mm = depth_as_encoded(depth, "16UC1")
    np.testing.assert_allclose(mm, [[0.0, 0.123, 0.5, 0.0], [65.535, 1.0, 0.001, 0.0]], atol=1e-6)
    np.testing.assert_array_equal(depth_as_encoded(depth, "32FC1"), depth)
    with pytest.raises(ValueError, match="unsupported depth encoding"):
        depth_as_encoded(depth, "8UC1")


# --------------------------------------------------------------------------------------------- the simulator
def test_the_default_camera_is_todays_in_the_harness_and_sim_node() -> None:
    pytest.importorskip("pybullet")
    import yaml

    from sim_bridge.sim.camera import camera_fields, camera_of_parameters
    from sim_bridge.sim.cell import CellConfig
    from sim_bridge.sim.harness import HarnessConfig

    fields = camera_fields(CameraConfig())
    harness, cell = HarnessConfig(), CellConfig()
    for key, value in fields.items():
        assert getattr(harness, key) == value, key
        if key != "camera_pose_W":
            assert getattr(cell, key) == value, key
    params = yaml.safe_load((ROOT / "sim_bridge" / "config" / "sim_node.yaml").read_text())["sim_node"]
    assert camera_of_parameters(params["ros__parameters"]) == CameraConfig()
    assert camera_of_parameters({"camera_file": str(EXAMPLE_FILE)}) == load_camera_file(EXAMPLE_FILE)


def test_a_harness_round_sees_the_file_camera(world) -> None:  # noqa: ANN001
    from sim_bridge.sim.camera import camera_fields
    from sim_bridge.sim.harness import HarnessConfig, camera_pose_W, observe, run_round
    from sim_bridge.sim.policies import HeuristicPolicy

    camera = load_camera_file(EXAMPLE_FILE)
    cfg = HarnessConfig(**camera_fields(camera), depth_encoding=camera.depth_encoding, max_attempts_per_round=1)
    world.new_scene(cfg.scene, seed=0)
    T_WC = camera_pose_W(cfg, world.workspace)
    np.testing.assert_allclose(T_WC[:3, 3], camera.pose_W[:3])
    frame = observe(world, cfg, T_WC)
    assert frame.depth_m.shape == (384, 512) and frame.mask.any()
    valid = frame.depth_m[frame.depth_m > 0]
    np.testing.assert_allclose(valid * 1000.0, np.round(valid * 1000.0), atol=1e-3)  # whole millimetres
    assert valid.max() <= camera.far_m * 1.05  # the far plane (plus the noise) bounds every reading
    np.testing.assert_array_equal(frame.K, camera.K)
    log = run_round(world, HeuristicPolicy(), cfg, 0)
    assert len(log.attempts) == 1


def test_the_harness_command_refuses_a_bad_camera_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("depth_encoding: mono8\n")
    out = subprocess.run([sys.executable, "-m", "sim_bridge.sim.harness", "--camera", str(bad), "--rounds", "1",
                          "--out", str(tmp_path / "h")], capture_output=True, text=True, timeout=300)
    assert out.returncode == 2, out.stdout + out.stderr
    assert f"{bad}: depth_encoding: must be one of ('32FC1', '16UC1'), got 'mono8'" in out.stderr
    assert "Traceback" not in out.stderr


# ------------------------------------------------------------------------------------------------ the cell
@pytest.mark.ros
def test_the_cell_refuses_a_bad_camera_file_before_starting_anything(tmp_path: Path, ros_env: dict[str, str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("pose: {pose_W: [0, 0, 1]}\n")
    out = subprocess.run(["ros2", "run", "bayesgrasp_ros", "cell", "--rounds", "1", "--camera", str(bad)],
                         env=ros_env, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and f"{bad}: pose.pose_W: needs 7 finite numbers" in out.stderr, out.stderr
    assert not (tmp_path / "cell_logs").exists()


@pytest.mark.ros
@pytest.mark.parametrize("flag,value", [("--max-candidates", "0"), ("--num-samples", "-1")])
def test_the_cell_refuses_bad_request_settings_before_starting_anything(tmp_path: Path, ros_env: dict[str, str],
                                                                        flag: str, value: str) -> None:
    out = subprocess.run(["ros2", "run", "bayesgrasp_ros", "cell", "--rounds", "1", flag, value], env=ros_env,
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "--num-samples must be >= 0 and --max-candidates >= 1" in out.stderr, out.stderr
    assert not (tmp_path / "cell_logs").exists()


@pytest.mark.ros
def test_the_cell_refuses_push_through_without_its_own_bringup(tmp_path: Path, ros_env: dict[str, str]) -> None:
    out = subprocess.run(["ros2", "run", "bayesgrasp_ros", "cell", "--rounds", "1", "--push-through", "--no-bringup"],
                         env=ros_env, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "set its abort_on_contact parameter instead" in out.stderr, out.stderr


@pytest.mark.ros
@pytest.mark.slow
def test_one_cell_round_with_a_non_default_camera(tmp_path: Path, ros_env: dict[str, str]) -> None:
    out = subprocess.run(["ros2", "run", "bayesgrasp_ros", "cell", "--rounds", "1", "--seed", "1", "--camera",
                          str(EXAMPLE_FILE)], env=ros_env, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    logs = tmp_path / "cell_logs"
    sim_log = (logs / "sim_node.log").read_text() if (logs / "sim_node.log").exists() else ""
    assert out.returncode == 0, out.stdout + out.stderr + sim_log[-2000:]
    lines = out.stdout.splitlines()
    assert lines[0].startswith(f"camera {EXAMPLE_FILE}: CameraConfig(width=512, height=384")
    assert f"camera from {EXAMPLE_FILE}" in sim_log and "depth_encoding='16UC1'" in sim_log
    assert any(line.strip().startswith("grasp 1:") for line in lines), out.stdout  # infer_node planned on its frames
    assert lines[-1].startswith("cell: 1 rounds, success rate")
    assert os.path.getsize(logs / "infer_node.log") > 0
