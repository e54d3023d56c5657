"""infer_node with a second depth camera (``extra_cameras``): both cameras posed from /tf_static through one shared
listener, the answer planned on both clouds (what :func:`bayesgrasp_core.multiview.plan_frames` gives on the same two
frames), and a camera that goes silent left out with the reason while the first one is still served; sim_node's
second camera (``extra_camera_azimuths_rad``) feeding infer_node; the cell's ``--extra-camera-azimuths``."""

from __future__ import annotations

import json
import math
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

import rclpy  # noqa: E402
from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import CameraInfo, Image  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

from bayesgrasp_core.depth_scale import served_table_scale  # noqa: E402
from bayesgrasp_core.multiview import CameraFrame, plan_frames  # noqa: E402
from bayesgrasp_core.perception import CloudConfig  # noqa: E402
from bayesgrasp_core.plan_types import SERVED_TABLE_SCALE, PlanConfig  # noqa: E402
from bayesgrasp_core.posterior import GraspModels, plan  # noqa: E402
from bayesgrasp_interfaces.srv import RequestGrasp  # noqa: E402
from bayesgrasp_ros.camera_pose import TF_STATIC_QOS  # noqa: E402
from bayesgrasp_ros.conversions import (  # noqa: E402
    depth_to_image,
    intrinsics_to_camera_info,
    msg_to_scored_grasp,
    pose_msg_to_matrix,
    seconds_to_duration,
)
from bayesgrasp_ros.extra_cameras import DEFAULT_EXTRA_CAMERA_WAIT_S  # noqa: E402
from bayesgrasp_ros.qos import LATCHED, SENSOR  # noqa: E402
from helpers.nodes import NodeProcess  # noqa: E402
from sim_bridge.conversions import transform_to_msg  # noqa: E402
from sim_bridge.sim.extra_views import turned_about_workspace  # noqa: E402
from sim_bridge.sim.geometry import WorkspaceConfig, camera_pose_on_sphere  # noqa: E402

FIXTURE = np.load(Path(__file__).parent / "fixtures" / "scene_test_seed0_two_cameras.npz")
DEPTHS = FIXTURE["depth_mm"].astype(np.float32) / 1000.0
NAMESPACES = ("/camera/depth", "/camera2/depth")
OPTICAL_FRAMES = ("camera_depth_optical_frame", "camera2_depth_optical_frame")
SERVICE = "/two_cameras/request_grasp"
WAIT_S = 60.0
SILENCE_S = 1.0
"""How long a silenced camera waits for the frames it already sent to land (5 of its periods)."""


class TwoCameras:
    """Both fixture cameras at 5 Hz (each frame stamped now, in its own optical frame), their poses on /tf_static,
    and a client of the node's service."""

    def __init__(self) -> None:
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.node = Node("fake_two_cameras", context=self.context)
        self.pubs = [(self.node.create_publisher(Image, f"{ns}/image_raw", SENSOR),
                      self.node.create_publisher(CameraInfo, f"{ns}/camera_info", SENSOR)) for ns in NAMESPACES]
        self.live = [True, True]
        self.tf = self.node.create_publisher(TFMessage, "/tf_static", TF_STATIC_QOS)
        self.tf.publish(TFMessage(transforms=[transform_to_msg(T, "world", frame, Time())
                                              for T, frame in zip(FIXTURE["T_WC"], OPTICAL_FRAMES)]))
        self.client = self.node.create_client(RequestGrasp, SERVICE)
        self.node.create_timer(0.2, self._publish)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _publish(self) -> None:
        stamp = self.node.get_clock().now().to_msg()
        for (image_pub, info_pub), depth, frame, live in zip(self.pubs, DEPTHS, OPTICAL_FRAMES, self.live):
            if live:
                header = Header(stamp=stamp, frame_id=frame)
                image_pub.publish(depth_to_image(depth, header, "32FC1"))
                info_pub.publish(intrinsics_to_camera_info(FIXTURE["K"].astype(float), depth.shape[1],
                                                           depth.shape[0], header))

    def request(self) -> RequestGrasp.Response:
        assert self.client.wait_for_service(timeout_sec=WAIT_S), "infer_node did not come up"
        event = threading.Event()
        future = self.client.call_async(RequestGrasp.Request(map_only=True, timeout=seconds_to_duration(20.0),
                                                             max_candidates=5))
        future.add_done_callback(lambda _: event.set())
        assert event.wait(WAIT_S + 20.0), "no response"
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.thread.join(timeout=WAIT_S)  # no timer callback may still be publishing when the node goes
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def node_and_cameras() -> Iterator[tuple[NodeProcess, TwoCameras]]:
    node = NodeProcess("bayesgrasp_ros", "infer_node", ros_args=[
        "-p", "camera_pose_topic:=''", "-p", f"service:={SERVICE}", "-p", "choose_by:=posterior",
        "-p", f"extra_cameras:=['{NAMESPACES[1]}']"])
    cameras = TwoCameras()
    try:
        yield node, cameras
    finally:
        cameras.close()
        node.stop()
        print(node.output())


def test_two_cameras_plan_on_both_clouds_and_a_silent_camera_is_left_out_with_the_reason(
        node_and_cameras: tuple[NodeProcess, TwoCameras]) -> None:
    _, cameras = node_and_cameras
    deadline = time.monotonic() + WAIT_S  # /tf_static reaches the node asynchronously
    both = cameras.request()
    while not (both.success and "2 of 2 cameras" in both.message) and time.monotonic() < deadline:
        time.sleep(0.2)
        both = cameras.request()
    assert both.success and "2 of 2 cameras" in both.message, both.message
    assert "wait_for_extra_cameras" in both.stage_names
    cameras.live[1] = False
    time.sleep(SILENCE_S)
    alone = cameras.request()
    assert alone.success, alone.message
    assert (f"1 of 2 cameras ({NAMESPACES[1]} left out: no frame within {DEFAULT_EXTRA_CAMERA_WAIT_S:.2f} s"
            in alone.message), alone.message

    models = GraspModels.load()
    cloud = CloudConfig(table_scale=served_table_scale(SERVED_TABLE_SCALE, PlanConfig().table_height_m))
    cfg = PlanConfig(posterior_chains=0, cloud=cloud, choose_by="posterior")
    frames = [CameraFrame(depth, FIXTURE["K"], T_WC) for depth, T_WC in zip(DEPTHS, FIXTURE["T_WC"])]
    pooled = plan_frames(frames, FIXTURE["T_WS"], models, cfg)
    first = plan(DEPTHS[0], FIXTURE["K"], FIXTURE["T_WC"][0], FIXTURE["T_WS"], models, cfg)
    served_both, served_alone = (np.asarray(msg_to_scored_grasp(r.best).x_S) for r in (both, alone))
    assert np.allclose(served_both, pooled.h_map[:3], atol=1e-3)  # the node's one torch thread: rounding apart
    assert np.allclose(served_alone, first.h_map[:3], atol=1e-3)
    assert np.linalg.norm(pooled.h_map[:3] - first.h_map[:3]) > 0.01  # the second camera moves this scene's MAP


def test_sim_node_extra_camera_feeds_infer_nodes_extra_cameras() -> None:
    """sim_node's extra_camera_azimuths_rad publishes a second camera across the workspace under /camera2/depth
    (posed on /tf_static and its latched pose topic); infer_node with extra_cameras plans on both, and sim_node refuses
    an extra camera on the hand."""
    refused = NodeProcess("sim_bridge", "sim_node", ros_args=["-p", "extra_camera_azimuths_rad:=[3.0]",
                                                              "-p", "camera_mount:=hand"])
    sim = NodeProcess("sim_bridge", "sim_node", ros_args=["-p", f"extra_camera_azimuths_rad:=[{math.pi}]",
                                                          "-p", "camera_rate_hz:=2.0"])
    infer = NodeProcess("bayesgrasp_ros", "infer_node", ros_args=["-p", f"service:={SERVICE}", "-p",
                                                                  f"extra_cameras:=['{NAMESPACES[1]}']"])
    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = Node("two_camera_probe", context=context)
    poses: dict[str, PoseStamped] = {}
    for ns in NAMESPACES:
        node.create_subscription(PoseStamped, f"{ns}/pose", lambda m, ns=ns: poses.__setitem__(ns, m), LATCHED)
    client = node.create_client(RequestGrasp, SERVICE)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    try:
        assert refused.wait_for_output("extra_camera_azimuths_rad needs camera_mount 'fixed'"), refused.output()
        assert client.wait_for_service(timeout_sec=WAIT_S), infer.output()
        deadline, resp = time.monotonic() + WAIT_S, None
        while time.monotonic() < deadline and not (resp is not None and resp.success):
            event = threading.Event()
            future = client.call_async(RequestGrasp.Request(map_only=True, timeout=seconds_to_duration(10.0)))
            future.add_done_callback(lambda _: event.set())
            assert event.wait(WAIT_S), "no response"
            resp = future.result()
        assert resp.success and "2 of 2 cameras" in resp.message, (resp.message, infer.output())
        assert set(poses) == set(NAMESPACES), poses
        workspace = WorkspaceConfig()
        first = camera_pose_on_sphere(workspace, 0.6, math.pi / 3, 0.0)  # sim_node's default camera
        np.testing.assert_allclose(pose_msg_to_matrix(poses[NAMESPACES[0]].pose), first, atol=1e-6)
        np.testing.assert_allclose(pose_msg_to_matrix(poses[NAMESPACES[1]].pose),
                                   turned_about_workspace(first, workspace, math.pi), atol=1e-6)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
        for proc in (infer, sim, refused):
            proc.stop()


def test_the_cell_refuses_extra_cameras_without_its_own_bringup(tmp_path: Path, ros_env: dict[str, str]) -> None:
    out = subprocess.run(["ros2", "run", "bayesgrasp_ros", "cell", "--rounds", "1", "--no-bringup",
                          "--extra-camera-azimuths", "3.0"], env=ros_env, cwd=tmp_path, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 2 and "set sim_node's extra_camera_azimuths_rad" in out.stderr, out.stderr


def test_one_cell_round_with_a_second_camera(tmp_path: Path, ros_env: dict[str, str]) -> None:
    """The main command's cell with --extra-camera-azimuths: sim_node renders both cameras, infer_node pools them
    for every grasp (each grasp line says so), and the summary records the setting."""
    out = subprocess.run(["ros2", "run", "bayesgrasp_ros", "cell", "--rounds", "1", "--seed", "1",
                          "--extra-camera-azimuths", "3.141592653589793", "--summary", str(tmp_path / "s.json")],
                         env=ros_env, cwd=tmp_path, capture_output=True, text=True, timeout=900)
    logs = tmp_path / "cell_logs"
    infer_log = (logs / "infer_node.log").read_text() if (logs / "infer_node.log").exists() else ""
    assert out.returncode == 0, out.stdout + out.stderr + infer_log[-2000:]
    assert "extra cameras ['/camera2/depth']" in infer_log, infer_log[-2000:]
    grasps = [line for line in out.stdout.splitlines() if line.strip().startswith("grasp ")]
    assert grasps and all("(2 of 2 cameras)" in line for line in grasps), out.stdout
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["extra_camera_azimuths_rad"] == [3.141592653589793] and summary["grasps"] == len(grasps)
