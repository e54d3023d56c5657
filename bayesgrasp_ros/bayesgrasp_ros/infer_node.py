"""``ros2 run bayesgrasp_ros infer_node``: the posterior-inference node (a lifecycle node).

* **configure** loads the weights (``weights_dir``; empty = the shipped ones) and reads the camera and workspace
  poses; a missing or corrupt weight file fails the transition with the reason in the log.
* **activate** subscribes the depth image and its CameraInfo (sensor-data QoS; an image is used with the CameraInfo
  of the same stamp, which it is checked against) and, with ``mask_topic`` set (the cell's YAML:
  ``/bayesgrasp/mask``), the object mask ``segmentation_node`` publishes for each frame: a frame is used with the mask
  of its stamp, so the segmented depth becomes the cloud here. With ``mask_topic`` empty (the node's own default) the
  node runs the same shipped U-Net itself and needs nothing but a camera. It serves
  ``/bayesgrasp/request_grasp`` (bayesgrasp_interfaces/srv/RequestGrasp). With ``autostart`` (default) the node
  configures and activates itself; otherwise drive it with the lifecycle services.
* A request waits for a depth frame **received after the request** (at most the request's timeout, or
  ``timeout_s``), runs :func:`bayesgrasp_core.posterior.plan` on it and answers the ranked candidates (the MAP and
  the best posterior samples, ranked by log posterior, each grasp once; ``best`` is the MAP, which a sample may
  outrank: :mod:`bayesgrasp_ros.candidates`) with their log posterior, log ratio and log prior. Requests beyond
  ``max_num_samples``, ``max_candidates_limit`` or ``max_timeout_s`` (or with a negative timeout) are answered at
  once with the limit; images beyond ``max_image_pixels`` are dropped (docs/reliability.md).
  Every outcome that is not a grasp is ``success = false`` with the reason: no frame (or only stale ones) in time,
  bad input (encoding, size not matching CameraInfo, no valid depth), an empty workspace, no camera pose.
* It publishes ``/bayesgrasp/grasp`` (PoseStamped of the best candidate, latched), ``/bayesgrasp/grasp_candidates``
  (GraspCandidateArray), ``/bayesgrasp/posterior_samples`` (PoseArray) and ``/bayesgrasp/markers`` (MarkerArray: the
  gripper at the MAP, samples as arrows coloured by score), all in the workspace frame.
* A request with ``map_only`` skips the posterior sampling (the candidates are then the MAP and the ranked prior
  samples); every answer carries the per-stage times (``stage_names`` / ``stage_ms``).
* ``continuous: true`` also plans on every new frame (skipping frames while busy).

Camera callbacks, the service and the continuous timer run in separate callback groups of a multi-threaded executor,
so a long sampling run never blocks the camera. The camera pose T_WC of each frame comes from ``camera_pose_W`` (7
numbers, the optical frame in ``world``) or, when that is unset, from /tf_static (``world_frame`` -> the image's
frame) or the latched PoseStamped on ``camera_pose_topic`` (:mod:`bayesgrasp_ros.camera_pose`).
"""

from __future__ import annotations

import math
import queue
import sys
import threading
import time
import traceback

import numpy as np
from geometry_msgs.msg import Point, PoseArray, PoseStamped, Vector3
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from bayesgrasp_core.frames import pose7_to_matrix
from bayesgrasp_core.perception import EmptyMaskError, InsufficientPointsError, PerceptionError
from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels, PlanConfig, PlanResult, WeightsError, plan
from bayesgrasp_interfaces.msg import GraspCandidateArray
from bayesgrasp_interfaces.srv import RequestGrasp
from bayesgrasp_ros.camera_input import DEFAULT_MAX_IMAGE_PIXELS, DepthCamera, Frame
from bayesgrasp_ros.candidates import CandidateConfig, ranked_rows
from bayesgrasp_ros.camera_pose import CameraPose
from bayesgrasp_ros.conversions import ScoredGrasp, duration_to_seconds, grasp_to_pose, scored_grasp_to_msg
from bayesgrasp_ros.qos import LATCHED, camera_qos
from bayesgrasp_ros.node_main import limit_torch_threads, run_node
from bayesgrasp_ros.params import ParameterError, declare, get
from bayesgrasp_ros.request_limits import RequestLimits, check_request

EXECUTOR_THREADS = 16
"""Threads of the node's executor: the waiting requests, the camera callbacks, the continuous timer."""
THREADS_KEPT_FOR_CALLBACKS = 4
"""Executor threads a full queue of waiting requests leaves to the camera and timer callbacks."""
DRAIN_S = 2.0
"""On deactivate, how long the waiting requests get to be answered before the service is destroyed."""
GRIPPER_OPENING_M = 0.08
"""Pre-grasp opening reported with each candidate (the Franka hand's full opening)."""
class InferNode(LifecycleNode):
    """See the module docstring."""

    def __init__(self) -> None:
        super().__init__("infer_node")
        self._declare()
        self.models: GraspModels | None = None
        self.camera_pose: CameraPose | None = None
        self.T_WS: np.ndarray | None = None
        self.camera = DepthCamera(lambda text: self.get_logger().warn(text, throttle_duration_sec=5.0))
        self._plan_lock = threading.Lock()
        self._handles: list = []
        self._camera_group = MutuallyExclusiveCallbackGroup()
        self._service_group = ReentrantCallbackGroup()
        self._timer_group = MutuallyExclusiveCallbackGroup()
        self._last_continuous_stamp = -1.0
        self._max_pending = min(int(self.p("max_pending_requests")), EXECUTOR_THREADS - THREADS_KEPT_FOR_CALLBACKS)
        self._pending = threading.BoundedSemaphore(max(1, self._max_pending))
        self._pending_count = 0
        self._count_lock = threading.Lock()
        self._viz_queue: queue.Queue = queue.Queue(maxsize=1)
        threading.Thread(target=self._visualization_worker, daemon=True).start()

    # ------------------------------------------------------------------------------------------ parameters
    def _declare(self) -> None:
        self._defaults: dict[str, object] = {}

        def d(name: str, default: object, descriptor: ParameterDescriptor | None = None) -> None:
            # dynamic typing: an integer for a float parameter is accepted (bayesgrasp_ros.params)
            self._defaults[name] = default
            declare(self, name, default, descriptor.description if descriptor else "")
        d("weights_dir", "", ParameterDescriptor(description="weights directory; empty: the shipped default"))
        d("autostart", True)
        d("continuous", False)
        d("timeout_s", 5.0)
        d("num_samples", 320)
        d("max_candidates", 10)
        d("max_markers", 64, ParameterDescriptor(description="sample arrows in the MarkerArray (the best ones)"))
        d("seed", 0)
        d("max_pending_requests", EXECUTOR_THREADS - THREADS_KEPT_FOR_CALLBACKS, ParameterDescriptor(
            description="requests that may wait at once; more are answered busy (success = false) at once"))
        d("torch_threads", 1, ParameterDescriptor(description="torch intra-op threads (node_main.limit_torch_threads)"))
        d("camera_qos", "sensor_data", ParameterDescriptor(description="sensor_data (best effort) or reliable"))
        d("image_topic", "/camera/depth/image_raw")
        d("camera_info_topic", "/camera/depth/camera_info")
        d("camera_pose_topic", "/camera/depth/pose", ParameterDescriptor(
            description="latched PoseStamped of the optical frame in world, if /tf_static lacks it; empty: none"))
        d("world_frame", "world")
        d("mask_topic", "", ParameterDescriptor(description="segmentation_node's mask (mono8, the depth's stamp); "
                                                             "empty: segment in this node"))
        # typed without a default: unset means "from the topic" (its value is None until set)
        self._camera_pose_W = declare(self, "camera_pose_W", None, "[x, y, z, qx, qy, qz, qw] of the optical frame "
                                      "in world; unset: topic", float_array=True)
        limits, candidates = RequestLimits(), CandidateConfig()
        d("max_num_samples", limits.max_num_samples, ParameterDescriptor(description="num_samples beyond: refused"))
        d("max_candidates_limit", limits.max_candidates_limit, ParameterDescriptor(
            description="max_candidates beyond: refused"))
        d("max_timeout_s", limits.max_timeout_s, ParameterDescriptor(description="a longer timeout: refused"))
        d("max_image_pixels", DEFAULT_MAX_IMAGE_PIXELS, ParameterDescriptor(description="larger images: dropped"))
        d("dedup_position_m", candidates.dedup_position_m)
        d("dedup_yaw_rad", candidates.dedup_yaw_rad)
        d("workspace_pose_W", [0.35, -0.15, -0.05, 0.0, 0.0, 0.0, 1.0])
        d("workspace_frame", "workspace")
        d("grasp_topic", "/bayesgrasp/grasp")
        d("candidates_topic", "/bayesgrasp/grasp_candidates")
        d("samples_topic", "/bayesgrasp/posterior_samples")
        d("markers_topic", "/bayesgrasp/markers")
        d("service", "/bayesgrasp/request_grasp")

    def p(self, name: str):  # noqa: ANN201 - a parameter's value
        if name not in self._defaults:
            return self.get_parameter(name).value
        return get(self, name, self._defaults[name])

    # ------------------------------------------------------------------------------------------- lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        weights = self.p("weights_dir") or str(DEFAULT_WEIGHTS_DIR)
        try:
            limit_torch_threads(int(self.p("torch_threads")))
            self.models = GraspModels.load(weights)
            self.T_WS = pose7_to_matrix(self.p("workspace_pose_W"))
            self._camera_qos = camera_qos(self.p("camera_qos"))
            self.camera_pose = CameraPose(self._camera_pose_W, self.p("world_frame"), self.p("camera_pose_topic"))
            self.camera.require_mask = bool(self.p("mask_topic"))
            self.camera.max_image_pixels = int(self.p("max_image_pixels"))
            self.limits = RequestLimits(int(self.p("max_num_samples")), int(self.p("max_candidates_limit")),
                                        float(self.p("max_timeout_s")))
            self.candidate_config = CandidateConfig(float(self.p("dedup_position_m")), float(self.p("dedup_yaw_rad")))
            for name in ("timeout_s",):
                if not self.p(name) > 0:
                    raise ValueError(f"{name} must be > 0")
        except (WeightsError, ValueError, OSError, ParameterError) as err:
            self.get_logger().error(f"configure failed: {err}")
            return TransitionCallbackReturn.FAILURE
        self.grasp_pub = self.create_lifecycle_publisher(PoseStamped, self.p("grasp_topic"), LATCHED)
        self.candidates_pub = self.create_lifecycle_publisher(GraspCandidateArray, self.p("candidates_topic"), LATCHED)
        self.samples_pub = self.create_lifecycle_publisher(PoseArray, self.p("samples_topic"), LATCHED)
        self.markers_pub = self.create_lifecycle_publisher(MarkerArray, self.p("markers_topic"), LATCHED)
        self.get_logger().info(f"configured: weights {weights}, camera pose "
                               f"{self.camera_pose.describe()}, "
                               f"mask {self.p('mask_topic') or 'segmented here'}")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.camera.resume()
        self._handles = [
            self.create_subscription(Image, self.p("image_topic"), self.camera.on_image, self._camera_qos,
                                     callback_group=self._camera_group),
            self.create_subscription(CameraInfo, self.p("camera_info_topic"), self.camera.on_info, self._camera_qos,
                                     callback_group=self._camera_group),
            self.create_service(RequestGrasp, self.p("service"), self._on_request, callback_group=self._service_group),
        ]
        if self.p("mask_topic"):
            self._handles.append(self.create_subscription(Image, self.p("mask_topic"), self.camera.on_mask,
                                                          self._camera_qos, callback_group=self._camera_group))
        self._handles += self.camera_pose.subscribe(self, self._camera_group)
        if self.p("continuous"):
            self._handles.append(self.create_timer(0.05, self._continuous, callback_group=self._timer_group))
        self.get_logger().info(f"active: serving {self.p('service')}")
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Answer the waiting requests ("deactivated", at once) before the service goes away."""
        self.camera.interrupt("the node was deactivated (lifecycle); send the request again once it is active")
        end = time.monotonic() + DRAIN_S
        while self._pending_count > 0 and time.monotonic() < end:
            time.sleep(0.01)
        self._destroy_handles()
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._destroy_handles()
        for pub in (self.grasp_pub, self.candidates_pub, self.samples_pub, self.markers_pub):
            self.destroy_lifecycle_publisher(pub)
        self.models = None
        return TransitionCallbackReturn.SUCCESS

    def _destroy_handles(self) -> None:
        for h in self._handles:
            if hasattr(h, "srv_name"):
                self.destroy_service(h)
            elif hasattr(h, "timer_period_ns"):
                self.destroy_timer(h)
            else:
                self.destroy_subscription(h)
        self._handles = []

    # ------------------------------------------------------------------------------------------ camera input
    # ----------------------------------------------------------------------------------------------- service
    def _on_request(self, request: RequestGrasp.Request, response: RequestGrasp.Response) -> RequestGrasp.Response:
        """Answer one request; at most max_pending_requests wait at a time, so that the executor always has threads
        left for the camera callbacks (a request blocks its thread while it waits for a frame and for the plan)."""
        invalid = check_request(request.num_samples, request.max_candidates, request.timeout.sec,
                                request.timeout.nanosec, self.limits) if self.models is not None else None
        if invalid:
            response.success, response.message = False, invalid
            return response
        if not self._pending.acquire(blocking=False):
            response.success = False
            response.message = (f"busy: {self._max_pending} requests are already waiting (max_pending_requests); "
                                "try again")
            return response
        with self._count_lock:
            self._pending_count += 1
        try:
            return self._answer(request, response)
        except Exception as err:  # noqa: BLE001 - no request may stop the node; the reason goes back
            self.get_logger().error(f"request failed: {err}\n{traceback.format_exc()}")
            response.success, response.message = False, f"inference failed: {type(err).__name__}: {err}"
            return response
        finally:
            with self._count_lock:
                self._pending_count -= 1
            self._pending.release()

    def _answer(self, request: RequestGrasp.Request, response: RequestGrasp.Response) -> RequestGrasp.Response:
        t_request = time.monotonic()
        timeout = duration_to_seconds(request.timeout) or float(self.p("timeout_s"))
        frame = self.camera.wait_for_frame(t_request, timeout)
        if frame is None and self.camera.interrupted:
            response.success, response.message = False, f"not answered: {self.camera.interrupted}"
            return response
        if frame is None:
            response.success = False
            response.message = f"no depth frame newer than the request within {timeout:.2f} s ({self.camera.staleness()})"
            return response
        response.observation_stamp = frame.header.stamp
        wait_ms = 1000.0 * (time.monotonic() - t_request)
        num_samples = 0 if request.map_only else (request.num_samples or int(self.p("num_samples")))
        max_candidates = request.max_candidates or int(self.p("max_candidates"))
        outcome = self._plan(frame, num_samples, max_candidates)
        if isinstance(outcome, str):
            response.success, response.message = False, outcome
            return response
        result, (best, candidates), elapsed_ms = outcome
        response.success = True
        response.best = best
        response.candidates = candidates
        response.message = (f"ok: MAP log posterior {result.log_posterior_map:.2f}, {len(result.samples)} samples, "
                            f"{elapsed_ms:.0f} ms")
        stages = {"wait_for_frame": wait_ms, **{k: v for k, v in result.timings_ms.items() if k != "frame_to_map"},
                  "plan_total": elapsed_ms}
        response.stage_names, response.stage_ms = list(stages), [float(v) for v in stages.values()]
        return response

    def _plan(self, frame: Frame, num_samples: int, max_candidates: int) -> tuple[PlanResult, list, float] | str:
        """plan() on the frame (num_samples = 0: no posterior sampling), publish the grasp and the candidates, and
        hand the samples and markers to the visualization thread; the reason as a string when there is no grasp."""
        if self.models is None:
            return "the node is not configured"
        T_WC = self.camera_pose.T_WC(frame.header.frame_id)
        if T_WC is None:
            return self.camera_pose.missing(frame.header.frame_id)
        cfg = PlanConfig(seed=int(self.p("seed")))
        kept = cfg.posterior_hmc.num_transitions - cfg.posterior_hmc.burn_in
        cfg.posterior_chains = math.ceil(num_samples / max(1, kept))
        t0 = time.perf_counter()
        with self._plan_lock:
            try:
                result = plan(frame.depth_m, frame.K, T_WC, self.T_WS, self.models, cfg, mask=frame.mask)
            except (EmptyMaskError, InsufficientPointsError) as err:
                return f"no grasp: no object in the workspace ({err})"
            except PerceptionError as err:
                return f"no grasp: {err}"
            except (RuntimeError, ValueError) as err:
                self.get_logger().error(f"inference failed: {err}\n{traceback.format_exc()}")
                return f"inference failed: {err}"
        h_header = Header(stamp=frame.header.stamp, frame_id=self.p("workspace_frame"))
        best, candidates = self._candidates(result, h_header, max_candidates)
        self.grasp_pub.publish(best.pose)
        self.candidates_pub.publish(GraspCandidateArray(header=h_header, candidates=candidates))
        self._visualize(result, h_header)
        elapsed_ms = 1000.0 * (time.perf_counter() - t0)
        return result, (best, candidates), elapsed_ms

    def _continuous(self) -> None:
        frame = self.camera.frame
        if frame is None or frame.received_s == self._last_continuous_stamp or self._plan_lock.locked():
            return
        self._last_continuous_stamp = frame.received_s
        outcome = self._plan(frame, int(self.p("num_samples")), int(self.p("max_candidates")))
        if isinstance(outcome, str):
            self.get_logger().info(outcome, throttle_duration_sec=5.0)

    # -------------------------------------------------------------------------------------------- publishing
    def _candidates(self, result: PlanResult, h_header: Header, max_candidates: int) -> tuple:
        """(the MAP, the ranked unique candidates) as GraspCandidate messages in the workspace frame
        (:mod:`bayesgrasp_ros.candidates`)."""
        best, rows = ranked_rows(result, max_candidates, self.candidate_config)
        to_msg = lambda r: scored_grasp_to_msg(ScoredGrasp(tuple(r.h[:3]), r.yaw, GRIPPER_OPENING_M,  # noqa: E731
                                                           r.log_posterior, r.log_ratio, r.log_prior), h_header)
        return to_msg(best), [to_msg(r) for r in rows]

    def _visualize(self, result: PlanResult, h_header: Header) -> None:
        """Queue the samples (PoseArray) and markers for the visualization thread; a newer result replaces one not
        yet published. Building a few hundred messages in Python takes longer than the inference (measured: ~0.8 s
        for 320 samples on the service path), so it stays off the answer's path."""
        try:
            self._viz_queue.get_nowait()
        except queue.Empty:
            pass
        self._viz_queue.put_nowait((result, h_header))

    def _visualization_worker(self) -> None:
        while True:
            result, h_header = self._viz_queue.get()
            try:
                samples, _ = _shown_samples(result)
                self.samples_pub.publish(PoseArray(header=h_header, poses=[
                    grasp_to_pose(tuple(float(v) for v in h[:3]), math.atan2(h[4], h[3])) for h in samples]))
                self.markers_pub.publish(self._markers(result, h_header))
            except Exception as err:  # noqa: BLE001 - a visualization error must not stop the thread
                self.get_logger().warn(f"visualization not published: {err}", throttle_duration_sec=5.0)

    def _markers(self, result: PlanResult, header: Header) -> MarkerArray:
        """The gripper at the MAP (finger lines) and the samples as arrows coloured from red (low) to green (high)."""
        delete_all = Marker(header=header, action=Marker.DELETEALL)
        gripper = Marker(header=header, ns="map_gripper", id=0, type=Marker.LINE_LIST, action=Marker.ADD,
                         pose=grasp_to_pose(tuple(result.h_map[:3]), math.atan2(result.h_map[4], result.h_map[3])),
                         scale=Vector3(x=0.004), color=ColorRGBA(r=0.1, g=0.4, b=1.0, a=1.0))
        half, depth = 0.5 * GRIPPER_OPENING_M, 0.05
        for a, b in (((-half, 0, 0), (-half, 0, -depth)), ((half, 0, 0), (half, 0, -depth)),
                     ((-half, 0, -depth), (half, 0, -depth)), ((0, 0, -depth), (0, 0, -depth - 0.05))):
            # in the TCP frame: fingers along the closing axis (y of the TCP), pointing back along -z (up in S)
            gripper.points += [Point(x=0.0, y=float(a[0]), z=float(a[2])), Point(x=0.0, y=float(b[0]), z=float(b[2]))]
        samples, scores = _shown_samples(result)
        samples, scores = samples[: int(self.p("max_markers"))], scores[: int(self.p("max_markers"))]
        lo, hi = float(np.min(scores)), float(np.max(scores))
        arrows = []
        for k, (h, s) in enumerate(zip(samples, scores)):
            w = 0.0 if hi <= lo else (float(s) - lo) / (hi - lo)
            arrows.append(Marker(header=header, ns="samples", id=k, type=Marker.ARROW, action=Marker.ADD,
                                 pose=grasp_to_pose(tuple(float(v) for v in h[:3]), math.atan2(h[4], h[3])),
                                 scale=Vector3(x=0.03, y=0.002, z=0.002), color=ColorRGBA(r=1.0 - w, g=w, b=0.0, a=0.6)))
        return MarkerArray(markers=[delete_all, gripper, *arrows])


def _shown_samples(result: PlanResult) -> tuple[np.ndarray, np.ndarray]:
    """The samples published (N, 5) with their log posteriors (N,), best first: the posterior's, or the prior's
    without them."""
    if len(result.samples):
        return result.samples, result.sample_log_posterior
    order = np.argsort(-result.prior_log_posterior)
    return result.prior_samples[order], result.prior_log_posterior[order]


def _autostart(node: InferNode) -> int:
    """configure + activate when the autostart parameter is set; 1 when configure fails (the node stays up)."""
    if not node.p("autostart"):
        return 0
    if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
        node.get_logger().error("autostart: configure failed; the node stays unconfigured (see above)")
        return 1
    node.trigger_activate()
    return 0


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run bayesgrasp_ros infer_node``."""
    return run_node(InferNode, "infer_node", threads=EXECUTOR_THREADS, on_start=_autostart, args=args)


if __name__ == "__main__":
    sys.exit(main())
