"""``ros2 run bayesgrasp_ros infer_node``: the posterior-inference node (a lifecycle node).

* **configure** loads the weights (``weights_dir``; empty = the shipped ones) and reads the camera and workspace
  poses; a missing or corrupt weight file fails the transition with the reason in the log.
* **activate** subscribes its input and serves ``/bayesgrasp/request_grasp`` (bayesgrasp_interfaces/srv/RequestGrasp).
  Three inputs, one per deployment (docs/latency.md):

  - ``cloud_topic`` set (``/bayesgrasp/object_points``; the fastest, what the latency benchmark measures): the object
    cloud ``segmentation_node`` computes, already in the workspace frame (2048 points, 24 kB; an empty cloud means
    no object). No depth image or mask reaches this node, and no camera pose unless the weights read the view
    (``view_inputs``): then the pose of ``cloud_camera_frame`` at the cloud's stamp says where it was seen from. A
    cloud counts as received when its depth frame was (its stamp), so freshness means the same as on the depth paths.
    Weights whose members read the depth frame (``depth_inputs``) refuse this input, with the reason in the answer.
  - ``mask_topic`` set (``/bayesgrasp/mask``; what ``ros2 run bayesgrasp_ros cell`` and the launch file set): the
    depth image and CameraInfo (sensor-data QoS, paired by stamp and checked) with the mask of the same stamp; the
    cloud is computed here with the camera pose.
  - both empty (the node's own default): the depth image only; the node runs the shipped U-Net itself.

  ``extra_cameras`` (namespaces ``N`` with ``N/image_raw``, ``N/camera_info``; depth input segmented here only) adds
  further cameras: a plan pools every camera's object cloud (:mod:`bayesgrasp_ros.extra_cameras`), and a camera
  without a frame within ``extra_camera_wait_s`` is left out with the reason in the answer.

  With ``autostart`` (default) the node configures and activates itself; otherwise drive the lifecycle services.
* **Frame freshness**: a request is answered on a frame **received after the request** (at most the request's
  timeout, or ``timeout_s``): the safe default for a cell, where the arm must be out of view. A request's
  ``max_frame_age`` (or the ``max_frame_age_s`` parameter when the request gives 0) > 0 accepts at once the newest
  frame received at most that long before the request. The answer's ``observation_stamp`` names the frame used.
* **Shared plans**: requests answerable from the same frame with the same settings (num_samples / map_only) share one
  plan (:mod:`bayesgrasp_ros.plan_cache`, ``shared_plan = true`` in the answers that reused it).
* It runs :func:`bayesgrasp_core.posterior.plan` (:func:`~bayesgrasp_core.posterior.plan_points` on a cloud) and
  answers the ranked candidates (the MAP and the best posterior samples, each grasp once, by descending score: the
  log posterior minus ``approach_weight`` x the occupancy of the hand's swept volume, :mod:`bayesgrasp_core.plan_types`;
  ``best`` is the first, or the MAP with ``approach_weight`` 0, the paper's choice, which a sample may then outrank;
  ``hidden_side_m`` > 0 adds the MAP ascent's end points and puts the candidates whose approach hits the object cloud
  continued that far behind itself last, ``best`` the first free one: :mod:`bayesgrasp_core.approach`; ``choose_by``
  ``success_odds_sampled`` (served) puts the MAP ascent's end points and the plan's samples first, by the ratio's
  success odds from both heads, ``best`` the first; ``success_odds`` the end points alone:
  :mod:`bayesgrasp_core.candidates`)
  with their log posterior, log ratio, log prior, approach occupancy, score and success probability, and the per-stage
  times
  (``stage_names`` / ``stage_ms``). ``map_only`` skips the posterior sampling. Requests beyond ``max_num_samples``,
  ``max_candidates_limit`` or ``max_timeout_s`` (or with a negative timeout or frame age) are answered at once with
  the limit; images beyond ``max_image_pixels`` and clouds beyond ``max_cloud_points`` are dropped
  (docs/reliability.md). Every outcome that is not a grasp is ``success = false`` with the reason.
* It publishes ``/bayesgrasp/grasp``, ``/bayesgrasp/grasp_candidates``, ``/bayesgrasp/posterior_samples`` and
  ``/bayesgrasp/markers`` (:mod:`bayesgrasp_ros.visualisation`), all in the workspace frame.
* ``continuous: true`` also plans on every new frame (skipping frames while busy).

Camera callbacks, the service and the continuous timer run in separate callback groups of a multi-threaded executor,
so a long sampling run never blocks the camera. The camera pose T_WC of each frame comes from ``camera_pose_W`` or
/tf_static or the latched PoseStamped on ``camera_pose_topic`` (:mod:`bayesgrasp_ros.camera_pose`).
"""

from __future__ import annotations

import math
import sys
import threading
import time
import traceback

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import CameraInfo, Image, PointCloud2
from std_msgs.msg import Header

from bayesgrasp_core.approach import HiddenSide
from bayesgrasp_core.candidates import DEFAULT_MAX_CANDIDATES, CandidateConfig
from bayesgrasp_core.depth_scale import served_table_scale
from bayesgrasp_core.frames import pose7_to_matrix
from bayesgrasp_core.perception import CloudConfig
from bayesgrasp_core.plan_types import SERVED_CHOICE, SERVED_TABLE_SCALE
from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels, PlanConfig, WeightsError
from bayesgrasp_interfaces.srv import RequestGrasp
from bayesgrasp_ros.camera_input import DEFAULT_MAX_CLOUD_POINTS, DEFAULT_MAX_IMAGE_PIXELS, DepthCamera
from bayesgrasp_ros.camera_pose import CameraPose
from bayesgrasp_ros.conversions import duration_to_seconds
from bayesgrasp_ros.extra_cameras import DEFAULT_EXTRA_CAMERA_WAIT_S, ExtraCameras
from bayesgrasp_ros.frame_planner import FramePlanner
from bayesgrasp_ros.node_main import limit_torch_threads, run_node
from bayesgrasp_ros.params import ParameterError, declare, get, string_list
from bayesgrasp_ros.plan_cache import DEFAULT_CAPACITY
from bayesgrasp_ros.qos import camera_qos
from bayesgrasp_ros.request_limits import RequestLimits, check_frame_age, check_request
from bayesgrasp_ros.visualisation import ResultPublisher, candidate_messages

EXECUTOR_THREADS = 16
"""Threads of the node's executor: the waiting requests, the camera callbacks, the continuous timer."""
THREADS_KEPT_FOR_CALLBACKS = 4
"""Executor threads a full queue of waiting requests leaves to the camera and timer callbacks."""
DRAIN_S = 2.0
"""On deactivate, how long the waiting requests get to be answered before the service is destroyed."""
CONTINUOUS_PERIOD_S = 0.05
"""How often the continuous mode looks for a new frame."""


def declare_parameters(node: LifecycleNode) -> dict[str, object]:
    """Declare infer_node's parameters (config/infer_node.yaml); the defaults by name."""
    defaults: dict[str, object] = {}

    def d(name: str, default: object, description: str = "") -> None:
        defaults[name] = default  # dynamic typing: an integer for a float parameter is accepted (params.py)
        declare(node, name, default, description)

    limits, candidates = RequestLimits(), CandidateConfig()
    for name, default, description in (
            ("weights_dir", "", "weights directory; empty: the shipped default"), ("autostart", True, ""),
            ("continuous", False, ""), ("timeout_s", 5.0, ""), ("num_samples", 320, ""),
            ("max_candidates", DEFAULT_MAX_CANDIDATES, ""),
            ("max_markers", 64, "sample arrows in the MarkerArray (the best ones)"), ("seed", 0, ""),
            ("max_pending_requests", EXECUTOR_THREADS - THREADS_KEPT_FOR_CALLBACKS,
             "requests that may wait at once; more are answered busy (success = false) at once"),
            ("torch_threads", 1, "torch intra-op threads (node_main.limit_torch_threads)"),
            ("camera_qos", "sensor_data", "sensor_data (best effort) or reliable"),
            ("image_topic", "/camera/depth/image_raw", ""), ("camera_info_topic", "/camera/depth/camera_info", ""),
            ("camera_pose_topic", "/camera/depth/pose",
             "latched PoseStamped of the optical frame in world, if /tf_static lacks it; empty: none"),
            ("world_frame", "world", ""),
            ("mask_topic", "", "segmentation_node's mask (mono8, the depth's stamp); empty: segment in this node"),
            ("cloud_topic", "", "segmentation_node's object cloud (workspace frame); set: plan on it, no depth"),
            ("cloud_camera_frame", "camera_depth_optical_frame",
             "the optical frame the object clouds were seen from: weights that read the view need its pose"),
            ("max_frame_age_s", 0.0, "a request giving max_frame_age 0 uses this; 0: a frame after the request"),
            ("plan_cache_size", DEFAULT_CAPACITY, "plans kept for requests on the same frame and settings"),
            ("max_num_samples", limits.max_num_samples, "num_samples beyond: refused"),
            ("max_candidates_limit", limits.max_candidates_limit, "max_candidates beyond: refused"),
            ("max_timeout_s", limits.max_timeout_s, "a longer timeout: refused"),
            ("max_image_pixels", DEFAULT_MAX_IMAGE_PIXELS, "larger images: dropped"),
            ("max_cloud_points", DEFAULT_MAX_CLOUD_POINTS, "larger object clouds: dropped"),
            ("dedup_position_m", candidates.dedup_position_m, ""), ("dedup_yaw_rad", candidates.dedup_yaw_rad, ""),
            ("approach_weight", PlanConfig.approach_weight,
             "lambda of the candidates' ranking: log posterior - lambda x the occupancy of the hand's swept volume "
             "(bayesgrasp_core.plan_types); 0: by log posterior, the MAP is the best grasp (the paper's)"),
            ("miss_weight", PlanConfig.miss_weight,
             "mu of the ranking's miss term: - mu x (1 - the occupancy between the open fingers); 0: off"),
            ("approach_gate", 0.0,
             "tau in (0, 1): candidates whose swept volume's occupancy exceeds it rank behind the others, the best "
             "grasp is the first free one (bayesgrasp_core.plan_types, the benchmark's full_gated); 0: no gate"),
            ("hidden_side_m", 0.0,
             "metres each object is assumed to extend behind what the camera saw: candidates (the MAP ascent's end "
             "points among them) whose approach hits the object cloud so continued rank behind the others, the best "
             "grasp is the first free one (bayesgrasp_core.approach, the benchmark's full_hidden_modes); 0: off"),
            ("choose_by", SERVED_CHOICE,
             "the best grasp: 'success_odds_sampled' (served), the candidate of highest success odds from both heads "
             "of the ratio among the MAP ascent's end points and the plan's samples (the gHMC samples a request asks "
             "for, else the prior's; bayesgrasp_core.candidates, the benchmark's full_margin_ghmc; alone, without a "
             "weight, gate or hidden side), 'success_odds', the same among the end points only (full_margin), or "
             "'posterior', the MAP (the paper's; with a weight, gate or hidden side the first of the ranking)"),
            ("table_depth_scale", SERVED_TABLE_SCALE,
             "read each depth frame's scale error off the table pixels and undo it before the cloud "
             "(bayesgrasp_core.depth_scale; the benchmark's *_table_scale methods); depth inputs only"),
            ("table_height_S_m", PlanConfig.table_height_m, "the table top's height in the workspace frame (metres)"),
            ("extra_camera_wait_s", DEFAULT_EXTRA_CAMERA_WAIT_S,
             "how long a request waits for the extra cameras' frames once the first camera's is in"),
            ("workspace_pose_W", [0.35, -0.15, -0.05, 0.0, 0.0, 0.0, 1.0], ""), ("workspace_frame", "workspace", ""),
            ("grasp_topic", "/bayesgrasp/grasp", ""), ("candidates_topic", "/bayesgrasp/grasp_candidates", ""),
            ("samples_topic", "/bayesgrasp/posterior_samples", ""), ("markers_topic", "/bayesgrasp/markers", ""),
            ("service", "/bayesgrasp/request_grasp", ""),
            ("debug_dir", "", "write a PNG of every plan into this directory (docs/visualisation.md; depth inputs "
             "only: a cloud frame has no image to draw); empty: off")):
        d(name, default, description)
    return defaults


class InferNode(LifecycleNode):
    """See the module docstring."""

    def __init__(self) -> None:
        super().__init__("infer_node")
        self._defaults = declare_parameters(self)
        # typed without a default: unset means "from the topic" (its value is None until set)
        self._camera_pose_W = declare(self, "camera_pose_W", None, "[x, y, z, qx, qy, qz, qw] of the optical frame "
                                      "in world; unset: topic", float_array=True)
        self._extra_namespaces = declare(self, "extra_cameras", None, "further depth cameras: namespaces N with "
                                         "N/image_raw, N/camera_info (pose: TF, else N/pose); unset: none")
        self.models: GraspModels | None = None
        self.approach_weight: float = PlanConfig.approach_weight
        self.choose_by: str = SERVED_CHOICE
        self.miss_weight: float = PlanConfig.miss_weight
        self.approach_gate: float | None = PlanConfig.approach_gate
        self.hidden_side: HiddenSide | None = PlanConfig.hidden_side
        self.cloud_config = CloudConfig()
        self.camera_pose: CameraPose | None = None
        self.extra = ExtraCameras([], "world", self._warn, DEFAULT_MAX_IMAGE_PIXELS, None)
        self.results: ResultPublisher | None = None
        self.camera = DepthCamera(self._warn)
        self.planner = FramePlanner(self, DEFAULT_CAPACITY)
        self._handles: list = []
        self._camera_group, self._timer_group = MutuallyExclusiveCallbackGroup(), MutuallyExclusiveCallbackGroup()
        self._service_group = ReentrantCallbackGroup()
        self._last_continuous_stamp = -1.0
        self._max_pending = min(int(self.p("max_pending_requests")), EXECUTOR_THREADS - THREADS_KEPT_FOR_CALLBACKS)
        self._pending = threading.BoundedSemaphore(max(1, self._max_pending))
        self._pending_count, self._count_lock = 0, threading.Lock()

    def _warn(self, text: str) -> None:
        self.get_logger().warn(text, throttle_duration_sec=5.0)

    def p(self, name: str):  # noqa: ANN201 - a parameter's value
        return get(self, name, self._defaults[name]) if name in self._defaults else self.get_parameter(name).value

    # ------------------------------------------------------------------------------------------- lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        weights = self.p("weights_dir") or str(DEFAULT_WEIGHTS_DIR)
        try:
            limit_torch_threads(int(self.p("torch_threads")))
            self.models = GraspModels.load(weights)
            self.T_WS = pose7_to_matrix(self.p("workspace_pose_W"))
            self._camera_qos = camera_qos(self.p("camera_qos"))
            self.camera_pose = CameraPose(self._camera_pose_W, self.p("world_frame"), self.p("camera_pose_topic"))
            extra = string_list("extra_cameras", self._extra_namespaces)
            if extra and (self.p("mask_topic") or self.p("cloud_topic")):
                raise ValueError("extra_cameras needs the depth input segmented here: leave mask_topic and "
                                 "cloud_topic empty")
            self.extra = ExtraCameras(extra, self.p("world_frame"), self._warn, int(self.p("max_image_pixels")),
                                      self.camera_pose, self.p("image_topic"))
            self.camera.require_mask = bool(self.p("mask_topic")) and not self.p("cloud_topic")
            self.camera.max_image_pixels = int(self.p("max_image_pixels"))
            self.camera.max_cloud_points = int(self.p("max_cloud_points"))
            self.camera.cloud_frame = str(self.p("workspace_frame"))
            self.camera.stamp_clock = lambda: self.get_clock().now().nanoseconds * 1e-9  # a cloud's depth frame time
            self.limits = RequestLimits(int(self.p("max_num_samples")), int(self.p("max_candidates_limit")),
                                        float(self.p("max_timeout_s")))
            self.candidate_config = CandidateConfig(float(self.p("dedup_position_m")), float(self.p("dedup_yaw_rad")))
            self.planner = FramePlanner(self, int(self.p("plan_cache_size")))
            gate = float(self.p("approach_gate"))
            hidden_m = float(self.p("hidden_side_m"))
            if not (math.isfinite(hidden_m) and hidden_m >= 0.0):
                raise ValueError(f"hidden_side_m must be finite and >= 0 (0: off), got {hidden_m}")
            checked = PlanConfig(approach_weight=float(self.p("approach_weight")),
                                 miss_weight=float(self.p("miss_weight")),
                                 approach_gate=None if gate == 0.0 else gate,
                                 hidden_side=HiddenSide(depth_m=hidden_m) if hidden_m > 0.0 else None,
                                 choose_by=str(self.p("choose_by")))  # refuses bad values with the reason
            self.cloud_config = CloudConfig(table_scale=served_table_scale(bool(self.p("table_depth_scale")),
                                                                           float(self.p("table_height_S_m"))))
            self.approach_weight, self.miss_weight = checked.approach_weight, checked.miss_weight
            self.approach_gate, self.hidden_side, self.choose_by = (checked.approach_gate, checked.hidden_side,
                                                                    checked.choose_by)
            if not (self.p("timeout_s") > 0 and self.p("max_frame_age_s") >= 0 and self.p("extra_camera_wait_s") >= 0):
                raise ValueError("timeout_s must be > 0, max_frame_age_s and extra_camera_wait_s >= 0")
        except (WeightsError, ValueError, OSError, ParameterError) as err:
            self.get_logger().error(f"configure failed: {err}")
            return TransitionCallbackReturn.FAILURE
        self.results = ResultPublisher(self, self.p("grasp_topic"), self.p("candidates_topic"), self.p("samples_topic"),
                                       self.p("markers_topic"), int(self.p("max_markers")))
        source = (f"object cloud {self.p('cloud_topic')}" if self.p("cloud_topic") else
                  f"mask {self.p('mask_topic')}" if self.p("mask_topic") else "segmented here")
        source += f", extra cameras {list(self.extra.namespaces)}" if len(self.extra) else ""
        self.get_logger().info(f"configured: weights {weights}, camera pose {self.camera_pose.describe()}, {source}")
        if self.p("cloud_topic") and self.models.reads_depth:
            self.get_logger().warning("these weights read the depth frame (depth_inputs), which the object cloud "
                                      "does not carry: every request will be refused; subscribe the depth image")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.camera.resume()
        self.extra.resume()
        sub = lambda kind, topic, cb: self.create_subscription(  # noqa: E731
            kind, self.p(topic), cb, self._camera_qos, callback_group=self._camera_group)
        self._handles = [self.create_service(RequestGrasp, self.p("service"), self._on_request,
                                             callback_group=self._service_group)]
        if self.p("cloud_topic"):
            self._handles.append(sub(PointCloud2, "cloud_topic", self.camera.on_cloud))
            if self.models.reads_view:  # the clouds' viewpoint comes from the camera's pose
                self._handles += self.camera_pose.subscribe(self, self._camera_group)
        else:
            self._handles += [sub(Image, "image_topic", self.camera.on_image),
                              sub(CameraInfo, "camera_info_topic", self.camera.on_info)]
            if self.p("mask_topic"):
                self._handles.append(sub(Image, "mask_topic", self.camera.on_mask))
            self._handles += self.camera_pose.subscribe(self, self._camera_group)
            self._handles += self.extra.subscribe(self, self._camera_qos, self._camera_group)  # after: shares its TF
        if self.p("continuous"):
            self._handles.append(self.create_timer(CONTINUOUS_PERIOD_S, self._continuous,
                                                   callback_group=self._timer_group))
        self.get_logger().info(f"active: serving {self.p('service')}")
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Answer the waiting requests ("deactivated", at once) before the service goes away."""
        reason = "the node was deactivated (lifecycle); send the request again once it is active"
        self.camera.interrupt(reason)
        self.extra.interrupt(reason)
        end = time.monotonic() + DRAIN_S
        while self._pending_count > 0 and time.monotonic() < end:
            time.sleep(0.01)
        self._destroy_handles()
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._destroy_handles()
        if self.results is not None:
            self.results.destroy()
        self.results, self.models = None, None
        self.planner.cache.clear()
        return TransitionCallbackReturn.SUCCESS

    def _destroy_handles(self) -> None:
        for h in self._handles:
            kind = "service" if hasattr(h, "srv_name") else "timer" if hasattr(h, "timer_period_ns") else "subscription"
            getattr(self, f"destroy_{kind}")(h)
        self._handles = []

    # ----------------------------------------------------------------------------------------------- service
    def _on_request(self, request: RequestGrasp.Request, response: RequestGrasp.Response) -> RequestGrasp.Response:
        """Answer one request; at most max_pending_requests wait at a time, so that the executor always has threads
        left for the camera callbacks (a request blocks its thread while it waits for a frame and for the plan)."""
        invalid = (check_request(request.num_samples, request.max_candidates, request.timeout.sec,
                                 request.timeout.nanosec, self.limits)
                   or check_frame_age(request.max_frame_age.sec, request.max_frame_age.nanosec)
                   if self.models is not None else None)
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
        max_age = duration_to_seconds(request.max_frame_age) or float(self.p("max_frame_age_s"))
        frame = self.camera.wait_for_frame(t_request, timeout, max_age)
        if frame is None:
            response.success = False
            response.message = (f"not answered: {self.camera.interrupted}" if self.camera.interrupted else
                                f"no depth frame newer than the request within {timeout:.2f} s "
                                f"({self.camera.staleness()})")
            return response
        response.observation_stamp = frame.header.stamp
        wait_ms = 1000.0 * (time.monotonic() - t_request)
        num_samples = 0 if request.map_only else (request.num_samples or int(self.p("num_samples")))
        t_extra = time.monotonic()
        extra = (self.extra.views(t_request, max_age, min(float(self.p("extra_camera_wait_s")),
                                                          max(0.0, t_request + timeout - t_extra)))
                 if len(self.extra) else None)
        extra_ms = {"wait_for_extra_cameras": 1000.0 * (time.monotonic() - t_extra)} if extra is not None else {}
        t0 = time.perf_counter()
        outcome, response.shared_plan = self.planner.plan(frame, num_samples, extra)
        if isinstance(outcome, str):
            response.success, response.message = False, outcome
            return response
        header = Header(stamp=frame.header.stamp, frame_id=self.p("workspace_frame"))
        response.best, response.candidates = candidate_messages(
            outcome, header, request.max_candidates or int(self.p("max_candidates")), self.candidate_config)
        elapsed_ms = 1000.0 * (time.perf_counter() - t0)
        response.success = True
        response.message = (f"ok: MAP log posterior {outcome.log_posterior_map:.2f}, {len(outcome.samples)} samples, "
                            f"{elapsed_ms:.0f} ms" + (" (shared plan)" if response.shared_plan else "")
                            + (extra.note() if extra is not None else ""))
        stages = {"wait_for_frame": wait_ms, **extra_ms,
                  **{k: v for k, v in outcome.timings_ms.items() if k != "frame_to_map"}, "plan_total": elapsed_ms}
        response.stage_names, response.stage_ms = list(stages), [float(v) for v in stages.values()]
        return response

    def _continuous(self) -> None:
        frame = self.camera.frame
        if frame is None or frame.received_s == self._last_continuous_stamp or self.planner.lock.locked():
            return
        self._last_continuous_stamp = frame.received_s
        extra = (self.extra.views(frame.received_s, float(self.p("extra_camera_wait_s")), 0.0)  # the newest, no wait
                 if len(self.extra) else None)
        outcome, _ = self.planner.plan(frame, int(self.p("num_samples")), extra)
        if isinstance(outcome, str):
            self.get_logger().info(outcome, throttle_duration_sec=5.0)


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
