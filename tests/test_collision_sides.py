"""sim_bridge.sim.collision_sides: a collision's contact point on the far or near side of the grasp as the camera
sees it, counted per touched kind."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sim_bridge.sim.collision_sides import camera_centre_S, collision_sides, contact_side, main, render

CAMERA_S = np.array([-0.5, 0.15, 0.5])  # looking along +x at the grasp below


@pytest.mark.parametrize(("dx_m", "side"), [(0.02, "far"), (-0.02, "near"), (0.003, "level"), (0.0, "level")])
def test_the_side_is_the_contact_along_the_horizontal_view(dx_m: float, side: str) -> None:
    grasp_S = np.array([0.15, 0.15, 0.08])
    assert contact_side(grasp_S, grasp_S + np.array([dx_m, 0.03, -0.02]), CAMERA_S) == side  # y, z: no matter
    assert contact_side(grasp_S, grasp_S, np.array([0.15, 0.15, 0.6])) == "level"  # straight under the camera


def _attempt(outcome: str, dx_m: float | None = None, touched: list[str] | None = None) -> dict:
    attempt = {"x_S": [0.15, 0.15, 0.08], "yaw_rad": 0.0, "success": outcome == "success", "outcome": outcome}
    if dx_m is not None:
        attempt["contact_S"] = [0.15 + dx_m, 0.15, 0.08]
        attempt["touched"] = touched or ["target"]
    return attempt


def test_collisions_are_counted_by_kind_and_side() -> None:
    rounds = [{"attempts": [_attempt("success"), _attempt("collision_on_approach", 0.02)]},
              {"attempts": [_attempt("collision_on_approach", 0.03), _attempt("collision_at_pregrasp", -0.02,
                                                                                 ["other object", "target"]),
                            _attempt("collision_on_approach"), _attempt("slipped")]}]
    result = collision_sides(rounds, CAMERA_S)
    assert (result["grasps"], result["collisions"], result["located"]) == (6, 4, 3)
    assert result["by_kind_and_side"] == {"target far": 2, "other object and target near": 1}
    assert result["share"]["target far"] == pytest.approx(2 / 3)
    # yaw 0 closes along y, across this view (along x): the contacts lie 0 from the grasp point along the closing axis
    assert result["median_closing_offset_m"] == pytest.approx(0.0) and result["median_closing_view_cos"] < 1e-9
    along = collision_sides([{"attempts": [{**_attempt("collision_on_approach", 0.02), "yaw_rad": np.pi / 2}]}],
                            CAMERA_S)
    assert along["median_closing_offset_m"] == pytest.approx(0.02) and along["median_closing_view_cos"] == \
        pytest.approx(1.0)


def test_the_camera_of_the_protocol_looks_from_the_workspace_side() -> None:
    config = {"harness": {"camera_radius_m": 0.6, "camera_polar_rad": np.pi / 3, "camera_azimuth_rad": 0.0}}
    centre_S = camera_centre_S(config)
    assert np.linalg.norm(centre_S - np.array([0.15, 0.15, 0.0])) == pytest.approx(0.6, abs=1e-6)
    assert centre_S[2] == pytest.approx(0.3, abs=1e-6)  # 0.6 cos(pi/3) above the workspace's bottom centre


def test_the_command_writes_its_table_and_refuses_runs_without_contact_points(tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    config = {"method": "full", "harness": {"camera_radius_m": 0.6, "camera_polar_rad": np.pi / 3,
                                            "camera_azimuth_rad": 0.0, "scene": {"scene_type": "packed"}}}
    (run / "run_config.json").write_text(json.dumps(config))
    (run / "rounds.jsonl").write_text(json.dumps({"attempts": [_attempt("collision_on_approach")]}) + "\n")
    with pytest.raises(SystemExit):
        main(["--run", "a", str(run), "--out", str(tmp_path / "out.json")])
    (run / "rounds.jsonl").write_text(json.dumps({"attempts": [_attempt("collision_on_approach", 0.02)]}) + "\n")
    assert main(["--run", "a", str(run), "--out", str(tmp_path / "out.json")]) == 0
    out = json.loads((tmp_path / "out.json").read_text())
    assert out["runs"]["a"]["collisions"] == 1 and out["runs"]["a"]["scene_type"] == "packed"
    table = render(out)  # the protocol's camera (azimuth 0) looks from +x: a contact at +x of the grasp is near
    assert table[2].startswith("| run | grasps | collisions | target near | contact from the grasp point")
    assert table[4].startswith("| a (`full`, packed) | 1 | 1 | 1 (100 %) | 0 mm |")


def test_the_table_does_not_depend_on_the_order_of_its_json() -> None:
    run = {"method": "full", "scene_type": "packed", "grasps": 4, "collisions": 2, "located": 2,
           "median_closing_offset_m": 0.04, "median_closing_view_cos": 0.9}
    a = {"date": "d", "machine": "m", "near_m": 0.005,
         "runs": {"x": {**run, "by_kind_and_side": {"target far": 1, "target near": 1}}}}
    b = {**a, "runs": {"x": {**run, "by_kind_and_side": {"target near": 1, "target far": 1}}}}
    assert render(a) == render(b) and "| target far | target near |" in render(a)[2]  # ties by name
