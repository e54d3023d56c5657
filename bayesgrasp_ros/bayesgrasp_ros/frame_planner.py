"""infer_node's planning on a frame: :func:`bayesgrasp_core.posterior.plan` on a depth frame (the camera pose at its
stamp), :func:`~bayesgrasp_core.multiview.plan_frames` on it and the extra cameras' frames
(:mod:`bayesgrasp_ros.extra_cameras`), or :func:`~bayesgrasp_core.posterior.plan_points` on an object cloud (the
pose of ``cloud_camera_frame`` when the weights read the view or the unseen-side check needs it), one plan per frame
and settings
(:class:`bayesgrasp_ros.plan_cache.PlanCache`), one at a time, published with the ranked candidates
(:func:`bayesgrasp_ros.visualisation.candidate_messages`). Every failure is a string reason, never an exception: the
service answers it with ``success = false``.
"""

from __future__ import annotations

import threading
import traceback
from typing import TYPE_CHECKING

from std_msgs.msg import Header

from bayesgrasp_core.multiview import CameraFrame, plan_frames
from bayesgrasp_core.perception import EmptyMaskError, InsufficientPointsError, PerceptionError
from bayesgrasp_core.posterior import PlanConfig, PlanResult, camera_centre_S, plan, plan_points
from bayesgrasp_core.visualisation import PlanImageWriter
from bayesgrasp_ros.camera_input import Frame
from bayesgrasp_ros.extra_cameras import ExtraViews
from bayesgrasp_ros.plan_cache import PlanCache
from bayesgrasp_ros.visualisation import candidate_messages

if TYPE_CHECKING:
    from bayesgrasp_ros.infer_node import InferNode

__all__ = ["FramePlanner"]


class FramePlanner:
    """plan() on infer_node's frames: one plan per frame and settings (:class:`PlanCache`), one at a time (the plan
    lock), published by the node's :class:`ResultPublisher`; PNGs of plans with ``debug_dir``."""

    def __init__(self, node: "InferNode", capacity: int) -> None:
        self.node = node
        self.cache: PlanCache = PlanCache(capacity)
        self.lock = threading.Lock()
        self._plan_images = PlanImageWriter(lambda text: node.get_logger().warn(text, throttle_duration_sec=5.0))

    def plan(self, frame: Frame, num_samples: int, extra: ExtraViews | None = None) -> tuple[PlanResult | str, bool]:
        """(the plan on the frame and the extra cameras' frames, or the reason there is none; True when another
        request computed it)."""
        key = (frame.header.stamp.sec, frame.header.stamp.nanosec, frame.received_s, num_samples,
               extra.keys if extra is not None else ())
        return self.cache.get(key, lambda: self._compute(frame, num_samples, extra))

    def _compute(self, frame: Frame, num_samples: int, extra: ExtraViews | None) -> PlanResult | str:
        """plan() on the frame (num_samples = 0: no posterior sampling), with the extra cameras' frames
        plan_frames(), and publish it; a string says why not."""
        node = self.node
        models, results = node.models, node.results
        if models is None or results is None:
            return "the node is not configured"
        cfg = PlanConfig(seed=int(node.p("seed")), approach_weight=node.approach_weight, miss_weight=node.miss_weight,
                         approach_gate=node.approach_gate, hidden_side=node.hidden_side, choose_by=node.choose_by,
                         cloud=node.cloud_config)
        cfg.set_num_samples(num_samples)
        T_WC, points_S, viewpoint = None, frame.points_S, None
        if points_S is None:
            T_WC = node.camera_pose.T_WC(frame.header.frame_id, frame.header.stamp)  # at the frame's stamp: eye-in-hand
            if T_WC is None:
                return node.camera_pose.missing(frame.header.frame_id)
        else:  # the workspace cube only, as depth_to_cloud_S keeps it
            points_S = points_S[((points_S >= 0.0) & (points_S <= models.occupancy.config.workspace_size_m)).all(1)]
            if not len(points_S):
                return "no grasp: no object in the workspace (the object cloud has no point inside it)"
            if models.reads_depth:
                return ("no grasp: these weights read the depth frame (depth_inputs), which a cloud does not carry: "
                        "subscribe the depth image (mask_topic, or neither topic) instead of cloud_topic")
            if models.reads_view or cfg.hidden_side is not None:  # where the cloud was seen from, at its stamp
                camera_frame = node.p("cloud_camera_frame")
                T_cloud = node.camera_pose.T_WC(camera_frame, frame.header.stamp)
                if T_cloud is None:
                    needs = "these weights read the view" if models.reads_view else "hidden_side_m needs the view"
                    return f"no grasp: {needs}; {node.camera_pose.missing(camera_frame)}"
                viewpoint = camera_centre_S(T_cloud, node.T_WS)
        with self.lock:
            try:
                if T_WC is None:
                    result = plan_points(points_S, models, cfg, viewpoint_S=viewpoint)
                elif extra is not None and extra.frames:  # segmented here (infer_node refuses masks with them)
                    result = plan_frames([CameraFrame(frame.depth_m, frame.K, T_WC), *extra.frames], node.T_WS,
                                         models, cfg)
                else:
                    result = plan(frame.depth_m, frame.K, T_WC, node.T_WS, models, cfg, mask=frame.mask)
            except (EmptyMaskError, InsufficientPointsError) as err:
                return f"no grasp: no object in the workspace ({err})"
            except PerceptionError as err:
                return f"no grasp: {err}"
            except (RuntimeError, ValueError) as err:
                node.get_logger().error(f"inference failed: {err}\n{traceback.format_exc()}")
                return f"inference failed: {err}"
        if node.p("debug_dir") and T_WC is not None:  # a PNG per plan, drawn in the writer's thread
            stamp = frame.header.stamp
            self._plan_images.submit(node.p("debug_dir"), f"plan_{stamp.sec}_{stamp.nanosec:09d}", frame.depth_m,
                                     frame.K, T_WC, node.T_WS, result, frame.mask, models.segmenter.mask)
        header = Header(stamp=frame.header.stamp, frame_id=node.p("workspace_frame"))
        best, candidates = candidate_messages(result, header, int(node.p("max_candidates")), node.candidate_config)
        results.publish(result, header, best, candidates)
        return result
