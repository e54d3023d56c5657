"""Shared by the reliability tests (corpus, fuzz, signals): start the product's executables as processes, a probe
node in the test's own rclpy context, service calls with a deadline, and a fixture camera.

Every process gets the test run's environment: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and the run's ROS_DOMAIN_ID
(tests/conftest.py sets both).
"""

from __future__ import annotations

import os
import signal
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Header

from bayesgrasp_core.frames import matrix_to_quat_xyzw
from bayesgrasp_ros.conversions import depth_to_image, intrinsics_to_camera_info
from bayesgrasp_ros.qos import SENSOR

FIXTURE = np.load(Path(__file__).parents[1] / "fixtures" / "scene_test_seed0.npz")
FIXTURE_DEPTH = FIXTURE["depth_mm"].astype(np.float32) / 1000.0
CAMERA_FRAME = "camera_depth_optical_frame"
PANDA_READY_Q = [0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4]
ARM_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
FINGER_JOINTS = ["panda_finger_joint1", "panda_finger_joint2"]
UP_S = 90.0
"""How long a node may take to come up (torch and the weights load in seconds; 2 shared cores)."""


def pose7(T: np.ndarray) -> str:
    """A 4x4 pose as the ``[x, y, z, qx, qy, qz, qw]`` parameter string."""
    values = list(T[:3, 3]) + list(matrix_to_quat_xyzw(T[:3, :3]))
    return "[" + ", ".join(f"{v:.9f}" for v in values) + "]"


FIXTURE_CAMERA_POSE = pose7(FIXTURE["T_WC"])


class NodeProcess:
    """A product executable in its own process, its output in a temporary file (no pipe to fill)."""

    def __init__(self, package: str, exe: str, *args: str, ros_args: list[str] | None = None) -> None:
        self.name = exe
        self.log = tempfile.NamedTemporaryFile("w+", prefix=f"{exe}_", suffix=".log", delete=False)
        cmd = ["ros2", "run", package, exe, *args]
        if ros_args:
            cmd += ["--ros-args", *ros_args]
        self.proc = subprocess.Popen(cmd, env=dict(os.environ, PYTHONUNBUFFERED="1"), stdout=self.log,
                                     stderr=subprocess.STDOUT, text=True, start_new_session=True)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        return Path(self.log.name).read_text(errors="replace")

    def wait_for_output(self, text: str, timeout_s: float = UP_S) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if text in self.output():
                return True
            if not self.alive():
                return False
            time.sleep(0.1)
        return False

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = 20.0) -> tuple[int | None, float]:
        """Send sig; (exit code or None when it had to be killed, seconds until it exited)."""
        if not self.alive():
            return self.proc.returncode, 0.0
        t0 = time.monotonic()
        self.proc.send_signal(sig)
        try:
            code = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
            return None, time.monotonic() - t0
        return code, time.monotonic() - t0

    def kill(self) -> None:
        if self.alive():
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()


class Probe:
    """A test-side node in its own context, spun by a background executor."""

    def __init__(self, name: str = "reliability_probe") -> None:
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.latest: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def record(self, kind: type, topic: str, qos: object = 10) -> None:
        def store(msg: object) -> None:
            self.latest[topic] = msg
            self.counts[topic] = self.counts.get(topic, 0) + 1
        self.node.create_subscription(kind, topic, store, qos)

    def call(self, client: object, request: object, timeout_s: float = 30.0) -> object | None:
        """The answer, or None when none came within timeout_s."""
        if not client.wait_for_service(timeout_sec=UP_S):
            raise AssertionError(f"service {client.srv_name} did not come up")
        event = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _: event.set())
        if not event.wait(timeout_s):
            client.remove_pending_request(future)
            return None
        return future.result()

    def handshake(self, client: object, request: object, within_s: float = 60.0, per_try_s: float = 3.0) -> object:
        """Send an idempotent request (one the server refuses at once) until an answer comes back; returns it.

        A new client's first response can be lost: the server sends it once its response writer has matched the
        client's reader, and Fast DDS waits at most 100 ms for that match, while discovery on a loaded machine takes
        up to ~3 s (../shared/notes/ros2-jazzy-from-pypi.md). After one answer the path is matched both ways.
        """
        end = time.monotonic() + within_s
        while time.monotonic() < end:
            answer = self.call(client, request, per_try_s)
            if answer is not None:
                return answer
        raise AssertionError(f"service {client.srv_name} answered none of the requests sent for {within_s:.0f} s")

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def wait_until(predicate: Callable[[], bool], timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


class FixtureCamera:
    """Publishes the fixture depth frame (32FC1) and its CameraInfo at rate_hz on the probe's node."""

    def __init__(self, probe: Probe, rate_hz: float = 5.0) -> None:
        self.node = probe.node
        self.image_pub = self.node.create_publisher(Image, "/camera/depth/image_raw", SENSOR)
        self.info_pub = self.node.create_publisher(CameraInfo, "/camera/depth/camera_info", SENSOR)
        self.enabled = True
        self.timer = self.node.create_timer(1.0 / rate_hz, self.publish)

    def publish(self) -> None:
        if not self.enabled:
            return
        header = Header(stamp=self.node.get_clock().now().to_msg(), frame_id=CAMERA_FRAME)
        self.image_pub.publish(depth_to_image(FIXTURE_DEPTH, header, "32FC1"))
        self.info_pub.publish(intrinsics_to_camera_info(FIXTURE["K"].astype(float), FIXTURE_DEPTH.shape[1],
                                                        FIXTURE_DEPTH.shape[0], header))


class JointStatePublisher:
    """The arm at its ready pose on /joint_states at 20 Hz (what planner_node needs to plan)."""

    def __init__(self, probe: Probe) -> None:
        self.node = probe.node
        self.pub = self.node.create_publisher(JointState, "/joint_states", 10)
        self.node.create_timer(0.05, self.publish)

    def publish(self) -> None:
        self.pub.publish(JointState(header=Header(stamp=self.node.get_clock().now().to_msg()),
                                    name=ARM_JOINTS + FINGER_JOINTS, position=[*PANDA_READY_Q, 0.04, 0.04]))
