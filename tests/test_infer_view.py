"""infer_node with weights that read the view (view_inputs) on an object-cloud topic: the cloud carries no camera, so
the node takes the pose of ``cloud_camera_frame`` and says so when it has none (no grasp, the reason, still serving);
weights that read the depth frame (depth_inputs) are refused on it with the reason (a cloud carries no frame)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import torch

pytestmark = [pytest.mark.ros, pytest.mark.slow]

from sensor_msgs.msg import PointCloud2  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from bayesgrasp_core.models.convonet import ConvONet, ConvONetConfig  # noqa: E402
from bayesgrasp_core.models.ratio import RatioConfig, RatioEnsemble, RatioNet  # noqa: E402
from bayesgrasp_core.perception import depth_to_cloud_S  # noqa: E402
from bayesgrasp_core.posterior import GraspModels, Segmenter  # noqa: E402
from bayesgrasp_interfaces.srv import RequestGrasp  # noqa: E402
from bayesgrasp_ros.conversions import points_to_cloud_msg, seconds_to_duration  # noqa: E402
from bayesgrasp_ros.qos import SENSOR  # noqa: E402
from helpers.nodes import FIXTURE, FIXTURE_CAMERA_POSE, FIXTURE_DEPTH, NodeProcess, Probe  # noqa: E402

SERVICE = "/view_test/request_grasp"
CLOUD_TOPIC = "/view_test/object_points"


def _view_weights(directory: Path) -> Path:
    torch.manual_seed(0)
    members = [RatioNet(RatioConfig(crop_kind="gripper", view_inputs=True)) for _ in range(2)]
    GraspModels(Segmenter(), ConvONet(ConvONetConfig(view_inputs=True)), RatioEnsemble(members)).save(directory)
    return directory


def _ask(probe: Probe, client: object) -> RequestGrasp.Response:
    answer = probe.call(client, RequestGrasp.Request(timeout=seconds_to_duration(20.0), map_only=True), timeout_s=60.0)
    assert answer is not None, "no answer"
    return answer


def _cloud_probe(name: str) -> tuple[Probe, object]:
    """A probe publishing the fixture's object cloud on CLOUD_TOPIC every 0.2 s, and its RequestGrasp client."""
    cloud, _ = depth_to_cloud_S(FIXTURE_DEPTH, FIXTURE["mask"], FIXTURE["K"], FIXTURE["T_WC"], FIXTURE["T_WS"])
    probe = Probe(name)
    publisher = probe.node.create_publisher(PointCloud2, CLOUD_TOPIC, SENSOR)
    probe.node.create_timer(0.2, lambda: publisher.publish(points_to_cloud_msg(cloud, Header(
        stamp=probe.node.get_clock().now().to_msg(), frame_id="workspace"))))
    return probe, probe.node.create_client(RequestGrasp, SERVICE)


def _cloud_node_args(weights: Path) -> list[str]:
    return ["-p", f"weights_dir:={weights}", "-p", f"cloud_topic:={CLOUD_TOPIC}", "-p", f"service:={SERVICE}",
            "-p", "grasp_topic:=/view_test/grasp"]


def test_view_weights_on_a_cloud_take_the_camera_pose_or_say_it_is_missing(tmp_path: Path) -> None:
    probe, client = _cloud_probe("view_probe")
    common = _cloud_node_args(_view_weights(tmp_path / "view_weights"))
    try:
        blind = NodeProcess("bayesgrasp_ros", "infer_node", ros_args=common)
        try:
            refused = _ask(probe, client)
            assert not refused.success and "read the view" in refused.message, refused.message
            assert "camera_depth_optical_frame" in refused.message, refused.message
            assert blind.alive() and not _ask(probe, client).success  # still serving
        finally:
            blind.stop()
        time.sleep(0.5)
        seeing = NodeProcess("bayesgrasp_ros", "infer_node",
                             ros_args=[*common, "-p", f"camera_pose_W:={FIXTURE_CAMERA_POSE}"])
        try:
            answer = _ask(probe, client)
            assert answer.success, answer.message + seeing.output()[-2000:]
            assert answer.best.pose.header.frame_id == "workspace"
        finally:
            seeing.stop()
    finally:
        probe.close()


def test_depth_weights_on_a_cloud_are_refused_with_the_reason(tmp_path: Path) -> None:
    torch.manual_seed(0)
    members = [RatioNet(RatioConfig(crop_kind="gripper", depth_inputs=True)) for _ in range(2)]
    weights = tmp_path / "depth_weights"
    GraspModels(Segmenter(), ConvONet(ConvONetConfig()), RatioEnsemble(members)).save(weights)
    probe, client = _cloud_probe("depth_probe")
    try:
        node = NodeProcess("bayesgrasp_ros", "infer_node", ros_args=_cloud_node_args(weights))
        try:
            refused = _ask(probe, client)
            assert not refused.success and "read the depth frame" in refused.message, refused.message
            assert node.alive() and not _ask(probe, client).success  # still serving
        finally:
            node.stop()
    finally:
        probe.close()
