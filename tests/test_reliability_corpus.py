"""Issue 12's hand-written corpus of malformed inputs, one regression test per numbered item: each input that
stopped or stalled a node is sent to the node in its own process, which must answer or log the reason, stay alive
and still serve a valid request."""

from __future__ import annotations

import math
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

from builtin_interfaces.msg import Duration  # noqa: E402
from geometry_msgs.msg import Pose, PoseStamped, Quaternion, TransformStamped  # noqa: E402
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from bayesgrasp_interfaces.msg import GraspCandidate  # noqa: E402
from bayesgrasp_interfaces.srv import ExecuteGrasp, NewScene, RequestGrasp, SceneStatus  # noqa: E402
from bayesgrasp_ros.conversions import (  # noqa: E402
    ScoredGrasp,
    intrinsics_to_camera_info,
    matrix_to_pose,
    scored_grasp_to_msg,
    seconds_to_duration,
)
from bayesgrasp_ros.qos import LATCHED, SENSOR  # noqa: E402
from helpers.answers import assert_best_is_served, assert_served_order, map_log_posterior  # noqa: E402
from helpers.nodes import (  # noqa: E402
    ARM_JOINTS,
    CAMERA_FRAME,
    FIXTURE,
    FIXTURE_CAMERA_POSE,
    PANDA_READY_Q,
    UP_S,
    FixtureCamera,
    JointStatePublisher,
    NodeProcess,
    Probe,
    wait_until,
)

GOOD_GRASP = ScoredGrasp((0.15, 0.15, 0.08), 0.3, 0.08, 0.0, 0.0, 0.0)
IMMEDIATE_S = 3.0
"""An out-of-range request is answered within this (it waits for nothing; a plan takes longer here)."""
STOPPED_S = 5.0
"""An executable has stopped on the first signal within this: its clean-up gets ``SHUTDOWN_GRACE_S`` (1 s) and
``ros2 run`` exits after it; the rest is margin for a loaded 2-core machine (a CI run once measured 2.5 s for
planner_node). A node that waited for a second signal or for its callbacks would be killed at 10 s."""


def _candidate(orientation: tuple[float, float, float, float] | None = None) -> GraspCandidate:
    cand = scored_grasp_to_msg(GOOD_GRASP, Header(frame_id="workspace"))
    if orientation is not None:
        cand.pose.pose.orientation = Quaternion(x=orientation[0], y=orientation[1], z=orientation[2], w=orientation[3])
    return cand


@pytest.fixture(scope="module")
def probe():
    p = Probe()
    yield p
    p.close()


@pytest.fixture(scope="module")
def planner(probe):
    JointStatePublisher(probe)
    proc = NodeProcess("bayesgrasp_ros", "planner_node")
    client = probe.node.create_client(ExecuteGrasp, "/bayesgrasp/execute_grasp")
    probe.handshake(client, ExecuteGrasp.Request(candidates=[_candidate((0.0, 0.0, 0.0, 1.0))], execute=False))
    yield proc, client
    proc.stop()
    print(proc.output())


def _planner_serves(probe, client) -> None:
    answer = probe.call(client, ExecuteGrasp.Request(candidates=[_candidate()], execute=False), 60.0)
    assert answer is not None and answer.success, answer and answer.message


def test_item1_planner_answers_a_non_top_down_orientation(probe, planner):
    proc, client = planner
    for q in ((0.0, 0.0, 0.0, 1.0), (1.0, 1.0, 1.0, 1.0), (0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0)):
        answer = probe.call(client, ExecuteGrasp.Request(candidates=[_candidate(q)], execute=False), 30.0)
        assert answer is not None, f"no answer for orientation {q}"
        assert not answer.success and answer.chosen == -1
        assert "candidate 0" in answer.message and ("top-down" in answer.message or "orientation" in answer.message)
        assert proc.alive(), proc.output()
    _planner_serves(probe, client)


def test_item2_planner_drops_a_cloud_without_xyz_fields(probe, planner):
    proc, client = planner
    pub = probe.node.create_publisher(PointCloud2, "/bayesgrasp/object_points", SENSOR)
    bad = [PointCloud2(header=Header(frame_id="workspace"), height=1, width=2, point_step=8, row_step=16,
                       fields=[PointField(name="a", offset=0, datatype=PointField.FLOAT32, count=1)], data=bytes(16)),
           PointCloud2(header=Header(frame_id="workspace"), height=1, width=3, point_step=0, row_step=0,
                       fields=[PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                               for i, n in enumerate("xyz")], data=bytes(7))]
    wait_until(lambda: pub.get_subscription_count() > 0, 30.0)

    def sent_and_logged() -> bool:  # best effort: sent again until the first one is through
        for msg in bad:
            pub.publish(msg)
        return proc.output().count("cloud dropped") >= 1
    assert wait_until(sent_and_logged, 20.0), proc.output()
    assert proc.alive(), proc.output()
    _planner_serves(probe, client)


@pytest.fixture(scope="module")
def infer(probe):
    FixtureCamera(probe)
    proc = NodeProcess("bayesgrasp_ros", "infer_node", ros_args=["-p", f"camera_pose_W:={FIXTURE_CAMERA_POSE}"])
    client = probe.node.create_client(RequestGrasp, "/bayesgrasp/request_grasp")
    probe.handshake(client, RequestGrasp.Request(num_samples=4294967295), within_s=UP_S)
    yield proc, client
    proc.stop()
    print(proc.output())


def test_item3_infer_bounds_every_request_field(probe, infer):
    proc, client = infer
    cases = [(RequestGrasp.Request(num_samples=4294967295), "max_num_samples"),
             (RequestGrasp.Request(max_candidates=4294967295), "max_candidates_limit"),
             (RequestGrasp.Request(timeout=Duration(sec=-1)), "negative"),
             (RequestGrasp.Request(timeout=Duration(sec=2147483647)), "max_timeout_s")]
    assert client.wait_for_service(timeout_sec=90.0)
    for request, limit in cases:
        t0 = time.monotonic()
        answer = probe.call(client, request, 30.0)
        assert answer is not None and time.monotonic() - t0 < IMMEDIATE_S, f"not answered at once: {limit}"
        assert not answer.success and limit in answer.message, answer.message
    assert proc.alive(), proc.output()
    answer = probe.call(client, RequestGrasp.Request(map_only=True, timeout=seconds_to_duration(20.0)), 60.0)
    assert answer is not None and answer.success, answer and answer.message


def test_item9_best_is_the_first_ranked_and_candidates_are_unique(probe, infer):
    """best is the first of the candidates (ranked by score: log posterior - approach_weight x approach occupancy)
    or, with the served approach_weight 0, the MAP; the MAP is among them, and each grasp is listed once."""
    _, client = infer
    for map_only in (True, False):
        answer = probe.call(client, RequestGrasp.Request(map_only=map_only, num_samples=64, max_candidates=10,
                                                         timeout=seconds_to_duration(30.0)), 90.0)
        assert answer is not None and answer.success, answer and answer.message
        map_lp = map_log_posterior(answer)
        assert_best_is_served(answer)
        assert any(c.log_posterior == pytest.approx(map_lp, abs=0.006) for c in answer.candidates)
        keys = [(round(c.pose.pose.position.x, 4), round(c.pose.pose.position.y, 4), round(c.pose.pose.position.z, 4),
                 round(c.yaw, 3)) for c in answer.candidates]
        assert len(set(keys)) == len(keys), f"duplicate candidates: {keys}"
        assert_served_order(answer)


def test_item6_infer_refuses_an_image_beyond_max_image_pixels(probe, infer):
    proc, client = infer
    big = Image(header=Header(frame_id=CAMERA_FRAME), height=3000, width=4000, encoding="32FC1", step=16000,
                data=np.full((3000, 4000), 0.5, dtype="<f4").tobytes())
    K = np.array([[3000.0, 0, 2000.0], [0, 3000.0, 1500.0], [0, 0, 1]])
    image_pub = probe.node.create_publisher(Image, "/camera/depth/image_raw", SENSOR)
    info_pub = probe.node.create_publisher(CameraInfo, "/camera/depth/camera_info", SENSOR)
    wait_until(lambda: image_pub.get_subscription_count() > 0, 30.0)
    for _ in range(3):
        big.header.stamp = probe.node.get_clock().now().to_msg()
        info_pub.publish(intrinsics_to_camera_info(K, 4000, 3000, big.header))
        image_pub.publish(big)
        time.sleep(0.3)
    assert wait_until(lambda: "max_image_pixels" in proc.output(), 20.0), proc.output()[-3000:]
    assert proc.alive()


@pytest.mark.parametrize("source", ["pose_topic", "tf_static"])
def test_item5_invalid_latched_camera_pose_is_rejected(probe, source):
    """A NaN position or a zero quaternion, latched before the nodes start: both keep running, say why, and use the
    next valid pose."""
    bad = Pose()
    bad.position.x = math.nan
    bad.orientation = Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)
    good = matrix_to_pose(FIXTURE["T_WC"])
    if source == "pose_topic":
        pub = probe.node.create_publisher(PoseStamped, "/camera/depth/pose", LATCHED)
        make = lambda p: PoseStamped(header=Header(frame_id="world"), pose=p)  # noqa: E731
    else:
        from tf2_msgs.msg import TFMessage
        from bayesgrasp_ros.camera_pose import TF_STATIC_QOS
        from geometry_msgs.msg import Transform, Vector3

        pub = probe.node.create_publisher(TFMessage, "/tf_static", TF_STATIC_QOS)

        def make(p: Pose) -> TFMessage:
            t = Transform(translation=Vector3(x=p.position.x, y=p.position.y, z=p.position.z), rotation=p.orientation)
            return TFMessage(transforms=[TransformStamped(header=Header(frame_id="world"), child_frame_id=CAMERA_FRAME,
                                                          transform=t)])
    pub.publish(make(bad))
    camera = FixtureCamera(probe)
    procs = [NodeProcess("bayesgrasp_ros", "infer_node", ros_args=["-p", "service:=/item5/request_grasp"]),
             NodeProcess("bayesgrasp_ros", "segmentation_node")]
    try:
        client = probe.node.create_client(RequestGrasp, "/item5/request_grasp")
        assert client.wait_for_service(timeout_sec=90.0)
        for proc in procs:
            assert wait_until(lambda: "camera pose rejected" in proc.output(), 60.0), proc.output()
        answer = probe.call(client, RequestGrasp.Request(map_only=True, timeout=seconds_to_duration(3.0)), 30.0)
        assert answer is not None and not answer.success and "no camera pose" in answer.message
        pub.publish(make(good))
        answer = probe.call(client, RequestGrasp.Request(map_only=True, timeout=seconds_to_duration(20.0)), 60.0)
        assert answer is not None and answer.success, answer and answer.message
        assert all(p.alive() for p in procs), [p.output() for p in procs]
    finally:
        camera.enabled = False
        probe.node.destroy_timer(camera.timer)
        probe.node.destroy_publisher(pub)
        for p in procs:
            p.stop()


ISOLATED_SIM = ["-p", "image_topic:=/item4/image", "-p", "camera_info_topic:=/item4/camera_info",
                "-p", "camera_pose_topic:=/item4/pose", "-p", "camera_frame:=item4_camera"]
"""sim_node's camera outputs away from the fixture camera's topics and frame (the module's infer_node uses those)."""


def _sim_trajectory(duration_s: float, q: list[float]) -> JointTrajectory:
    ns = int(duration_s * 1e9)
    return JointTrajectory(joint_names=ARM_JOINTS, points=[JointTrajectoryPoint(
        positions=q, time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9))])


def test_item4_and_item8_sim_node_trajectories_do_not_block_and_ints_are_floats(probe):
    from sensor_msgs.msg import JointState

    proc = NodeProcess("sim_bridge", "sim_node", ros_args=["-p", "fx:=605", "-p", "camera_rate_hz:=5",
                                                           "-p", "num_objects:=1", "-p", "max_trajectory_duration_s:=4000",
                                                           "-p", "joint_states_topic:=/item4/joint_states",
                                                           *ISOLATED_SIM])
    try:
        probe.record(CameraInfo, "/item4/camera_info", SENSOR)
        probe.record(JointState, "/item4/joint_states")
        status = probe.node.create_client(SceneStatus, "/sim/scene_status")
        scene = probe.node.create_client(NewScene, "/sim/new_scene")
        assert wait_until(lambda: "/item4/camera_info" in probe.latest, 90.0), proc.output()
        assert probe.latest["/item4/camera_info"].k[0] == 605.0  # item 8: an integer for a float parameter
        pub = probe.node.create_publisher(JointTrajectory, "/panda_arm_controller/joint_trajectory", 10)
        wait_until(lambda: pub.get_subscription_count() > 0, 30.0)
        pub.publish(_sim_trajectory(2**31 - 1, PANDA_READY_Q))  # item 4: would allocate TiBs
        assert wait_until(lambda: "max_trajectory_duration_s" in proc.output(), 10.0), proc.output()
        assert proc.alive()
        far = list(PANDA_READY_Q)
        far[0] += 0.5
        pub.publish(_sim_trajectory(3600.0, far))  # valid, an hour long: the node must keep serving meanwhile
        time.sleep(1.0)
        frames = probe.counts.get("/item4/camera_info", 0)
        t0 = time.monotonic()
        assert probe.call(status, SceneStatus.Request(), 5.0) is not None
        assert time.monotonic() - t0 < 1.0
        assert wait_until(lambda: probe.counts.get("/item4/camera_info", 0) >= frames + 5, 3.0)
        target = list(PANDA_READY_Q)
        target[0] -= 0.3
        pub.publish(_sim_trajectory(2.0, target))  # preempts the hour-long one
        assert wait_until(lambda: abs(probe.latest["/item4/joint_states"].position[0] - target[0]) < 0.01, 20.0)
        answer = probe.call(scene, NewScene.Request(seed=1, num_objects=1), 30.0)
        assert answer is not None and answer.success
        assert proc.alive(), proc.output()
    finally:
        code, _ = proc.stop()
        print(proc.output())


EXECUTABLES = [
    ("bayesgrasp_ros", "infer_node", [], "active: serving"),
    ("bayesgrasp_ros", "segmentation_node", [], None),
    ("bayesgrasp_ros", "planner_node", [], None),
    ("sim_bridge", "sim_node", ["-p", "num_objects:=1", *ISOLATED_SIM], "scene with"),
]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_item7_every_executable_stops_on_the_first_signal(sig):
    bag = Path(__file__).parent / "fixtures" / "bags" / "sim_seed3"
    out = Path(tempfile.mkdtemp()) / "rec"
    procs = [(NodeProcess(pkg, exe, ros_args=args or None), ready) for pkg, exe, args, ready in EXECUTABLES]
    procs.append((NodeProcess("bayesgrasp_ros", "play_bag", "--bag", str(bag), "--loop", "0", "--period", "0.2",
                              "--restamp"), None))
    procs.append((NodeProcess("bayesgrasp_ros", "record_bag", "--out", str(out), "--frames", "100000"), None))
    try:
        time.sleep(5.0)
        for proc, ready in procs:
            if ready:
                assert proc.wait_for_output(ready), proc.output()
        time.sleep(3.0)
        failures = []
        for proc, _ in procs:
            assert proc.alive(), f"{proc.name} exited early: {proc.output()}"
            code, elapsed = proc.stop(sig, timeout_s=10.0)
            text = proc.output()
            if code is None or elapsed > STOPPED_S or "Traceback" in text or "RCLError" in text:
                failures.append(f"{proc.name}: code {code} after {elapsed:.1f} s\n{text[-1500:]}")
        assert not failures, "\n".join(failures)
    finally:
        for proc, _ in procs:
            proc.kill()


def test_item9_record_bag_writes_exactly_the_frames_asked(probe):
    from rosbags.rosbag2 import Reader

    camera = FixtureCamera(probe, rate_hz=10.0)
    try:
        for frames in (3, 4):
            out = Path(tempfile.mkdtemp()) / f"rec{frames}"
            proc = subprocess.run(["ros2", "run", "bayesgrasp_ros", "record_bag", "--out", str(out), "--frames",
                                   str(frames), "--duration", "60"], capture_output=True, text=True, timeout=120)
            assert proc.returncode == 0, proc.stdout + proc.stderr
            with Reader(out) as reader:
                counts = {}
                for conn, _, _ in reader.messages():
                    counts[conn.topic] = counts.get(conn.topic, 0) + 1
            assert counts.get("/camera/depth/image_raw") == frames, counts
            assert counts.get("/camera/depth/camera_info") == frames, counts
    finally:
        camera.enabled = False
        probe.node.destroy_timer(camera.timer)


def test_lifecycle_deactivate_answers_pending_requests(probe):
    """Requests waiting for a frame when infer_node is deactivated are answered at once with the reason; after
    activate the node serves again."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    proc = NodeProcess("bayesgrasp_ros", "infer_node", ros_args=[
        "-p", f"camera_pose_W:={FIXTURE_CAMERA_POSE}", "-p", "service:=/lifecycle/request_grasp",
        "-p", "image_topic:=/lifecycle/image", "-p", "camera_info_topic:=/lifecycle/camera_info",
        "-r", "__node:=lifecycle_infer"])
    try:
        client = probe.node.create_client(RequestGrasp, "/lifecycle/request_grasp")
        change = probe.node.create_client(ChangeState, "/lifecycle_infer/change_state")
        assert client.wait_for_service(timeout_sec=90.0), proc.output()
        futures = [client.call_async(RequestGrasp.Request(map_only=True, timeout=seconds_to_duration(30.0)))
                   for _ in range(4)]  # no camera on these topics: they wait
        time.sleep(1.0)
        t0 = time.monotonic()
        done = probe.call(change, ChangeState.Request(transition=Transition(id=Transition.TRANSITION_DEACTIVATE)))
        assert done is not None and done.success
        assert wait_until(lambda: all(f.done() for f in futures), 3.0), "pending requests not answered"
        assert time.monotonic() - t0 < 3.0
        for f in futures:
            assert not f.result().success and "deactivated" in f.result().message, f.result().message
        done = probe.call(change, ChangeState.Request(transition=Transition(id=Transition.TRANSITION_ACTIVATE)))
        assert done is not None and done.success
        answer = probe.call(client, RequestGrasp.Request(map_only=True, timeout=seconds_to_duration(1.0)), 30.0)
        assert answer is not None and not answer.success and "no depth frame" in answer.message
        assert proc.alive()
    finally:
        proc.stop()
