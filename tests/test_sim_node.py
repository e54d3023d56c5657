"""``ros2 run sim_bridge sim_node`` between processes over real DDS on loopback: camera topics, joint states, the
scene services, trajectories executed on the arm and the gripper, bad commands survived."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

import rclpy  # noqa: E402
from builtin_interfaces.msg import Duration  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import CameraInfo, Image, JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from bayesgrasp_interfaces.srv import NewScene, SceneStatus  # noqa: E402
from sim_bridge.conversions import camera_info_to_intrinsics, image_to_depth  # noqa: E402
from sim_bridge.sim.arm import ARM_JOINT_NAMES, FINGER_JOINT_NAMES  # noqa: E402

WAIT_S = 60.0
Q_READY = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])


@pytest.fixture(scope="module")
def sim_process(ros_env_module: dict[str, str]) -> Iterator[subprocess.Popen]:
    proc = subprocess.Popen(
        ["ros2", "run", "sim_bridge", "sim_node", "--ros-args", "-p", "seed:=3", "-p", "camera_rate_hz:=4.0",
         "-p", "depth_encoding:=16UC1", "-p", "num_objects:=3"],
        env=ros_env_module, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        yield proc
    finally:
        proc.terminate()
        try:
            out, _ = proc.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
        print(out)


@pytest.fixture(scope="module")
def ros_env_module() -> dict[str, str]:
    import os

    env = dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    return env


class Probe:
    """A test-side node that records the latest message of each topic."""

    def __init__(self) -> None:
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.node = Node("sim_node_probe", context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.latest: dict[str, object] = {}
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        for topic, kind, qos in [("/camera/depth/image_raw", Image, qos_profile_sensor_data),
                                 ("/camera/depth/camera_info", CameraInfo, qos_profile_sensor_data),
                                 ("/joint_states", JointState, 10), ("/camera/depth/pose", PoseStamped, latched)]:
            self.node.create_subscription(kind, topic, lambda m, t=topic: self.latest.__setitem__(t, m), qos)
        self.arm_pub = self.node.create_publisher(JointTrajectory, "/panda_arm_controller/joint_trajectory", 10)
        self.hand_pub = self.node.create_publisher(JointTrajectory, "/panda_hand_controller/joint_trajectory", 10)
        self.new_scene = self.node.create_client(NewScene, "/sim/new_scene")
        self.status = self.node.create_client(SceneStatus, "/sim/scene_status")

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float = WAIT_S) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return predicate()

    def call(self, client, request):
        assert client.wait_for_service(timeout_sec=WAIT_S)
        future = client.call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=WAIT_S)
        assert future.done()
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def probe(sim_process: subprocess.Popen) -> Iterator[Probe]:
    p = Probe()
    try:
        yield p
    finally:
        p.close()


def _joints(msg: JointState) -> dict[str, float]:
    return dict(zip(msg.name, msg.position))


def test_camera_topics_match_and_carry_depth(probe: Probe) -> None:
    assert probe.spin_until(lambda: all(t in probe.latest for t in ("/camera/depth/image_raw", "/camera/depth/camera_info",
                                                                     "/camera/depth/pose")))
    img, info = probe.latest["/camera/depth/image_raw"], probe.latest["/camera/depth/camera_info"]
    assert img.encoding == "16UC1" and img.header.frame_id == "camera_depth_optical_frame"
    K, w, h = camera_info_to_intrinsics(info)
    assert (w, h) == (img.width, img.height) == (640, 480) and K[0, 0] == 540.0
    depth = image_to_depth(img)
    valid = depth[depth > 0]
    assert valid.size > 0.5 * depth.size and 0.3 < np.median(valid) < 1.2  # the table and objects ~0.6 m away
    pose = probe.latest["/camera/depth/pose"]
    assert pose.header.frame_id == "world"
    # on the 0.6 m sphere around the workspace's bottom centre (0.5, 0, -0.05) in world, pi/3 from the vertical
    p = pose.pose.position
    assert (p.x, p.y, p.z) == pytest.approx((0.5 + 0.6 * np.sin(np.pi / 3), 0.0, -0.05 + 0.6 * np.cos(np.pi / 3)))


def test_scene_services_and_trajectories(probe: Probe) -> None:
    resp = probe.call(probe.new_scene, NewScene.Request(seed=5, object_set="test", num_objects=2, scene_type="packed"))
    assert resp.success, resp.message
    assert 1 <= resp.num_objects <= 2 and len(resp.object_names) == resp.num_objects
    bad = probe.call(probe.new_scene, NewScene.Request(seed=1, object_set="/no/such/objects.txt"))
    assert not bad.success and "neither" in bad.message
    status = probe.call(probe.status, SceneStatus.Request())
    assert sorted(status.remaining_objects) == sorted(resp.object_names) and status.grasps_attempted == 0

    assert probe.spin_until(lambda: "/joint_states" in probe.latest)
    start = _joints(probe.latest["/joint_states"])
    assert set(ARM_JOINT_NAMES) | set(FINGER_JOINT_NAMES) <= set(start)
    assert np.allclose([start[n] for n in ARM_JOINT_NAMES], Q_READY, atol=1e-3)
    target = Q_READY + np.array([0.3, 0.1, -0.2, 0.2, 0.1, -0.1, 0.3])
    traj = JointTrajectory(joint_names=list(reversed(ARM_JOINT_NAMES)), points=[
        JointTrajectoryPoint(positions=list(reversed((0.5 * (Q_READY + target)).tolist())), time_from_start=Duration(sec=0, nanosec=600_000_000)),
        JointTrajectoryPoint(positions=list(reversed(target.tolist())), time_from_start=Duration(sec=1, nanosec=200_000_000)),
    ])
    assert probe.spin_until(lambda: probe.arm_pub.get_subscription_count() > 0)
    probe.arm_pub.publish(traj)

    def reached() -> bool:
        q = _joints(probe.latest["/joint_states"])
        return bool(np.abs(np.array([q[n] for n in ARM_JOINT_NAMES]) - target).max() < 5e-3)

    assert probe.spin_until(reached), _joints(probe.latest["/joint_states"])

    # a trajectory for joints the arm does not have is rejected and the node keeps serving
    probe.arm_pub.publish(JointTrajectory(joint_names=["elbow"], points=[JointTrajectoryPoint(positions=[0.0])]))
    probe.hand_pub.publish(JointTrajectory(joint_names=list(FINGER_JOINT_NAMES), points=[
        JointTrajectoryPoint(positions=[0.0, 0.0], time_from_start=Duration(sec=0, nanosec=500_000_000))]))

    def closed() -> bool:
        q = _joints(probe.latest["/joint_states"])
        return q["panda_finger_joint1"] + q["panda_finger_joint2"] < 2e-3

    assert probe.spin_until(closed)
    status = probe.call(probe.status, SceneStatus.Request())
    assert status.grasps_attempted == 1 and not status.holding
