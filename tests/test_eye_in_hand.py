"""An eye-in-hand camera over real processes: sim_node with ``camera_mount: hand`` (the camera on panda_hand, its pose
on /tf as the arm moves), infer_node looking the camera up at each depth image's stamp.

While a FollowJointTrajectory goal swings the arm (panda_joint1 +- 0.2 rad: the camera sweeps over 10 cm), the test
records what the cell publishes (/tf, /tf_static, the depth images) and asks infer_node for a grasp. sim_node renders
without depth noise (its "dex" model scales each frame's depth by a random ~3 %, 2 cm at this range, which would blur
the comparison below; infer_node's robustness to noise is tested elsewhere). The ground truth is a ROS-free replica of
the same seeded scene (:class:`sim_bridge.sim.cell.SimCell`: the objects' collision shapes, occupancy and surface
samples in S). It checks:

* the grasp lies on an object: part of the closing volume between its open jaws (from the fingertips up) is inside
  an object's collision shape (the objects' extents, not their centres), its TCP within ``NEAR_SURFACE_M`` of a
  surface;
* the frame infer_node used (the answer's ``observation_stamp``) is what the replica renders from the camera pose at
  its stamp, pixel for pixel on the objects, and back-projected with that pose it lies on the objects' surfaces (the
  pose looked up in a :class:`~bayesgrasp_ros.tf_buffer.TransformBuffer` filled with the recorded /tf and
  /tf_static, what infer_node's buffer received; the stamp is one sim_node published on /tf: no interpolation);
* the control: with the camera pose of another arm configuration of the swing (the recorded one farthest from the
  frame's, more than ``MIN_WRONG_SHIFT_M`` away: what a lookup of the latest pose gives once the arm has moved on) the
  same frame's points lie off the objects, and the same grasp seen through that pose has nothing between its jaws.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Iterator

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

from builtin_interfaces.msg import Duration  # noqa: E402
from control_msgs.action import FollowJointTrajectory  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import CameraInfo, Image  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from bayesgrasp_core.approach import HandGeometry  # noqa: E402
from bayesgrasp_core.frames import back_project, invert_transform, transform_points  # noqa: E402
from bayesgrasp_interfaces.srv import RequestGrasp  # noqa: E402
from bayesgrasp_ros.camera_pose import TF_STATIC_QOS  # noqa: E402
from bayesgrasp_ros.controller_clients import RaceFreeActionClient  # noqa: E402
from bayesgrasp_ros.conversions import (  # noqa: E402
    camera_info_to_intrinsics,
    image_to_depth,
    msg_to_scored_grasp,
    time_to_seconds,
    transform_msg_to_matrix,
)
from bayesgrasp_ros.tf_buffer import TransformBuffer  # noqa: E402
from helpers.nodes import NodeProcess, Probe, wait_until  # noqa: E402

ARM = [f"panda_joint{i}" for i in range(1, 8)]
Q_READY = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
SWING_RAD = 0.2
"""panda_joint1 swings +- this: the hand (~0.35 m from the base axis) and its camera move +- 7 cm."""
SWING_S, SWINGS = 2, 60
"""Simulated seconds per swing (0.2 rad/s), and swings in one goal (the sim runs it at about the wall clock's pace
on a busy machine, faster on an idle one)."""
SEED = 3
OBJECT_SET, NUM_OBJECTS = "test", 5
"""sim_node's scene (passed as parameters, so the replica below builds the same one)."""
WORLD, CAMERA, HAND = "world", "camera_depth_optical_frame", "panda_hand"
NEAR_SURFACE_M = 0.02
"""The grasp's TCP (between the fingertips, inside the object for a top-down grasp) is this close to a surface."""
ON_SURFACE_M = 0.01
"""A back-projected point lies on an object when its nearest ground-truth surface sample is this close (the depth
noise is ~1 mm at 0.4 m, the surface samples are ~2 mm apart)."""
ABOVE_TABLE_M = 0.01
"""Back-projected points this far above the table top count as object points."""
MIN_ON_SURFACE = 0.9
"""Share of the frame's object points on the surfaces with the right pose."""
MAX_ON_SURFACE_WRONG = 0.6
"""Share with the wrong pose: must be below this."""
MIN_WRONG_SHIFT_M = 0.05
"""The wrong pose moves the frame's object points (and the grasp) at least this far: the camera really moved."""
SURFACE_SAMPLES = 40_000
SETTLE_S = 5.0
"""Simulated seconds the replica runs after building the scene: new_scene's settling stops while an object may still
slide (seed 3: one slides 1.4 cm in the next second, then rests), and sim_node simulates on while it runs the arm's
goal; measured: the frames then agree with the replica on 99.7-100 % of the object pixels, 81 % without. The test
holds the arm this long before it swings it and takes only frames stamped after that hold (CI under load once had
an answer from a frame infer_node had queued before the physics ran: 0.79 and 0.92 agreement)."""
SAME_DEPTH_M = 0.005
"""A pixel of the received frame agrees with the replica's rendering when their depths are this close."""
MIN_AGREEMENT = 0.95
"""Share of agreeing object pixels with the pose at the frame's stamp (the objects may settle a little in sim_node)."""
MAX_AGREEMENT_WRONG = 0.5
"""... and with the wrong pose fewer than this."""
GRID_M = 0.0025
"""Spacing of the grid over the closing volume."""
MIN_HELD = HandGeometry.min_points
"""Grid points of the closing volume inside an object for the grasp to lie on it: the hand model's own count for
"something is in the hand's volume" (``approach_blocked``); a grasp beside every object holds 0."""
MIN_OBJECT_POINTS = 500
"""The frame shows at least this many object points (the objects are in view)."""


class GroundTruth:
    """The seeded scene sim_node builds, without ROS: occupancy and surface samples in S."""

    def __init__(self) -> None:
        from scipy.spatial import cKDTree

        from sim_bridge.sim.cell import CellConfig, SimCell
        from sim_bridge.sim.world import SIM_TIME_STEP_S, SceneConfig
        self.cell = SimCell(CellConfig(), seed=SEED)
        # sim_node's first scene: its seed parameter, its object_set and num_objects (config/sim_node.yaml)
        self.cell.new_scene(SceneConfig(object_set=OBJECT_SET, num_objects=NUM_OBJECTS), seed=SEED)
        self.cell.world.step(int(SETTLE_S / SIM_TIME_STEP_S))  # as sim_node's arm goal steps its physics
        self.T_WS = self.cell.world.workspace.T_WS
        self.table_z_S = self.cell.world.workspace.table_height_S_m
        self.surface_S = self.cell.world.sample_surface_S(SURFACE_SAMPLES)
        self.tree = cKDTree(self.surface_S)

    def surface_distance_m(self, points_S: np.ndarray) -> np.ndarray:
        """(N,) distance of each point (N, 3) to the nearest surface sample."""
        return self.tree.query(np.atleast_2d(points_S))[0]

    def between_the_jaws(self, x_S: np.ndarray, yaw_rad: float) -> int:
        """How many points of a 2.5 mm grid over the closing volume lie inside an object: between the open fingers
        (:class:`bayesgrasp_core.approach.HandGeometry`: their width across, the opening along the closing axis), from
        the fingertips (``tip_margin_m`` past the TCP) up the fingers' length."""
        g = HandGeometry()
        xt, yt, zt = np.meshgrid(np.arange(-g.finger_width_m / 2, g.finger_width_m / 2 + 1e-9, GRID_M),
                                 np.arange(-g.opening_m / 2, g.opening_m / 2 + 1e-9, GRID_M),
                                 np.arange(-g.finger_length_m, g.tip_margin_m + 1e-9, GRID_M), indexing="ij")
        p_E = np.column_stack([xt.ravel(), yt.ravel(), zt.ravel()])
        c, s = np.cos(yaw_rad), np.sin(yaw_rad)
        R_SE = np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])  # Rz(yaw) Rx(pi): the hand frame in S
        return int(np.count_nonzero(self.cell.world.occupancy_S(p_E @ R_SE.T + x_S)))

    def depth_agreement(self, depth_m: np.ndarray, T_WC: np.ndarray) -> float:
        """Share of the object pixels of the replica rendered from T_WC (its ground-truth mask) where depth_m (H, W)
        is within ``SAME_DEPTH_M`` of the rendering (the table, flat, would agree under a horizontal shift)."""
        rendered = self.cell.world.render_depth(self.cell.config.camera, T_WC, None)
        if not rendered.mask.any():
            return 0.0
        return float(np.mean(np.abs(depth_m - rendered.depth_m)[rendered.mask] < SAME_DEPTH_M))

    def close(self) -> None:
        self.cell.close()


class CellRecorder:
    """The probe's record of the cell: world -> hand on /tf (stamped), hand -> camera on /tf_static, depth frames."""

    def __init__(self, probe: Probe) -> None:
        self.lock = threading.Lock()
        self.hand_W: list[tuple[float, np.ndarray]] = []
        self.tf_messages: list[TFMessage] = []
        self.static: TFMessage | None = None
        self.images: deque[Image] = deque(maxlen=40)
        self.info: CameraInfo | None = None
        probe.node.create_subscription(TFMessage, "/tf", self._on_tf, 100)
        probe.node.create_subscription(TFMessage, "/tf_static", self._on_static, TF_STATIC_QOS)
        probe.node.create_subscription(Image, "/camera/depth/image_raw", self._on_image, qos_profile_sensor_data)
        probe.node.create_subscription(CameraInfo, "/camera/depth/camera_info", self._on_info,
                                       qos_profile_sensor_data)

    def _on_tf(self, msg: TFMessage) -> None:
        with self.lock:
            self.tf_messages.append(msg)
            self.hand_W.extend((time_to_seconds(t.header.stamp), transform_msg_to_matrix(t.transform))
                               for t in msg.transforms if t.child_frame_id == HAND)

    def _on_static(self, msg: TFMessage) -> None:
        self.static = msg

    def _on_image(self, msg: Image) -> None:
        with self.lock:
            self.images.append(msg)

    def _on_info(self, msg: CameraInfo) -> None:
        self.info = msg

    def image_at(self, stamp_s: float) -> Image | None:
        with self.lock:
            return next((m for m in self.images if time_to_seconds(m.header.stamp) == stamp_s), None)

    def buffer(self) -> TransformBuffer:
        """A TransformBuffer holding everything recorded (what infer_node's buffer received)."""
        tree = TransformBuffer()
        for t in self.static.transforms:
            tree.set_transform(t.header.frame_id, t.child_frame_id, transform_msg_to_matrix(t.transform),
                               time_to_seconds(t.header.stamp), static=True)
        with self.lock:
            messages = list(self.tf_messages)
        for msg in messages:
            for t in msg.transforms:
                tree.set_transform(t.header.frame_id, t.child_frame_id, transform_msg_to_matrix(t.transform),
                                   time_to_seconds(t.header.stamp))
        return tree


def object_points_S(image: Image, info: CameraInfo, T_WC: np.ndarray, truth: GroundTruth) -> np.ndarray:
    """The frame's points (N, 3) in S above the table inside the workspace, back-projected with T_WC."""
    depth_m = image_to_depth(image)
    K, _, _ = camera_info_to_intrinsics(info)
    p_S = transform_points(invert_transform(truth.T_WS) @ T_WC, back_project(depth_m.astype(np.float64), K))
    keep = np.all((p_S >= 0.0) & (p_S <= 0.30), axis=1) & (p_S[:, 2] > truth.table_z_S + ABOVE_TABLE_M)
    return p_S[keep]


@pytest.fixture
def cell() -> Iterator[tuple[NodeProcess, NodeProcess]]:
    sim = NodeProcess("sim_bridge", "sim_node", ros_args=[
        "-p", "camera_mount:=hand", "-p", f"seed:={SEED}", "-p", f"object_set:={OBJECT_SET}",
        "-p", f"num_objects:={NUM_OBJECTS}", "-p", "noise:=false"])
    infer = NodeProcess("bayesgrasp_ros", "infer_node")
    try:
        yield sim, infer
    finally:
        infer.stop()
        sim.stop()


@pytest.fixture
def truth() -> Iterator[GroundTruth]:
    gt = GroundTruth()
    try:
        yield gt
    finally:
        gt.close()


def _swing_goal() -> FollowJointTrajectory.Goal:
    points = []
    for k in range(1, SWINGS + 1):
        q = Q_READY.copy()
        q[0] = SWING_RAD * (1 if k % 2 else -1)
        points.append(JointTrajectoryPoint(positions=list(q), time_from_start=Duration(sec=SWING_S * k)))
    return FollowJointTrajectory.Goal(trajectory=JointTrajectory(joint_names=ARM, points=points))


def _hold_goal() -> FollowJointTrajectory.Goal:
    """Q_READY held for ``SETTLE_S`` simulated seconds: sim_node steps its physics only while it runs a goal, and the
    objects of its new scene may still slide in the first of them (what the replica's ``SETTLE_S`` covers)."""
    point = JointTrajectoryPoint(positions=list(Q_READY), time_from_start=Duration(sec=int(SETTLE_S)))
    return FollowJointTrajectory.Goal(trajectory=JointTrajectory(joint_names=ARM, points=[point]))


def _run_to_end(arm: RaceFreeActionClient, goal_msg: FollowJointTrajectory.Goal, timeout_s: float) -> bool:
    """Send a goal and wait for its result: True when it was accepted and ended in time."""
    accepted, done = threading.Event(), threading.Event()
    goal = arm.send_goal_async(goal_msg)
    goal.add_done_callback(lambda _: accepted.set())
    if not accepted.wait(timeout_s) or not goal.result().accepted:
        return False
    goal.result().get_result_async().add_done_callback(lambda _: done.set())
    return done.wait(timeout_s)


def _wrong_pose(T_WC: np.ndarray, cameras_W: list[np.ndarray]) -> np.ndarray:
    """Among the recorded camera poses, the one farthest from T_WC (another arm configuration of the same swing)."""
    return max(cameras_W, key=lambda T: float(np.linalg.norm(T[:3, 3] - T_WC[:3, 3])))


def _camera_span_m(recorder: CellRecorder, T_hand_C: np.ndarray | None) -> float:
    with recorder.lock:
        hands = [T for _, T in recorder.hand_W]
    if T_hand_C is None or not hands:
        return 0.0
    p = np.array([(T @ T_hand_C)[:3, 3] for T in hands])
    return float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))


def test_grasp_is_on_an_object_while_the_arm_and_its_camera_move(cell, truth) -> None:  # noqa: ANN001
    sim, infer = cell
    probe = Probe("eye_in_hand_probe")
    recorder = CellRecorder(probe)
    arm = RaceFreeActionClient(probe.node, FollowJointTrajectory, "/panda_arm_controller/follow_joint_trajectory")
    request = probe.node.create_client(RequestGrasp, "/bayesgrasp/request_grasp")
    try:
        assert arm.wait_for_server(timeout_sec=60), sim.output()[-3000:]
        assert request.wait_for_service(timeout_sec=240), infer.output()[-3000:]  # weights load on 2 busy cores
        assert wait_until(lambda: recorder.static is not None and recorder.info is not None, 30.0)
        T_hand_C = recorder.buffer().lookup(HAND, CAMERA, 0.0)
        # frames stamped after this saw the scene settled (a frame queued in infer_node from before it may not have)
        assert _run_to_end(arm, _hold_goal(), 120.0), sim.output()[-3000:]
        settled_s = time_to_seconds(probe.node.get_clock().now().to_msg())
        answer = None
        for _ in range(6):  # the node loads its weights, then needs a frame
            event = threading.Event()
            goal = arm.send_goal_async(_swing_goal())
            goal.add_done_callback(lambda _: event.set())
            assert event.wait(60) and goal.result().accepted
            # the camera has swept twice the control's shift: every frame has a recorded pose that far from its own
            assert wait_until(lambda: _camera_span_m(recorder, T_hand_C) > 2 * MIN_WRONG_SHIFT_M, 120.0), \
                _camera_span_m(recorder, T_hand_C)
            answer = probe.call(request, RequestGrasp.Request(num_samples=0, max_candidates=5), 120.0)
            if answer is not None and answer.success and time_to_seconds(answer.observation_stamp) > settled_s:
                break
            time.sleep(5.0)
        assert answer is not None and answer.success, (answer, infer.output()[-3000:])
        assert time_to_seconds(answer.observation_stamp) > settled_s, "every answer used a frame from before settling"
        stamp_s = time_to_seconds(answer.observation_stamp)
        image = recorder.image_at(stamp_s)
        assert image is not None, f"the frame of {stamp_s} s was not recorded"

        # the right pose: the camera at the frame's stamp, from the same /tf and /tf_static infer_node received
        tree = recorder.buffer()
        T_WC = tree.lookup(WORLD, CAMERA, stamp_s)
        with recorder.lock:
            exact = [T for s, T in recorder.hand_W if s == stamp_s]
            cameras_W = [T @ T_hand_C for _, T in recorder.hand_W]
        assert exact, "sim_node published no world -> panda_hand at the frame's stamp"
        np.testing.assert_allclose(exact[0] @ T_hand_C, T_WC, atol=1e-9)  # an exact stamp, no interpolation

        # the grasp infer_node returned: an object between its jaws, its TCP at the object's surface
        g = msg_to_scored_grasp(answer.best)
        x_S = np.asarray(g.x_S, dtype=float)
        held = truth.between_the_jaws(x_S, g.yaw_rad)
        d_grasp = float(truth.surface_distance_m(x_S)[0])
        # the frame, back-projected with the pose at its stamp, lies on the objects' surfaces
        points_S = object_points_S(image, recorder.info, T_WC, truth)
        on_right = float(np.mean(truth.surface_distance_m(points_S) < ON_SURFACE_M)) if len(points_S) else 0.0
        agreement = truth.depth_agreement(image_to_depth(image), T_WC)  # the frame was rendered from this pose

        # the control: the camera pose of another arm configuration of the swing
        T_WC_wrong = _wrong_pose(T_WC, cameras_W)
        T_S_wrong_right = invert_transform(truth.T_WS) @ T_WC_wrong @ invert_transform(T_WC) @ truth.T_WS
        x_S_wrong = transform_points(T_S_wrong_right, x_S[None])[0]  # the same grasp, seen through the wrong pose
        shift_m = float(np.linalg.norm(x_S_wrong - x_S))
        held_wrong = truth.between_the_jaws(x_S_wrong, g.yaw_rad + float(np.arctan2(T_S_wrong_right[1, 0],
                                                                                    T_S_wrong_right[0, 0])))
        points_wrong_S = object_points_S(image, recorder.info, T_WC_wrong, truth)
        on_wrong = (float(np.mean(truth.surface_distance_m(points_wrong_S) < ON_SURFACE_M))
                    if len(points_wrong_S) else 0.0)
        agreement_wrong = truth.depth_agreement(image_to_depth(image), T_WC_wrong)
        print(f"grasp {np.round(x_S, 4)} yaw {g.yaw_rad:.3f}: {held} grid points of the closing volume in an object, "
              f"TCP {d_grasp * 100:.2f} cm from a surface; the frame's {len(points_S)} object points on the surfaces: "
              f"{on_right:.3f}; pixels as rendered from that pose {agreement:.4f}. With a camera pose "
              f"{shift_m * 100:.1f} cm away: {on_wrong:.3f} of {len(points_wrong_S)} points on the surfaces, pixels "
              f"{agreement_wrong:.4f}, grasp {np.round(x_S_wrong, 4)} holding {held_wrong}")
        assert held >= MIN_HELD, (x_S, g.yaw_rad, held)
        assert d_grasp < NEAR_SURFACE_M, (x_S, d_grasp)
        assert len(points_S) > MIN_OBJECT_POINTS and on_right > MIN_ON_SURFACE, (len(points_S), on_right)
        assert agreement > MIN_AGREEMENT, agreement
        assert shift_m > MIN_WRONG_SHIFT_M, shift_m
        assert agreement_wrong < MAX_AGREEMENT_WRONG, agreement_wrong
        assert on_wrong < MAX_ON_SURFACE_WRONG, on_wrong
        assert held_wrong < MIN_HELD, (x_S_wrong, held_wrong)
    finally:
        probe.close()
