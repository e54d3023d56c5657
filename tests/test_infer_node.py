"""``ros2 run bayesgrasp_ros infer_node`` in its own process, fed real topics from this one: the grasp service on a
fixture frame, what it publishes, and bad input answered with a reason while the node keeps serving."""

from __future__ import annotations

import math
import os
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

import rclpy  # noqa: E402
from geometry_msgs.msg import PoseArray, PoseStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import CameraInfo, Image  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from builtin_interfaces.msg import Duration  # noqa: E402
from bayesgrasp_core.frames import matrix_to_quat_xyzw  # noqa: E402
from bayesgrasp_core.depth_scale import served_table_scale  # noqa: E402
from bayesgrasp_core.perception import CloudConfig, depth_to_cloud_S  # noqa: E402
from bayesgrasp_core.plan_types import SERVED_TABLE_SCALE, PlanConfig  # noqa: E402
from bayesgrasp_interfaces.srv import RequestGrasp  # noqa: E402
from bayesgrasp_ros.conversions import (  # noqa: E402
    depth_to_image,
    intrinsics_to_camera_info,
    msg_to_scored_grasp,
    seconds_to_duration,
)
from bayesgrasp_ros.qos import LATCHED, SENSOR  # noqa: E402
from helpers.answers import assert_best_is_served, assert_served_order  # noqa: E402
from helpers.nodes import wait_until  # noqa: E402

FIXTURE = np.load(Path(__file__).parent / "fixtures" / "scene_test_seed0.npz")
DEPTH = FIXTURE["depth_mm"].astype(np.float32) / 1000.0
SERVED_CLOUD = CloudConfig(table_scale=served_table_scale(SERVED_TABLE_SCALE, PlanConfig().table_height_m))
"""The cloud infer_node and segmentation_node cut by default (table_depth_scale)."""
WAIT_S = 60.0
SILENCE_S = 1.0
"""How long a silenced camera waits for the frames it already sent to land (5 of its periods)."""
STALE_RETRIES = 3
"""Requests Camera.request makes at most while the answers come from frames published before its last change."""


def _pose7(T: np.ndarray) -> str:
    values = list(T[:3, 3]) + list(matrix_to_quat_xyzw(T[:3, :3]))
    return "[" + ", ".join(f"{v:.9f}" for v in values) + "]"


def _start(extra: list[str]) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen(["ros2", "run", "bayesgrasp_ros", "infer_node", "--ros-args",
                             "-p", f"camera_pose_W:={_pose7(FIXTURE['T_WC'])}", *extra],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _stop(proc: subprocess.Popen) -> str:
    proc.terminate()
    try:
        out, _ = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out


class Camera:
    """A test-side camera: publishes whatever frame it is told to, at 5 Hz, from a background executor."""

    def __init__(self, service: str = "/bayesgrasp/request_grasp") -> None:
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.node = Node("fake_camera", context=self.context)
        self.image_pub = self.node.create_publisher(Image, "/camera/depth/image_raw", SENSOR)
        self.info_pub = self.node.create_publisher(CameraInfo, "/camera/depth/camera_info", SENSOR)
        self.latest: dict[str, object] = {}
        for topic, kind in (("/bayesgrasp/grasp", PoseStamped), ("/bayesgrasp/posterior_samples", PoseArray),
                            ("/bayesgrasp/markers", MarkerArray)):
            self.node.create_subscription(kind, topic, lambda m, t=topic: self.latest.__setitem__(t, m), LATCHED)
        self.client = self.node.create_client(RequestGrasp, service)
        self.depth: np.ndarray | None = DEPTH
        self.encoding = "32FC1"
        self.info_size = (DEPTH.shape[1], DEPTH.shape[0])
        self.published = 0
        self.changed_ns = 0
        self._published_cv = threading.Condition()
        self.node.create_timer(0.2, self._publish)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _publish(self) -> None:
        if self.depth is None:
            return
        header = Header(stamp=self.node.get_clock().now().to_msg(), frame_id="camera_depth_optical_frame")
        img = depth_to_image(self.depth, header, "32FC1")
        if self.encoding != "32FC1":
            img.encoding = self.encoding
        self.image_pub.publish(img)
        self.info_pub.publish(intrinsics_to_camera_info(FIXTURE["K"].astype(float), *self.info_size, header))
        with self._published_cv:
            self.published += 1
            self._published_cv.notify_all()

    def set(self, **changes: object) -> None:
        """Change what is published and return once two frames of the new kind have gone out, so that no frame of
        the old kind can arrive after a request made next (frames of one publisher arrive in order). Silenced
        (depth None), return once the frames already sent have had time to land: infer_node takes a frame when its
        callback has converted it, which under CI's load came after a request made at once."""
        for name, value in changes.items():
            setattr(self, name, value)
        self.changed_ns = self.node.get_clock().now().nanoseconds  # frames stamped later are of the new kind
        if self.depth is None:
            time.sleep(SILENCE_S)
            return
        with self._published_cv:
            target = self.published + 2
            assert self._published_cv.wait_for(lambda: self.published >= target, timeout=WAIT_S)

    def request(self, timeout_s: float = 20.0, num_samples: int = 64, map_only: bool = False) -> RequestGrasp.Response:
        """The node's answer; a grasp planned on a frame of the kind before the last set() (stamped before it: a
        frame that was still in flight when the node took the request, as under CI's load) is asked for again, at
        most STALE_RETRIES times."""
        for _ in range(STALE_RETRIES):
            resp = self._request_once(timeout_s, num_samples, map_only)
            stamp = resp.observation_stamp
            if not (resp.success and stamp.sec * 10 ** 9 + stamp.nanosec < self.changed_ns):
                break
        return resp

    def _request_once(self, timeout_s: float, num_samples: int, map_only: bool) -> RequestGrasp.Response:
        assert self.client.wait_for_service(timeout_sec=WAIT_S), "infer_node did not come up"
        event = threading.Event()
        future = self.client.call_async(RequestGrasp.Request(num_samples=num_samples, map_only=map_only,
                                                             timeout=seconds_to_duration(timeout_s), max_candidates=5))
        future.add_done_callback(lambda _: event.set())
        assert event.wait(WAIT_S + timeout_s), "no response"
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.thread.join(timeout=WAIT_S)  # no timer callback may still be publishing when the node goes
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture(scope="module")
def infer_node() -> Iterator[subprocess.Popen]:
    proc = _start([])
    try:
        yield proc
    finally:
        print(_stop(proc))


@pytest.fixture
def camera(infer_node: subprocess.Popen) -> Iterator[Camera]:
    cam = Camera()
    try:
        yield cam
    finally:
        cam.close()


def test_service_returns_a_grasp_on_the_fixture_scene(camera: Camera) -> None:
    resp = camera.request()
    assert resp.success, resp.message
    assert resp.message.startswith("ok:")
    assert 1 <= len(resp.candidates) <= 5
    assert_best_is_served(resp)
    assert_served_order(resp)  # the served choice's order: by success odds, then by score
    for c in resp.candidates:
        assert 0.0 <= c.approach_occupancy <= 1.0
        assert c.score == pytest.approx(c.log_posterior - PlanConfig().approach_weight * c.approach_occupancy, abs=1e-6)
    best = msg_to_scored_grasp(resp.best)
    assert resp.best.pose.header.frame_id == "workspace"
    truth, _ = depth_to_cloud_S(DEPTH, FIXTURE["mask"], FIXTURE["K"], FIXTURE["T_WC"], FIXTURE["T_WS"], SERVED_CLOUD)
    assert np.linalg.norm(truth[:, :2] - np.array(best.x_S[:2]), axis=1).min() < 0.015  # above an object
    assert best.log_posterior == pytest.approx(best.log_ratio + best.log_prior, abs=1e-4)
    # and what it published
    assert wait_until(lambda: all(t in camera.latest for t in (
        "/bayesgrasp/grasp", "/bayesgrasp/posterior_samples", "/bayesgrasp/markers")), WAIT_S)
    assert len(camera.latest["/bayesgrasp/posterior_samples"].poses) >= 64
    assert camera.latest["/bayesgrasp/grasp"].pose == resp.best.pose.pose
    assert len(camera.latest["/bayesgrasp/markers"].markers) >= 2


def test_bad_input_gets_a_reason_and_the_node_keeps_serving(camera: Camera) -> None:
    camera.set(encoding="rgb8")
    resp = camera.request(timeout_s=1.5)
    assert not resp.success and "unsupported depth encoding 'rgb8'" in resp.message
    camera.set(encoding="32FC1", info_size=(320, 240))
    resp = camera.request(timeout_s=1.5)
    assert not resp.success and "CameraInfo says 320x240" in resp.message
    camera.set(info_size=(DEPTH.shape[1], DEPTH.shape[0]))
    for bad in (np.full_like(DEPTH, np.nan), np.zeros_like(DEPTH), np.full_like(DEPTH, np.inf)):
        camera.set(depth=bad)  # no valid reading at all
        resp = camera.request(timeout_s=3.0)
        assert not resp.success and resp.message.startswith("no grasp: no object in the workspace"), resp.message
    camera.set(depth=None)  # the camera goes silent: only stale frames remain
    resp = camera.request(timeout_s=0.8)
    assert not resp.success and "no depth frame newer than the request" in resp.message and "old" in resp.message
    camera.set(depth=DEPTH)
    resp = camera.request()
    assert resp.success, resp.message  # still serving


def test_empty_workspace_is_no_grasp_not_an_error(camera: Camera) -> None:
    from sim_bridge.sim.geometry import CameraIntrinsics
    from sim_bridge.sim.world import NoiseConfig, SceneConfig, SimWorld

    with SimWorld() as world:
        world.new_scene(SceneConfig(num_objects=0), seed=0)
        empty = world.render_depth(CameraIntrinsics(), FIXTURE["T_WC"], NoiseConfig()).depth_m
    camera.set(depth=empty)
    resp = camera.request(timeout_s=3.0)
    assert not resp.success and "no object in the workspace" in resp.message, resp.message


@pytest.mark.parametrize("params, reason", [
    (["-p", "weights_dir:=/no/such/weights"], "configure failed: no /no/such/weights/configs.json"),
    (["-p", "approach_weight:=-1.0"], "configure failed: approach_weight must be finite and >= 0, got -1.0"),
    (["-p", "miss_weight:=-1.0"], "configure failed: miss_weight must be finite and >= 0, got -1.0"),
    (["-p", "approach_gate:=1.5"], "configure failed: approach_gate must lie in (0, 1) (None: no gate), got 1.5"),
    (["-p", "hidden_side_m:=-0.01"], "configure failed: hidden_side_m must be finite and >= 0 (0: off), got -0.01"),
    (["-p", "table_height_S_m:=.nan"], "configure failed: table_height_S_m must be finite"),
    (["-p", "choose_by:=best"],
     "configure failed: choose_by must be one of ('posterior', 'success_odds', 'success_odds_sampled', "
     "'success_odds_ascended'), got 'best'"),
    (["-p", "approach_weight:=100.0"], "configure failed: choose_by 'success_odds_sampled' ranks alone"),  # served
    (["-p", "choose_by:=posterior", "-p", "miss_weight:=-1.0"],
     "configure failed: miss_weight must be finite and >= 0, got -1.0"),
    (["-p", "extra_cameras:=['/camera2/depth']", "-p", "mask_topic:=/bayesgrasp/mask"],
     "configure failed: extra_cameras needs the depth input segmented here"),
    (["-p", "extra_cameras:=['/camera2/depth', '/camera2/depth/']"], "configure failed: extra_cameras names a camera "
     "twice"),
    (["-p", "extra_cameras:=['/camera/depth']"], "configure failed: extra_cameras names the first camera"),
    (["-p", "extra_cameras:=[1.5]"], "configure failed: parameter 'extra_cameras' needs a list of non-empty strings"),
    (["-p", "extra_camera_wait_s:=-1.0"], "configure failed: timeout_s must be > 0, max_frame_age_s and "
     "extra_camera_wait_s >= 0")])
def test_bad_parameters_fail_configure_with_the_reason(params: list[str], reason: str) -> None:
    proc = _start([*params, "-p", "service:=/bayesgrasp/unconfigured"])
    try:
        deadline = time.monotonic() + WAIT_S
        lines = []
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            lines.append(line)
            if "configure failed" in line:
                break
        assert any(reason in x for x in lines), lines
    finally:
        _stop(proc)


def test_segmentation_node_publishes_mask_and_object_cloud(camera: Camera) -> None:
    from bayesgrasp_ros.conversions import cloud_msg_to_points, image_to_mask

    proc = subprocess.Popen(["ros2", "run", "bayesgrasp_ros", "segmentation_node", "--ros-args",
                             "-p", f"camera_pose_W:={_pose7(FIXTURE['T_WC'])}"],
                            env=dict(os.environ, PYTHONUNBUFFERED="1"), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    got: dict[str, object] = {}
    from sensor_msgs.msg import PointCloud2

    camera.node.create_subscription(Image, "/bayesgrasp/mask", lambda m: got.__setitem__("mask", m), SENSOR)
    camera.node.create_subscription(PointCloud2, "/bayesgrasp/object_points", lambda m: got.__setitem__("cloud", m), SENSOR)
    try:
        assert wait_until(lambda: "mask" in got and "cloud" in got, WAIT_S), _stop(proc)
        mask = image_to_mask(got["mask"])
        iou = (mask & FIXTURE["mask"]).sum() / (mask | FIXTURE["mask"]).sum()
        assert iou > 0.6, iou
        points = cloud_msg_to_points(got["cloud"])
        assert points.shape == (2048, 3) and got["cloud"].header.frame_id == "workspace"
        truth, _ = depth_to_cloud_S(DEPTH, FIXTURE["mask"], FIXTURE["K"], FIXTURE["T_WC"], FIXTURE["T_WS"],
                                    SERVED_CLOUD)
        from scipy.spatial import cKDTree

        assert np.median(cKDTree(truth).query(points)[0]) < 0.005  # the cloud lies on the objects
    finally:
        _stop(proc)


def test_camera_pose_from_tf_static_and_map_only(camera: Camera) -> None:
    """Without camera_pose_W (and with no pose topic) the node answers "no camera pose" until /tf_static connects
    world to the image's frame (through an intermediate frame); then it plans as with the parameter. A map_only
    request returns the same MAP without posterior samples, with the per-stage times."""
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    from bayesgrasp_core.frames import invert_transform, make_transform, rot_z
    from bayesgrasp_ros.camera_pose import TF_STATIC_QOS

    proc = subprocess.Popen(["ros2", "run", "bayesgrasp_ros", "infer_node", "--ros-args", "-p", "camera_pose_topic:=''",
                             "-p", "service:=/tf_test/request_grasp", "-p", "grasp_topic:=/tf_test/grasp"],
                            env=dict(os.environ, PYTHONUNBUFFERED="1"), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    client = camera.node.create_client(RequestGrasp, "/tf_test/request_grasp")
    tf_pub = camera.node.create_publisher(TFMessage, "/tf_static", TF_STATIC_QOS)

    def call(**fields: object) -> RequestGrasp.Response:
        assert client.wait_for_service(timeout_sec=WAIT_S), "the second infer_node did not come up"
        event = threading.Event()
        future = client.call_async(RequestGrasp.Request(num_samples=64, max_candidates=5,
                                                        timeout=seconds_to_duration(20.0), **fields))
        future.add_done_callback(lambda _: event.set())
        assert event.wait(WAIT_S + 20.0), "no response"
        return future.result()

    def transform(T: np.ndarray, parent: str, child: str) -> TransformStamped:
        t = TransformStamped()
        t.header.frame_id, t.child_frame_id = parent, child
        t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = (float(v) for v in T[:3, 3])
        q = matrix_to_quat_xyzw(T[:3, :3])
        t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w = (
            float(v) for v in q)
        return t

    try:
        resp = call()
        assert not resp.success and "no camera pose for frame 'camera_depth_optical_frame'" in resp.message
        T_W_mount = make_transform(rot_z(0.3), np.array([0.1, -0.2, 0.5]))
        T_mount_C = invert_transform(T_W_mount) @ FIXTURE["T_WC"]
        tf_pub.publish(TFMessage(transforms=[transform(T_W_mount, "world", "camera_mount"),
                                             transform(T_mount_C, "camera_mount", "camera_depth_optical_frame")]))
        deadline = time.monotonic() + WAIT_S  # /tf_static reaches the node asynchronously
        with_tf = call()
        while not with_tf.success and "no camera pose" in with_tf.message and time.monotonic() < deadline:
            time.sleep(0.2)
            with_tf = call()
        with_parameter = camera.request()
        assert with_tf.success and with_parameter.success, (with_tf.message, with_parameter.message)
        a, b = msg_to_scored_grasp(with_tf.best), msg_to_scored_grasp(with_parameter.best)
        assert np.allclose(a.x_S, b.x_S, atol=2e-3) and abs(a.log_posterior - b.log_posterior) < 0.05
        fast = call(map_only=True)
        assert fast.success and "0 samples" in fast.message, fast.message
        stages = dict(zip(fast.stage_names, fast.stage_ms))
        assert {"wait_for_frame", "cloud", "encoding", "prior_sampling", "map", "plan_total"} <= set(stages)
        assert stages["posterior_sampling"] < stages["map"]  # none drawn
    finally:
        print(_stop(proc))


def test_cloud_input_shared_plans_and_frame_age(camera: Camera) -> None:
    """infer_node on an object cloud topic (no depth; the camera's pose as camera_pose_W, since the shipped weights
    read the view the cloud was seen from): a grasp on the fixture's cloud; requests sent at once share one plan (the
    answers name the same frame); a request with max_frame_age is answered on the newest frame; an empty cloud is "no
    object"; a negative max_frame_age is refused with the reason."""
    from bayesgrasp_interfaces.srv import RequestGrasp as Srv
    from bayesgrasp_ros.conversions import points_to_cloud_msg
    from sensor_msgs.msg import PointCloud2

    proc = subprocess.Popen(["ros2", "run", "bayesgrasp_ros", "infer_node", "--ros-args",
                             "-p", "cloud_topic:=/cloud_test/object_points", "-p", "service:=/cloud_test/request_grasp",
                             "-p", "grasp_topic:=/cloud_test/grasp",
                             "-p", f"camera_pose_W:={_pose7(FIXTURE['T_WC'])}"],
                            env=dict(os.environ, PYTHONUNBUFFERED="1"), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    truth, _ = depth_to_cloud_S(DEPTH, FIXTURE["mask"], FIXTURE["K"], FIXTURE["T_WC"], FIXTURE["T_WS"])
    state = {"points": truth}
    pub = camera.node.create_publisher(PointCloud2, "/cloud_test/object_points", SENSOR)
    camera.node.create_timer(0.2, lambda: pub.publish(points_to_cloud_msg(state["points"], Header(
        stamp=camera.node.get_clock().now().to_msg(), frame_id="workspace"))))
    client = camera.node.create_client(Srv, "/cloud_test/request_grasp")

    def send(**fields: object):  # noqa: ANN202 - (event, future)
        event = threading.Event()
        future = client.call_async(Srv.Request(timeout=seconds_to_duration(20.0), **fields))
        future.add_done_callback(lambda _: event.set())
        return event, future

    def call(**fields: object) -> Srv.Response:
        event, future = send(**fields)
        assert event.wait(WAIT_S), "no response"
        return future.result()

    try:
        assert client.wait_for_service(timeout_sec=WAIT_S), "the cloud infer_node did not come up"
        first = call(map_only=True)
        assert first.success, first.message
        assert 0.0 <= first.best.pose.pose.position.z <= 0.3 and first.best.pose.header.frame_id == "workspace"
        pending = [send(map_only=True) for _ in range(4)]
        answers = []
        for event, future in pending:
            assert event.wait(WAIT_S), "no response"
            answers.append(future.result())
        assert all(a.success for a in answers), [a.message for a in answers]
        assert sum(a.shared_plan for a in answers) >= 1, [a.message for a in answers]
        by_frame: dict[tuple[int, int], set[bool]] = {}
        for a in answers:
            by_frame.setdefault((a.observation_stamp.sec, a.observation_stamp.nanosec), set()).add(a.shared_plan)
        assert any(True in shared for shared in by_frame.values())
        recent = call(map_only=True, max_frame_age=seconds_to_duration(10.0))
        assert recent.success, recent.message
        refused = call(map_only=True, max_frame_age=Duration(sec=-1))
        assert not refused.success and "max_frame_age" in refused.message
        state["points"] = np.zeros((0, 3), dtype=np.float32)
        time.sleep(0.5)
        empty = call(map_only=True)
        assert not empty.success and "no object in the workspace" in empty.message, empty.message
    finally:
        print(_stop(proc))


def test_hidden_side_m_serves_the_first_candidate_free_of_the_cloud_continued_behind_itself() -> None:
    """With hidden_side_m > 0 the answer's free candidates come first (checked here against the same frame's object
    cloud continued behind itself), and best is the first of them."""
    from bayesgrasp_core.approach import HiddenSide, UnseenSideCheck
    from bayesgrasp_core.frames import camera_centre_S
    from bayesgrasp_core.posterior import GraspModels

    service = "/bayesgrasp/request_grasp_hidden_side"
    proc = _start(["-p", "hidden_side_m:=0.03", "-p", "choose_by:=posterior", "-p", f"service:={service}"])
    cam = Camera(service)
    try:
        resp = cam.request(num_samples=64)
    finally:
        cam.close()
        out = _stop(proc)
    assert resp.success, (resp.message, out)
    assert resp.best == resp.candidates[0]
    mask = GraspModels.load().segmenter.mask(DEPTH)
    points_S, _ = depth_to_cloud_S(DEPTH, mask, FIXTURE["K"], FIXTURE["T_WC"], FIXTURE["T_WS"], SERVED_CLOUD)
    check = UnseenSideCheck.of_cloud(points_S, camera_centre_S(FIXTURE["T_WC"], FIXTURE["T_WS"]),
                                     PlanConfig().table_height_m, HiddenSide(depth_m=0.03))
    grasps = [msg_to_scored_grasp(c) for c in resp.candidates]
    blocked = check.blocked(np.array([[*g.x_S, np.cos(g.yaw_rad), np.sin(g.yaw_rad)] for g in grasps])).tolist()
    assert blocked == sorted(blocked), blocked  # the free ones first
    assert not all(blocked), "the fixture scene should leave a candidate free"


def test_table_depth_scale_serves_the_plan_on_the_cloud_with_the_frames_scale_undone() -> None:
    """With table_depth_scale (served by default) the node's MAP is plan()'s on the same frame with
    CloudConfig.table_scale, and the frame's (noisy) scale moves it from the raw cloud's; table_depth_scale false
    serves the raw cloud's."""
    from bayesgrasp_core.depth_scale import table_depth_scale
    from bayesgrasp_core.posterior import GraspModels, plan

    assert SERVED_TABLE_SCALE and SERVED_CLOUD.table_scale is not None
    served = {}
    for on in (True, False):
        service = f"/bayesgrasp/request_grasp_table_scale_{str(on).lower()}"
        extra = [] if on else ["-p", "table_depth_scale:=false"]  # on: the node's default
        proc = _start(["-p", "choose_by:=posterior", "-p", f"service:={service}", *extra])
        cam = Camera(service)
        try:
            resp = cam.request(map_only=True)
        finally:
            cam.close()
            out = _stop(proc)
        assert resp.success, (resp.message, out)
        served[on] = np.asarray(msg_to_scored_grasp(resp.best).x_S)
    models = GraspModels.load()
    args = (DEPTH, FIXTURE["K"], FIXTURE["T_WC"], FIXTURE["T_WS"], models)
    scale = table_depth_scale(DEPTH, models.segmenter.mask(DEPTH), *args[1:4])
    assert abs(scale - 1.0) > 1e-3, scale  # the fixture's frame has a scale error to undo
    undone = plan(*args, PlanConfig(posterior_chains=0, cloud=SERVED_CLOUD))
    raw = plan(*args, PlanConfig(posterior_chains=0))
    assert np.allclose(served[True], undone.h_map[:3], atol=1e-3)  # the node's one torch thread: rounding apart
    assert np.allclose(served[False], raw.h_map[:3], atol=1e-3)
    assert np.linalg.norm(served[True] - served[False]) > 0.01  # on this frame the raw cloud's MAP is elsewhere


def test_choose_by_success_odds_serves_the_candidate_of_highest_odds() -> None:
    """With choose_by success_odds_sampled (served by default) the MAP ascent's end points and the plan's samples lead
    the answer by their success probability, with success_odds the end points alone, and best is the first: the
    candidate plan() chooses by the same rule on the same frame; with choose_by posterior (the paper's) best is the
    MAP and the candidates go by score."""
    from bayesgrasp_core.candidates import ranked_rows, success_odds_choice
    from bayesgrasp_core.posterior import GraspModels, plan

    answers = {}
    for choice in ("success_odds_sampled", "success_odds", "posterior"):
        service = f"/bayesgrasp/request_grasp_{choice}"
        proc = _start(["-p", f"choose_by:={choice}", "-p", f"service:={service}"])
        cam = Camera(service)
        try:
            answers[choice] = cam.request(map_only=True)
        finally:
            cam.close()
            out = _stop(proc)
        assert answers[choice].success, (answers[choice].message, out)
        assert_best_is_served(answers[choice], choice)
        assert_served_order(answers[choice], choice)
    models = GraspModels.load()
    odds = answers["success_odds"]
    assert 0.0 < odds.best.success_probability < 1.0
    result = plan(DEPTH, FIXTURE["K"], FIXTURE["T_WC"], FIXTURE["T_WS"], models,
                  PlanConfig(posterior_chains=0, choose_by="success_odds", cloud=SERVED_CLOUD))
    chosen = result.map_modes[success_odds_choice(result)]
    assert np.allclose(msg_to_scored_grasp(odds.best).x_S, chosen[:3], atol=1e-4)
    paper = msg_to_scored_grasp(answers["posterior"].best)
    assert np.allclose(paper.x_S, result.h_map[:3], atol=1e-4)  # the same plan's MAP
    sampled = plan(DEPTH, FIXTURE["K"], FIXTURE["T_WC"], FIXTURE["T_WS"], models,
                   PlanConfig(posterior_chains=0, choose_by="success_odds_sampled", cloud=SERVED_CLOUD))
    best, _ = ranked_rows(sampled, 10)
    served = answers["success_odds_sampled"].best
    assert np.allclose(msg_to_scored_grasp(served).x_S, best.h[:3], atol=1e-4)
    assert served.success_probability >= odds.best.success_probability - 1e-6  # more candidates, odds no lower
