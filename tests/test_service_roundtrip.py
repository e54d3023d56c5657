"""RequestGrasp between processes over real DDS on loopback: a server process (tests/helpers) and clients in
another process (the product's `ros2 run bayesgrasp_ros request_grasp`) and in this one (rclpy)."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402

from bayesgrasp_interfaces.msg import GraspCandidate  # noqa: E402
from bayesgrasp_interfaces.srv import RequestGrasp  # noqa: E402
from bayesgrasp_ros.conversions import msg_to_scored_grasp, seconds_to_duration  # noqa: E402

HELPER = Path(__file__).parent / "helpers" / "grasp_service_fixture.py"
SERVICE = "/bayesgrasp/test_request_grasp"
WAIT_S = 30.0  # discovery is usually 0.25 s but can take seconds; we wait for a match, never sleep


@pytest.fixture
def server(ros_env: dict[str, str]) -> Iterator[subprocess.Popen]:
    proc = subprocess.Popen([sys.executable, str(HELPER), "--service", SERVICE], env=ros_env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.strip() == "ready", f"fixture server did not start: {line!r} {proc.stderr.read() if proc.poll() is not None else ''}"
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()


def _ros2_run(args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run(["ros2", "run", "bayesgrasp_ros", "request_grasp", *args], env=env,
                          capture_output=True, text=True, timeout=120)


def test_cli_client_in_another_process(server: subprocess.Popen, ros_env: dict[str, str]) -> None:
    out = _ros2_run(["--service", SERVICE, "--num-samples", "7", "--timeout", "0.5", "--max-candidates", "3",
                     "--wait", str(WAIT_S)], ros_env)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert lines[0] == "success: True"
    assert lines[1] == "message: fixture: num_samples=7 timeout=0.500"
    assert len(lines) == 2 + 3
    assert lines[2].startswith("#00 x=0.1000 y=0.1500 z=0.0500 m") and "[workspace]" in lines[2]
    assert "yaw=   5.73 deg" in lines[3]  # 0.1 rad crossed the wire as a quaternion and came back


def test_cli_client_reports_failure_and_absence(server: subprocess.Popen, ros_env: dict[str, str]) -> None:
    failed = _ros2_run(["--service", SERVICE, "--num-samples", "13", "--wait", str(WAIT_S)], ros_env)
    assert failed.returncode == 1, failed.stderr
    assert "success: False" in failed.stdout
    absent = _ros2_run(["--service", "/bayesgrasp/nobody_serves_this", "--wait", "1.0"], ros_env)
    assert absent.returncode == 2
    assert "no service /bayesgrasp/nobody_serves_this" in absent.stderr


def test_rclpy_client_gets_typed_candidates(server: subprocess.Popen) -> None:
    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = Node("test_request_grasp_client", context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        client = node.create_client(RequestGrasp, SERVICE)
        assert client.wait_for_service(timeout_sec=WAIT_S)
        future = client.call_async(RequestGrasp.Request(num_samples=64, timeout=seconds_to_duration(1.25),
                                                        max_candidates=4))
        executor.spin_until_future_complete(future, timeout_sec=WAIT_S)
        assert future.done()
        resp = future.result()
        assert resp.success and resp.message == "fixture: num_samples=64 timeout=1.250"
        assert len(resp.candidates) == 4 and isinstance(resp.best, GraspCandidate)
        assert resp.best == resp.candidates[0]
        scores = [c.log_posterior for c in resp.candidates]
        assert scores == sorted(scores, reverse=True)
        grasp = msg_to_scored_grasp(resp.candidates[3])
        assert grasp.x_S == pytest.approx((0.13, 0.15, 0.05)) and grasp.yaw_rad == pytest.approx(0.3)
        assert resp.candidates[3].pose.header.frame_id == "workspace"
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)


def test_env_keeps_discovery_on_loopback() -> None:
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert os.environ["ROS_DOMAIN_ID"].isdigit()
