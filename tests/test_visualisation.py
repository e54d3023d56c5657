"""A picture of every plan (bayesgrasp_core.visualisation): gripper outlines and projection, the PNG, the rerun
recording (checked with rerun's own ``rerun rrd verify`` / ``print``), the background writer, the CLI from another
directory, and infer_node's ``debug_dir``."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bayesgrasp_core.approach import HandGeometry
from bayesgrasp_core.frames import invert_transform, transform_points
from bayesgrasp_core.posterior import PlanResult
from bayesgrasp_core.visualisation import PlanImageWriter, gripper_strips_S, plot_plan, project_S, record_plan

ROOT = Path(__file__).resolve().parents[1]
FIXTURE_PATH = ROOT / "tests" / "fixtures" / "scene_test_seed0.npz"
FIXTURE = np.load(FIXTURE_PATH)
DEPTH = FIXTURE["depth_mm"].astype(np.float32) / 1000.0
K, T_WC, T_WS = FIXTURE["K"].astype(float), FIXTURE["T_WC"], FIXTURE["T_WS"]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _h(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    return np.array([x, y, z, math.cos(yaw), math.sin(yaw)])


def _result(num_samples: int = 40) -> PlanResult:
    """A PlanResult around the fixture's object cloud (the MAP on its centre, samples about it, best first)."""
    rng = np.random.default_rng(0)
    centre = np.array([0.15, 0.15, 0.05])
    samples = np.array([_h(*(centre + rng.normal(0, 0.02, 3)), rng.uniform(0, 2 * np.pi)) for _ in range(num_samples)])
    scores = np.sort(rng.normal(0, 2, num_samples))[::-1]
    return PlanResult(h_map=_h(*centre, 0.3), log_posterior_map=3.0, log_ratio_map=1.0, log_prior_map=2.0,
                      samples=samples.reshape(-1, 5), sample_log_posterior=scores, sample_log_ratio=scores,
                      prior_samples=np.zeros((0, 5)), prior_log_posterior=np.zeros(0), prior_log_ratio=np.zeros(0),
                      num_object_points=100, timings_ms={}, acceptance_rate=0.5)


def test_gripper_outline_is_the_open_hand_above_the_tcp() -> None:
    g = HandGeometry()
    (u, wrist), = gripper_strips_S(_h(0.1, 0.2, 0.05, 0.0)[None], g)
    # R_SE = Rz(0) Rx(pi): E's y is -y of S, E's z points down; fingertips at the TCP height, o apart along y
    np.testing.assert_allclose(u[0], [0.1, 0.2 - g.opening_m / 2, 0.05], atol=1e-12)
    np.testing.assert_allclose(u[3], [0.1, 0.2 + g.opening_m / 2, 0.05], atol=1e-12)
    np.testing.assert_allclose(u[1], [0.1, 0.2 - g.opening_m / 2, 0.05 + g.finger_length_m], atol=1e-12)
    np.testing.assert_allclose(wrist[1], [0.1, 0.2, 0.05 + g.finger_length_m + g.palm_height_m], atol=1e-12)
    (u90, _), = gripper_strips_S(_h(0.0, 0.0, 0.0, math.pi / 2)[None], g)
    np.testing.assert_allclose(u90[0], [g.opening_m / 2, 0.0, 0.0], atol=1e-12)  # turned: fingers along x


def test_projection_matches_the_pinhole_and_flags_points_behind() -> None:
    points_S = np.array([[0.15, 0.15, 0.05], [0.0, 0.3, 0.0]])
    uv, front = project_S(points_S, K, T_WC, T_WS)
    points_C = transform_points(invert_transform(T_WC) @ T_WS, points_S)
    np.testing.assert_allclose(uv, (points_C @ K.T)[:, :2] / points_C[:, 2:3])
    assert front.all()
    behind_S = transform_points(invert_transform(T_WS) @ T_WC, np.array([[0.0, 0.0, -0.5]]))
    _, front_behind = project_S(behind_S, K, T_WC, T_WS)
    assert not front_behind.any()


def _colour_pixels(path: Path, rgb: tuple[int, int, int], tol: int = 40) -> int:
    import matplotlib.image

    image = (255 * matplotlib.image.imread(path)[..., :3]).astype(int)
    return int((np.abs(image - np.array(rgb)).max(axis=-1) < tol).sum())


def test_the_png_shows_the_map_and_candidates(tmp_path: Path) -> None:
    path = plot_plan(tmp_path / "sub" / "plan.png", DEPTH, K, T_WC, T_WS, _result(), FIXTURE["mask"])
    assert path.read_bytes()[:8] == PNG_MAGIC
    assert [f.name for f in path.parent.iterdir()] == ["plan.png"]  # written whole, then renamed: no partial left
    assert _colour_pixels(path, (0xE4, 0x00, 0x2B)) > 50  # the MAP outline (red)
    assert _colour_pixels(path, (0xFF, 0x9F, 0x1C)) > 50  # the candidates (orange)
    bare = plot_plan(tmp_path / "map_only.png", DEPTH, K, T_WC, T_WS, _result(0))
    assert _colour_pixels(bare, (0xE4, 0x00, 0x2B)) > 50 and _colour_pixels(bare, (0xFF, 0x9F, 0x1C)) == 0


def test_the_background_writer_writes_and_reports_errors(tmp_path: Path) -> None:
    logged: list[str] = []
    writer = PlanImageWriter(logged.append)
    writer.submit(tmp_path, "one", DEPTH, K, T_WC, T_WS, _result(), segment=lambda d: d > 0.6)
    writer.join()
    assert writer.written == [tmp_path / "one.png"] and not logged
    writer.submit(tmp_path, "bad", DEPTH[0], K, T_WC, T_WS, _result())  # a 1-D "image": drawn never, said why
    writer.join()
    assert not (tmp_path / "bad.png").exists() and len(logged) == 1 and "bad.png not written" in logged[0]


def _rerun_cli() -> str:
    pytest.importorskip("rerun")
    cli = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    if cli is None:
        pytest.skip("rerun-sdk has no rerun command here")
    return cli


def test_the_rerun_recording_verifies_and_holds_every_entity(tmp_path: Path) -> None:
    cli = _rerun_cli()
    path = record_plan(tmp_path / "plan.rrd", DEPTH, K, T_WC, T_WS, _result(), FIXTURE["mask"])
    verify = subprocess.run([cli, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stdout + verify.stderr
    printed = subprocess.run([cli, "rrd", "print", str(path)], capture_output=True, text=True, timeout=120).stdout
    for entity in ("/workspace/scene", "/workspace/object_cloud", "/workspace/camera/image/depth",
                   "/workspace/samples", "/workspace/candidates", "/workspace/map_grasp"):
        assert entity in printed, entity


@pytest.mark.slow
def test_the_command_plans_and_writes_both_views_from_anywhere(tmp_path: Path) -> None:
    cli = _rerun_cli()
    out = subprocess.run([sys.executable, "-m", "bayesgrasp_core.visualisation", "--scene", str(FIXTURE_PATH),
                          "--png", "plan.png", "--rrd", "plan.rrd"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert (tmp_path / "plan.png").read_bytes()[:8] == PNG_MAGIC
    assert subprocess.run([cli, "rrd", "verify", str(tmp_path / "plan.rrd")], capture_output=True,
                          timeout=120).returncode == 0
    none = subprocess.run([sys.executable, "-m", "bayesgrasp_core.visualisation", "--scene", str(FIXTURE_PATH)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert none.returncode == 2 and "give --png and/or --rrd" in none.stderr


@pytest.mark.ros
@pytest.mark.slow
def test_infer_node_writes_a_png_per_plan_into_debug_dir(tmp_path: Path) -> None:
    from test_infer_node import Camera, _start, _stop

    proc = _start(["-p", f"debug_dir:={tmp_path / 'plans'}"])
    camera = None
    try:
        camera = Camera()
        for _ in range(2):
            response = camera.request(num_samples=32)
            assert response.success, response.message
        from helpers.nodes import wait_until

        assert wait_until(lambda: len(list((tmp_path / "plans").glob("plan_*.png"))) >= 1, 60.0)
        for png in (tmp_path / "plans").glob("plan_*.png"):
            assert png.read_bytes()[:8] == PNG_MAGIC
    finally:
        if camera is not None:
            camera.close()
        log = _stop(proc)
    assert "not written" not in log, log[-2000:]
