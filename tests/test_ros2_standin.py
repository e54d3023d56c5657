"""The `ros2 run` stand-in (used where ROS 2 came from PyPI): finds lib/<pkg>/<exe> on AMENT_PREFIX_PATH."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

STANDIN = Path(__file__).resolve().parents[1] / "scripts" / "ros2_standin" / "ros2"


def _make_prefix(root: Path, pkg: str, exe: str, body: str) -> Path:
    lib = root / "lib" / pkg
    lib.mkdir(parents=True)
    script = lib / exe
    script.write_text("#!/bin/sh\n" + body + "\n")
    script.chmod(0o755)
    return root


def _run(args: list[str], ament_prefix_path: str | None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "AMENT_PREFIX_PATH"}
    if ament_prefix_path is not None:
        env["AMENT_PREFIX_PATH"] = ament_prefix_path
    return subprocess.run([str(STANDIN), *args], env=env, capture_output=True, text=True, timeout=60)


def test_runs_the_first_match_and_passes_arguments(tmp_path: Path) -> None:
    first = _make_prefix(tmp_path / "a", "pkg", "hello", 'echo first "$@"')
    second = _make_prefix(tmp_path / "b", "pkg", "hello", 'echo second "$@"')
    out = _run(["run", "pkg", "hello", "x", "--ros-args", "-p", "a:=1"], f"{first}:{second}")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "first x --ros-args -p a:=1"
    out = _run(["run", "--prefix", "env FOO=bar", "pkg", "hello"], str(second))
    assert out.stdout.strip() == "second"


def test_clear_errors(tmp_path: Path) -> None:
    prefix = _make_prefix(tmp_path / "a", "pkg", "hello", "true")
    missing_exe = _run(["run", "pkg", "nope"], str(prefix))
    assert missing_exe.returncode == 1 and "has: hello" in missing_exe.stderr
    missing_pkg = _run(["run", "other", "hello"], str(prefix))
    assert missing_pkg.returncode == 1 and "Package 'other' not found" in missing_pkg.stderr
    other_verb = _run(["topic", "list"], str(prefix))
    assert other_verb.returncode == 2 and "stand-in for 'ros2 run' only" in other_verb.stderr
    no_env = _run(["run", "pkg", "hello"], None)
    assert no_env.returncode == 2 and "AMENT_PREFIX_PATH" in no_env.stderr


@pytest.mark.ros
def test_workspace_executable_is_found(ros_env: dict[str, str]) -> None:
    """In the set-up environment `ros2 run` (stand-in or real ros2cli) finds the workspace's client."""
    out = subprocess.run(["ros2", "run", "bayesgrasp_ros", "request_grasp", "--help"], env=ros_env,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "grasp-request service" in out.stdout
