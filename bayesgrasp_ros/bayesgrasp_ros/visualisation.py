"""What infer_node publishes about a plan: the grasp, the ranked candidates, the samples and the markers.

* :func:`candidate_messages`: a :class:`~bayesgrasp_core.posterior.PlanResult` -> (the best grasp, the ranked unique
  candidates) as GraspCandidate messages in the workspace frame (:mod:`bayesgrasp_core.candidates`).
* :func:`markers`: the gripper at the published grasp (finger lines) and the samples as arrows coloured red (low) to
  green (high).
* :class:`ResultPublisher`: the four latched lifecycle publishers (``/bayesgrasp/grasp``, ``grasp_candidates``,
  ``posterior_samples``, ``markers``); the grasp and the candidates go out on the answer's path, the samples and the
  markers on a background thread (building a few hundred Python messages takes longer than a MAP-only plan: measured
  ~0.8 s for 320 samples), a newer result replacing one not yet published.

All poses are in the workspace frame S (metres, radians), as :mod:`bayesgrasp_ros.conversions` writes them.
"""

from __future__ import annotations

import math
import queue
import threading
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseArray, PoseStamped, Vector3
from rclpy.lifecycle import LifecycleNode
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from bayesgrasp_core.posterior import PlanResult
from bayesgrasp_interfaces.msg import GraspCandidate, GraspCandidateArray
from bayesgrasp_core.candidates import CandidateConfig, ranked_rows
from bayesgrasp_ros.conversions import ScoredGrasp, grasp_to_pose, scored_grasp_to_msg
from bayesgrasp_ros.qos import LATCHED

__all__ = ["GRIPPER_OPENING_M", "MarkerStyle", "shown_samples", "candidate_messages", "markers", "ResultPublisher"]

GRIPPER_OPENING_M = 0.08
"""Pre-grasp opening reported with each candidate (the Franka hand's full opening)."""


@dataclass
class MarkerStyle:
    """Sizes (metres) and colours of the MarkerArray."""

    finger_depth_m: float = 0.05
    wrist_length_m: float = 0.05
    line_width_m: float = 0.004
    arrow_length_m: float = 0.03
    arrow_width_m: float = 0.002
    arrow_alpha: float = 0.6
    gripper_rgba: tuple[float, float, float, float] = (0.1, 0.4, 1.0, 1.0)


def shown_samples(result: PlanResult) -> tuple[np.ndarray, np.ndarray]:
    """The samples published (N, 5) with their log posteriors (N,), best first: the posterior's, or the prior's
    without them."""
    if len(result.samples):
        return result.samples, result.sample_log_posterior
    order = np.argsort(-result.prior_log_posterior)
    return result.prior_samples[order], result.prior_log_posterior[order]


def candidate_messages(result: PlanResult, header: Header, max_candidates: int,
                       config: CandidateConfig) -> tuple[GraspCandidate, list[GraspCandidate]]:
    """(the best grasp, the ranked unique candidates, at most max_candidates) as GraspCandidate messages with header
    (the workspace frame, the frame's stamp): :func:`bayesgrasp_core.candidates.ranked_rows`."""
    best, rows = ranked_rows(result, max_candidates, config)

    def to_msg(r) -> GraspCandidate:  # noqa: ANN001 - a candidates row
        return scored_grasp_to_msg(ScoredGrasp(tuple(r.h[:3]), r.yaw, GRIPPER_OPENING_M, r.log_posterior,
                                               r.log_ratio, r.log_prior, r.approach_occupancy, r.score,
                                               r.success_probability), header)

    return to_msg(best), [to_msg(r) for r in rows]


def _pose(h: np.ndarray):  # noqa: ANN202 - geometry_msgs/Pose
    return grasp_to_pose(tuple(float(v) for v in h[:3]), math.atan2(float(h[4]), float(h[3])))


def markers(result: PlanResult, header: Header, max_markers: int, style: MarkerStyle | None = None,
            best_pose: Pose | None = None) -> MarkerArray:
    """The gripper at the published grasp (best_pose; the MAP when None), finger lines in the TCP frame, and the best
    max_markers samples as arrows."""
    st = style if style is not None else MarkerStyle()
    delete_all = Marker(header=header, action=Marker.DELETEALL)
    r, g, b, a = st.gripper_rgba
    gripper = Marker(header=header, ns="map_gripper", id=0, type=Marker.LINE_LIST, action=Marker.ADD,
                     pose=best_pose if best_pose is not None else _pose(result.h_map),
                     scale=Vector3(x=st.line_width_m), color=ColorRGBA(r=r, g=g, b=b, a=a))
    half, depth = 0.5 * GRIPPER_OPENING_M, st.finger_depth_m
    for p, q in (((-half, 0.0), (-half, -depth)), ((half, 0.0), (half, -depth)), ((-half, -depth), (half, -depth)),
                 ((0.0, -depth), (0.0, -depth - st.wrist_length_m))):
        # (y, z) in the TCP frame: fingers along the closing axis (y), pointing back along -z (up in S)
        gripper.points += [Point(x=0.0, y=float(p[0]), z=float(p[1])), Point(x=0.0, y=float(q[0]), z=float(q[1]))]
    samples, scores = shown_samples(result)
    samples, scores = samples[:max_markers], scores[:max_markers]
    lo, hi = (float(np.min(scores)), float(np.max(scores))) if len(scores) else (0.0, 0.0)
    arrows = []
    for k, (h, s) in enumerate(zip(samples, scores)):
        w = 0.0 if hi <= lo else (float(s) - lo) / (hi - lo)
        arrows.append(Marker(header=header, ns="samples", id=k, type=Marker.ARROW, action=Marker.ADD, pose=_pose(h),
                             scale=Vector3(x=st.arrow_length_m, y=st.arrow_width_m, z=st.arrow_width_m),
                             color=ColorRGBA(r=1.0 - w, g=w, b=0.0, a=st.arrow_alpha)))
    return MarkerArray(markers=[delete_all, gripper, *arrows])


class ResultPublisher:
    """The node's four latched publishers and the thread that publishes samples and markers (module docstring)."""

    def __init__(self, node: LifecycleNode, grasp_topic: str, candidates_topic: str, samples_topic: str,
                 markers_topic: str, max_markers: int) -> None:
        self.node = node
        self.max_markers = max_markers
        self.grasp_pub = node.create_lifecycle_publisher(PoseStamped, grasp_topic, LATCHED)
        self.candidates_pub = node.create_lifecycle_publisher(GraspCandidateArray, candidates_topic, LATCHED)
        self.samples_pub = node.create_lifecycle_publisher(PoseArray, samples_topic, LATCHED)
        self.markers_pub = node.create_lifecycle_publisher(MarkerArray, markers_topic, LATCHED)
        self._queue: queue.Queue = queue.Queue(maxsize=1)
        self._closed = False
        threading.Thread(target=self._worker, daemon=True).start()

    def publish(self, result: PlanResult, header: Header, best: GraspCandidate,
                candidates: list[GraspCandidate]) -> None:
        """The grasp and the candidates now; the samples and markers queued for the background thread."""
        self.grasp_pub.publish(best.pose)
        self.candidates_pub.publish(GraspCandidateArray(header=header, candidates=candidates))
        try:
            self._queue.get_nowait()
        except queue.Empty:
            pass
        self._queue.put_nowait((result, header, best.pose.pose))

    def _worker(self) -> None:
        while not self._closed:
            item = self._queue.get()
            if item is None:
                return
            result, header, best_pose = item
            try:
                samples, _ = shown_samples(result)
                self.samples_pub.publish(PoseArray(header=header, poses=[_pose(h) for h in samples]))
                self.markers_pub.publish(markers(result, header, self.max_markers, best_pose=best_pose))
            except Exception as err:  # noqa: BLE001 - a visualisation error must not stop the thread
                self.node.get_logger().warn(f"visualisation not published: {err}", throttle_duration_sec=5.0)

    def destroy(self) -> None:
        """Stop the thread and destroy the publishers (lifecycle cleanup)."""
        self._closed = True
        try:
            self._queue.get_nowait()
        except queue.Empty:
            pass
        self._queue.put_nowait(None)
        for pub in (self.grasp_pub, self.candidates_pub, self.samples_pub, self.markers_pub):
            self.node.destroy_lifecycle_publisher(pub)
