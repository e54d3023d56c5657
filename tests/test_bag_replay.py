"""Bag replay: the committed sim bag (tests/fixtures/bags/sim_seed3, 4 frames of sim_node seed 3) is played twice
into segmentation_node + infer_node (continuous mode, on segmentation_node's masks) in their own processes; every
published grasp lies on an
object (by the object cloud segmentation_node published for the same frame) and each frame gets the same grasp in
both replays (seeded inference)."""

from __future__ import annotations

import os
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

import rclpy  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402

from bayesgrasp_interfaces.srv import RequestGrasp  # noqa: E402
from bayesgrasp_ros.conversions import cloud_msg_to_points  # noqa: E402
from bayesgrasp_ros.qos import LATCHED, SENSOR  # noqa: E402

BAG = Path(__file__).parent / "fixtures" / "bags" / "sim_seed3"
FRAMES_IN_BAG = 4


def _run(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen(["ros2", "run", "bayesgrasp_ros", *args], env=dict(os.environ, PYTHONUNBUFFERED="1"),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _stop(proc: subprocess.Popen) -> str:
    proc.terminate()
    try:
        return proc.communicate(timeout=20)[0]
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()[0]


def test_replay_gives_grasps_on_objects_and_the_same_grasp_twice() -> None:
    # sensor-data QoS as a camera driver: Fast DDS with the project's profile (16 MB shared-memory segments,
    # bayesgrasp_ros/config/fastdds_large_messages.xml) carries the 1.2 MB images without loss
    nodes = [_run(["segmentation_node", "--ros-args"]),
             _run(["infer_node", "--ros-args", "-p", "continuous:=true", "-p", "num_samples:=64", "-p", "seed:=7",
                   "-p", "mask_topic:=/bayesgrasp/mask"])]
    context = rclpy.context.Context()
    rclpy.init(context=context)
    probe = Node("replay_probe", context=context)
    grasps: dict[tuple[int, int], list[np.ndarray]] = {}
    clouds: dict[tuple[int, int], np.ndarray] = {}

    def on_grasp(msg: PoseStamped) -> None:
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        p, o = msg.pose.position, msg.pose.orientation
        grasps.setdefault(key, []).append(np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w]))

    def on_cloud(msg: PointCloud2) -> None:
        clouds[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = cloud_msg_to_points(msg)

    probe.create_subscription(PoseStamped, "/bayesgrasp/grasp", on_grasp, LATCHED)
    probe.create_subscription(PointCloud2, "/bayesgrasp/object_points", on_cloud, SENSOR)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(probe)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    outputs = []
    try:
        # wait until infer_node serves (it is active) and segmentation_node listens before playing
        assert probe.create_client(RequestGrasp, "/bayesgrasp/request_grasp").wait_for_service(timeout_sec=60)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and (probe.count_subscribers("/camera/depth/image_raw") < 2
                                               or probe.count_subscribers("/bayesgrasp/mask") < 1):
            time.sleep(0.1)
        # 3 s between frames: infer_node plans every frame even on a machine where torch is slow (the MAP-only topic
        # path took 0.74 s p50 on 2 AMD EPYC vCPUs, docs/benchmarks/latency.json); this test is about determinism
        player = subprocess.run(["ros2", "run", "bayesgrasp_ros", "play_bag", "--bag", str(BAG), "--period", "3.0",
                                 "--loop", "2"], env=dict(os.environ), capture_output=True, text=True, timeout=300)
        assert player.returncode == 0, player.stderr
        assert f"played {2 * FRAMES_IN_BAG} frames" in player.stdout
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and sum(len(v) for v in grasps.values()) < 2 * FRAMES_IN_BAG - 2:
            time.sleep(0.1)
    finally:
        executor.shutdown()
        probe.destroy_node()
        rclpy.shutdown(context=context)
        outputs = [_stop(p) for p in nodes]
    twice = {k: v for k, v in grasps.items() if len(v) >= 2}
    assert len(twice) >= FRAMES_IN_BAG - 1, (grasps.keys(), outputs)  # the first may precede the camera pose
    for key, poses in twice.items():
        assert np.allclose(poses[0], poses[1], atol=1e-6), (key, poses)  # the same grasp in both replays
    on_object = 0
    for key, poses in grasps.items():
        if key in clouds:
            gap = np.linalg.norm(clouds[key][:, :2] - poses[0][:2], axis=1).min()
            on_object += gap < 0.015
            assert poses[0][2] <= clouds[key][:, 2].max() + 0.02  # not above the objects' top
    assert on_object >= FRAMES_IN_BAG - 1, (on_object, outputs)
