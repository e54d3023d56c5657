"""Fuzz every input of every node: the four nodes run as processes (sim_node, segmentation_node, infer_node on its
masks, planner_node); Hypothesis draws messages for each topic they subscribe to and requests for each service they
serve from the message definitions (tests/helpers/msg_strategies.py: random fields with their extremes, NaN/inf,
empty and long arrays, odd encodings and frame ids, timestamps at both ends; and valid messages with 1-3 fields
replaced). After each batch (one test = one input) every node must be alive and answer a valid request correctly.

The actions are fuzzed the same way (issue 14): FollowJointTrajectory and GripperCommand goals to sim_node,
ExecuteGrasp goals to planner_node. Every goal must get its response (accepted or rejected) within
``ACTION_ANSWER_S``; an accepted one must end by itself within ``ACTION_RUN_S`` or, canceled then (some at once),
within ``ACTION_ANSWER_S`` after the cancel. /tf (the TF buffer of infer_node's and segmentation_node's camera pose)
gets short sequences of messages with odd and looping frames, non-finite and huge translations, zero / NaN / non-unit
quaternions and stamps out of order, far in the past, far in the future and at the integer extremes.

Bounded and seeded: ``derandomize=True`` (the same examples every run), ``BAYESGRASP_FUZZ_EXAMPLES`` examples per
strategy (default 25); a longer run: ``BAYESGRASP_FUZZ_EXAMPLES=500 scripts/run_tests.sh tests/test_fuzz_nodes.py``.
"""

from __future__ import annotations

import copy
import json
import os
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

from hypothesis import HealthCheck, given, seed, settings, strategies as st  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from sensor_msgs.msg import CameraInfo, Image, JointState, PointCloud2  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

from control_msgs.action import FollowJointTrajectory, GripperCommand  # noqa: E402
from control_msgs.msg import GripperCommand as GripperCommandMsg  # noqa: E402

from bayesgrasp_core.perception import depth_to_cloud_S  # noqa: E402
from bayesgrasp_interfaces.action import ExecuteGrasp as ExecuteGraspAction  # noqa: E402
from bayesgrasp_interfaces.srv import ExecuteGrasp, NewScene, RequestGrasp, SceneStatus  # noqa: E402
from bayesgrasp_ros.camera_pose import TF_QOS, TF_STATIC_QOS  # noqa: E402
from bayesgrasp_ros.controller_clients import RaceFreeActionClient  # noqa: E402
from bayesgrasp_ros.conversions import (  # noqa: E402
    ScoredGrasp,
    depth_to_image,
    intrinsics_to_camera_info,
    mask_to_image,
    matrix_to_pose,
    msg_to_scored_grasp,
    points_to_cloud_msg,
    scored_grasp_to_msg,
    seconds_to_duration,
)
from bayesgrasp_ros.qos import COMMANDS, LATCHED, SENSOR  # noqa: E402
from helpers.msg_strategies import (  # noqa: E402
    goals,
    gripper_goals,
    messages,
    mutations,
    tf_sequences,
    trajectory_goals,
)
from helpers.nodes import (  # noqa: E402
    ARM_JOINTS,
    CAMERA_FRAME,
    FINGER_JOINTS,
    FIXTURE,
    FIXTURE_DEPTH,
    PANDA_READY_Q,
    FixtureCamera,
    NodeProcess,
    Probe,
    wait_until,
)

EXAMPLES = int(os.environ.get("BAYESGRASP_FUZZ_EXAMPLES", "25"))
FUZZ = settings(max_examples=EXAMPLES, derandomize=True, deadline=None, database=None,
                suppress_health_check=list(HealthCheck))
SERVICE_ANSWER_S = 30.0
"""A fuzzed request must be answered within this (the nodes bound every wait below it)."""
STATS = Path(os.environ.get("BAYESGRASP_FUZZ_STATS", "")) if os.environ.get("BAYESGRASP_FUZZ_STATS") else None
GOOD = ScoredGrasp((0.15, 0.15, 0.08), 0.3, 0.08, 0.0, 0.0, 0.0)
ON_FIXTURE_XY_M = 0.02
"""A healthy infer_node's grasp on the fixture frame lies over the fixture's object: its TCP's xy within this of the
object's observed points (a corrupted camera pose, e.g. a loop in the TF tree, puts it elsewhere or finds nothing)."""


class Cluster:
    """The four nodes, the probe, the fixture camera and the valid messages mutations start from."""

    def __init__(self) -> None:
        self.probe = Probe("fuzz_probe")
        node = self.probe.node
        self.pose_pub = node.create_publisher(PoseStamped, "/camera/depth/pose", LATCHED)
        self.tf_pub = node.create_publisher(TFMessage, "/tf_static", TF_STATIC_QOS)
        self.good_pose = PoseStamped(header=Header(frame_id="world"), pose=matrix_to_pose(FIXTURE["T_WC"]))
        self.pose_pub.publish(self.good_pose)
        self.camera = FixtureCamera(self.probe)
        self.probe.record(Image, "/bayesgrasp/mask", SENSOR)
        self.probe.record(Image, "/fuzz_sim/image", SENSOR)
        self.sim = NodeProcess("sim_bridge", "sim_node", ros_args=[
            "-p", "num_objects:=1", "-p", "camera_rate_hz:=2.0", "-p", "image_topic:=/fuzz_sim/image",
            "-p", "camera_info_topic:=/fuzz_sim/camera_info", "-p", "camera_pose_topic:=/fuzz_sim/pose",
            "-p", "camera_frame:=fuzz_sim_camera", "-p", "max_trajectory_duration_s:=30.0"])
        self.seg = NodeProcess("bayesgrasp_ros", "segmentation_node")
        self.infer = NodeProcess("bayesgrasp_ros", "infer_node", ros_args=[
            "-p", "mask_topic:=/bayesgrasp/mask", "-p", "max_num_samples:=128", "-p", "max_timeout_s:=5.0",
            "-p", "max_candidates_limit:=20"])
        self.planner = NodeProcess("bayesgrasp_ros", "planner_node", ros_args=["-p", "motion_timeout_s:=5.0"])
        self.procs = [self.sim, self.seg, self.infer, self.planner]
        self.clients = {
            "request_grasp": node.create_client(RequestGrasp, "/bayesgrasp/request_grasp"),
            "execute_grasp": node.create_client(ExecuteGrasp, "/bayesgrasp/execute_grasp"),
            "new_scene": node.create_client(NewScene, "/sim/new_scene"),
            "scene_status": node.create_client(SceneStatus, "/sim/scene_status"),
        }
        self.actions = {name: RaceFreeActionClient(node, kind, action) for name, (kind, action, _) in ACTIONS.items()}
        self.object_xy_S = depth_to_cloud_S(FIXTURE_DEPTH, FIXTURE["mask"].astype(bool), FIXTURE["K"].astype(float),
                                            FIXTURE["T_WC"], FIXTURE["T_WS"])[0][:, :2]
        self.pubs: dict[str, object] = {}
        self.examples = 0
        self.crashes = 0
        self.soak: dict = {}

    def publisher(self, kind: type, topic: str, qos: object) -> object:
        if topic not in self.pubs:
            self.pubs[topic] = self.probe.node.create_publisher(kind, topic, qos)
            wait_until(lambda: self.pubs[topic].get_subscription_count() > 0, 30.0)
        return self.pubs[topic]

    def alive(self) -> list[str]:
        return [p.name for p in self.procs if not p.alive()]

    def restore(self) -> None:
        """The valid camera pose again (fuzzed poses may have replaced it)."""
        self.pose_pub.publish(self.good_pose)
        stamp = self.probe.node.get_clock().now().to_msg()
        from sim_bridge.conversions import transform_to_msg

        self.tf_pub.publish(TFMessage(transforms=[transform_to_msg(FIXTURE["T_WC"], "world", CAMERA_FRAME, stamp)]))

    def check_healthy(self) -> None:
        """Every node alive and answering a valid request correctly."""
        dead = self.alive()
        assert not dead, f"nodes died: {dead}\n" + "\n".join(p.output()[-3000:] for p in self.procs if not p.alive())
        self.restore()
        time.sleep(1.0)
        answer = self.probe.call(self.clients["request_grasp"], RequestGrasp.Request(
            map_only=True, timeout=seconds_to_duration(5.0)), SERVICE_ANSWER_S)
        if answer is not None and not answer.success:  # the frame in flight may predate the restored pose
            answer = self.probe.call(self.clients["request_grasp"], RequestGrasp.Request(
                map_only=True, timeout=seconds_to_duration(5.0)), SERVICE_ANSWER_S)
        assert answer is not None and answer.success, answer and answer.message
        x_S = np.asarray(msg_to_scored_grasp(answer.best).x_S)
        d_xy = float(np.linalg.norm(self.object_xy_S - x_S[:2], axis=1).min())
        assert d_xy < ON_FIXTURE_XY_M, f"the grasp {x_S} is {d_xy:.3f} m (xy) from the fixture's object"
        plan = self.probe.call(self.clients["execute_grasp"], ExecuteGrasp.Request(
            candidates=[scored_grasp_to_msg(GOOD, Header(frame_id="workspace"))], execute=False), SERVICE_ANSWER_S)
        assert plan is not None and plan.success, plan and plan.message
        assert self.probe.call(self.clients["scene_status"], SceneStatus.Request(), SERVICE_ANSWER_S) is not None
        masks, sim_frames = self.probe.counts.get("/bayesgrasp/mask", 0), self.probe.counts.get("/fuzz_sim/image", 0)
        assert wait_until(lambda: self.probe.counts.get("/bayesgrasp/mask", 0) > masks
                          and self.probe.counts.get("/fuzz_sim/image", 0) > sim_frames, 20.0), "no masks / frames"

    def close(self) -> None:
        for p in self.procs:
            p.stop()
        if STATS is not None:
            STATS.write_text(json.dumps({"fuzz_examples": self.examples, "fuzz_node_crashes": self.crashes,
                                         **self.soak}))
        self.probe.close()


@pytest.fixture(scope="module")
def cluster():
    c = Cluster()
    try:
        for p in c.procs:
            assert wait_until(lambda p=p: "ERROR" not in p.output() or not p.alive(), 1.0)
        c.check_healthy()
        yield c
    finally:
        c.close()


def _valid_image() -> Image:
    return depth_to_image(FIXTURE_DEPTH, Header(frame_id=CAMERA_FRAME), "32FC1")


def _valid_info() -> CameraInfo:
    return intrinsics_to_camera_info(FIXTURE["K"].astype(float), FIXTURE_DEPTH.shape[1], FIXTURE_DEPTH.shape[0],
                                     Header(frame_id=CAMERA_FRAME))


def _valid_trajectory(names: list[str], q: list[float]) -> JointTrajectory:
    return JointTrajectory(joint_names=names, points=[JointTrajectoryPoint(positions=q,
                                                                           time_from_start=seconds_to_duration(0.5))])


TOPICS = {  # topic -> (type, QoS, a valid message)
    "/camera/depth/image_raw": (Image, SENSOR, _valid_image),
    "/camera/depth/camera_info": (CameraInfo, SENSOR, _valid_info),
    "/bayesgrasp/mask": (Image, SENSOR, lambda: mask_to_image(FIXTURE_DEPTH > 0, Header(frame_id=CAMERA_FRAME))),
    "/camera/depth/pose": (PoseStamped, LATCHED, lambda: PoseStamped(header=Header(frame_id="world"),
                                                                       pose=matrix_to_pose(FIXTURE["T_WC"]))),
    "/tf_static": (TFMessage, TF_STATIC_QOS, None),
    "/joint_states": (JointState, 10, lambda: JointState(name=ARM_JOINTS + FINGER_JOINTS,
                                                         position=[*PANDA_READY_Q, 0.04, 0.04])),
    "/bayesgrasp/object_points": (PointCloud2, SENSOR, lambda: points_to_cloud_msg(
        np.random.default_rng(0).uniform(0.05, 0.25, (64, 3)), Header(frame_id="workspace"))),
    "/panda_arm_controller/joint_trajectory": (JointTrajectory, COMMANDS, lambda: _valid_trajectory(
        ARM_JOINTS, list(PANDA_READY_Q))),
    "/panda_hand_controller/joint_trajectory": (JointTrajectory, COMMANDS, lambda: _valid_trajectory(
        FINGER_JOINTS, [0.04, 0.04])),
}


def _strategy(kind: type, valid) -> st.SearchStrategy:  # noqa: ANN001
    full = messages(kind)
    return full if valid is None else st.one_of(full, mutations(valid()))


def fuzz_topic(cluster: Cluster, topic: str, batch: int | None = None) -> None:
    """One batch of messages on topic (batch: a seed of its own, for the soak; None: derandomized)."""
    kind, qos, valid = TOPICS[topic]
    pub = cluster.publisher(kind, topic, qos)

    @_settings(batch)
    @given(msg=_strategy(kind, valid), stamp_now=st.booleans())
    def send(msg, stamp_now):  # noqa: ANN001
        if stamp_now and hasattr(msg, "header"):  # half of them pair with the camera's stamps
            msg.header.stamp = cluster.probe.node.get_clock().now().to_msg()
        pub.publish(msg)
        cluster.examples += 1
        time.sleep(0.02)

    (send if batch is None else seed(batch)(send))()


def _settings(batch: int | None) -> settings:
    return FUZZ if batch is None else settings(FUZZ, derandomize=False)


@pytest.mark.parametrize("topic", list(TOPICS))
def test_fuzz_topic(cluster, topic):
    fuzz_topic(cluster, topic)
    time.sleep(1.0)
    cluster.crashes += len(cluster.alive())
    cluster.check_healthy()


SERVICES = {  # name -> (request type, a valid request)
    "request_grasp": (RequestGrasp.Request, lambda: RequestGrasp.Request(map_only=True,
                                                                         timeout=seconds_to_duration(2.0))),
    "execute_grasp": (ExecuteGrasp.Request, lambda: ExecuteGrasp.Request(candidates=[scored_grasp_to_msg(
        GOOD, Header(frame_id="workspace"))], execute=False)),
    "new_scene": (NewScene.Request, lambda: NewScene.Request(seed=1, num_objects=1)),
    "scene_status": (SceneStatus.Request, SceneStatus.Request),
}


def fuzz_service(cluster: Cluster, service: str, batch: int | None = None) -> list[str]:
    """One batch of requests to service; returns the requests that got no answer in time."""
    kind, valid = SERVICES[service]
    client = cluster.clients[service]
    unanswered = []

    @_settings(batch)
    @given(request=_strategy(kind, valid))
    def call(request):  # noqa: ANN001
        if service == "execute_grasp":
            request.execute = False if len(request.candidates) > 2 else request.execute
        answer = cluster.probe.call(client, copy.deepcopy(request), SERVICE_ANSWER_S)
        cluster.examples += 1
        if answer is None:
            unanswered.append(str(request)[:300])

    (call if batch is None else seed(batch)(call))()
    return unanswered


@pytest.mark.parametrize("service", list(SERVICES))
def test_fuzz_service(cluster, service):
    unanswered = fuzz_service(cluster, service)
    cluster.crashes += len(cluster.alive())
    assert not unanswered, f"{len(unanswered)} requests stalled: {unanswered[:3]}"
    cluster.check_healthy()


ACTION_ANSWER_S = 30.0
"""A goal's response, and an accepted goal's result after a cancel, must come within this."""
ACTION_RUN_S = 2.0
"""An accepted goal still running after this is canceled (its motion may be valid and last long)."""
ARM_ACTION = "/panda_arm_controller/follow_joint_trajectory"


def _arm_goal(q: list[float], t_s: float) -> FollowJointTrajectory.Goal:
    return FollowJointTrajectory.Goal(trajectory=JointTrajectory(joint_names=ARM_JOINTS, points=[
        JointTrajectoryPoint(positions=q, time_from_start=seconds_to_duration(t_s))]))


def _execute_goal() -> ExecuteGraspAction.Goal:
    return ExecuteGraspAction.Goal(candidates=[scored_grasp_to_msg(GOOD, Header(frame_id="workspace"))],
                                   execute=False)


ACTIONS = {  # name -> (action type, action name, strategy of goals)
    "follow_joint_trajectory": (FollowJointTrajectory, ARM_ACTION, trajectory_goals(
        FollowJointTrajectory.Goal, _arm_goal([q + 0.05 for q in PANDA_READY_Q], 0.5), ARM_JOINTS,
        list(PANDA_READY_Q))),
    "gripper_cmd": (GripperCommand, "/panda_hand_controller/gripper_cmd", gripper_goals(
        GripperCommand.Goal, GripperCommand.Goal(command=GripperCommandMsg(position=0.02, max_effort=10.0)))),
    "execute_grasp": (ExecuteGraspAction, "/bayesgrasp/execute_grasp", goals(ExecuteGraspAction.Goal,
                                                                            _execute_goal())),
}


def run_goal(client: RaceFreeActionClient, goal: object, cancel_at_once: bool) -> str | None:
    """Send goal and see it end; None when it did, else what stalled (no response, no result after a cancel)."""
    sent = client.send_goal_async(goal)
    if not wait_until(sent.done, ACTION_ANSWER_S):
        return "no goal response"
    handle = sent.result()
    if handle is None or not handle.accepted:
        return None
    result = handle.get_result_async()
    if cancel_at_once or not wait_until(result.done, ACTION_RUN_S):
        handle.cancel_goal_async()
        if not wait_until(result.done, ACTION_ANSWER_S):
            return "no result after a cancel"
    return None


def fuzz_action(cluster: Cluster, name: str, batch: int | None = None) -> list[str]:
    """One batch of goals to the action; returns the goals that stalled (with what stalled)."""
    _, _, strategy = ACTIONS[name]
    client = cluster.actions[name]
    assert client.wait_for_server(timeout_sec=60.0), f"{name} is not served"
    stalled = []

    @_settings(batch)
    @given(goal=strategy, cancel_at_once=st.booleans())
    def send(goal, cancel_at_once):  # noqa: ANN001
        if name == "execute_grasp" and len(goal.candidates) > 2:
            goal.execute = False  # many random candidates with execute: minutes of motion, nothing more reached
        what = run_goal(client, copy.deepcopy(goal), cancel_at_once)
        cluster.examples += 1
        if what is not None:
            stalled.append(f"{what}: {str(goal)[:300]}")

    (send if batch is None else seed(batch)(send))()
    _arm_home(cluster)
    return stalled


def _arm_home(cluster: Cluster) -> None:
    """The arm back at its ready pose (fuzzed goals move it), through the action."""
    client = cluster.actions["follow_joint_trajectory"]
    sent = client.send_goal_async(_arm_goal(list(PANDA_READY_Q), 3.0))
    assert wait_until(sent.done, ACTION_ANSWER_S) and sent.result().accepted, "the arm refused its ready pose"
    result = sent.result().get_result_async()
    assert wait_until(result.done, 120.0), "the arm did not get back to its ready pose"


@pytest.mark.parametrize("action", list(ACTIONS))
def test_fuzz_action(cluster, action):
    stalled = fuzz_action(cluster, action)
    cluster.crashes += len(cluster.alive())
    server = cluster.planner if action == "execute_grasp" else cluster.sim
    assert not stalled, f"{len(stalled)} goals stalled: {stalled[:3]}\n{server.output()[-4000:]}"
    cluster.check_healthy()


TF_FRAMES = ["world", CAMERA_FRAME, "workspace", "fuzz_hand", "panda_hand", "fuzz_sim_camera"]


def _now_s(cluster: Cluster) -> float:
    return cluster.probe.node.get_clock().now().nanoseconds * 1e-9


def fuzz_tf(cluster: Cluster, batch: int | None = None) -> None:
    """One batch of /tf message sequences (to infer_node's and segmentation_node's TF buffers)."""
    pub = cluster.publisher(TFMessage, "/tf", TF_QOS)
    from sim_bridge.conversions import transform_to_msg

    def valid() -> TFMessage:
        return TFMessage(transforms=[transform_to_msg(FIXTURE["T_WC"], "world", "fuzz_hand",
                                                      cluster.probe.node.get_clock().now().to_msg())])

    sequences = st.one_of(tf_sequences(TFMessage, TF_FRAMES, lambda: _now_s(cluster)),
                          mutations(valid()).map(lambda m: [m]))

    @_settings(batch)
    @given(sequence=sequences)
    def send(sequence):  # noqa: ANN001
        for msg in sequence:
            pub.publish(msg)
        cluster.examples += 1
        time.sleep(0.02)

    (send if batch is None else seed(batch)(send))()


def test_fuzz_tf(cluster):
    fuzz_tf(cluster)
    time.sleep(1.0)
    cluster.crashes += len(cluster.alive())
    cluster.check_healthy()


SOAK_S = float(os.environ.get("BAYESGRASP_SOAK_S", "0") or 0)
SOAK_WARMUP_FRACTION = 0.2
"""Resident memory is compared between the end of the warm-up (this fraction of the soak) and the end."""
MAX_GROWTH_PCT = 5.0


def _rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


@pytest.mark.timeout(SOAK_S + 900)
@pytest.mark.skipif(SOAK_S <= 0, reason="the soak runs with BAYESGRASP_SOAK_S=600 (reliability_bench --soak-s 600)")
def test_soak_memory_bounded_under_fuzz_load(cluster):
    """Fuzz batches on every input (a new seed per batch) for SOAK_S seconds; the nodes' summed resident memory at
    the end is within MAX_GROWTH_PCT of the value after the warm-up, and every node still serves."""
    t0, batch, base, unanswered = time.monotonic(), 0, None, []
    while time.monotonic() - t0 < SOAK_S:
        batch += 1
        for topic in TOPICS:
            fuzz_topic(cluster, topic, batch)
        for service in SERVICES:
            unanswered += fuzz_service(cluster, service, batch)
        fuzz_tf(cluster, batch)
        for action in ACTIONS:
            unanswered += fuzz_action(cluster, action, batch)
        cluster.restore()
        if base is None and time.monotonic() - t0 >= SOAK_WARMUP_FRACTION * SOAK_S:
            base = sum(_rss_kb(p.proc.pid) for p in cluster.procs)
    cluster.check_healthy()
    final = sum(_rss_kb(p.proc.pid) for p in cluster.procs)
    base = base or final
    growth = 100.0 * (final - base) / base
    cluster.soak = {"soak_memory_growth_pct": round(growth, 2), "soak_s": round(time.monotonic() - t0, 1),
                    "soak_batches": batch, "soak_rss_base_kb": base, "soak_rss_final_kb": final}
    print(cluster.soak)
    assert not unanswered, f"{len(unanswered)} requests stalled"
    assert growth < MAX_GROWTH_PCT, cluster.soak
