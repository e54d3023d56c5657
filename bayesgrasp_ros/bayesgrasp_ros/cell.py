"""``ros2 run bayesgrasp_ros cell``: the sim-in-the-loop cell over ROS topics, clutter-removal rounds.

Starts (as their own processes, with the packages' YAML parameters) ``sim_node``, ``segmentation_node``,
``infer_node`` and ``planner_node`` (the pip-only bringup, infer_node on segmentation_node's masks; ``launch/cell.launch.py`` starts the same on a regular
install, then run this with ``--no-bringup``). Each round: ``/sim/new_scene`` (seed = base seed + round); then per
step ``/bayesgrasp/request_grasp`` -> the ``/bayesgrasp/execute_grasp`` action (plan + execute on the arm through
FollowJointTrajectory and GripperCommand; each grasp line ends with the action's feedback phases) ->
``/sim/scene_status`` (did the grasp hold? the sim then removes the object); the round ends when no object is left,
no grasp is found or reachable, or 2 grasps fail in a row, as the VGN protocol. Prints every grasp and each round's
success rate and percent cleared, and the totals with 95 % Wilson intervals. ``--camera FILE`` gives the simulated
camera (a camera YAML, :mod:`bayesgrasp_core.camera_config`, docs/camera.md: resolution, K, encoding, near/far,
noise, pose); it is checked here before anything starts and handed to sim_node as its ``camera_file``.

The simulated arm stops at its first contact while approaching (sim_node's ``abort_on_contact``, the benchmark's
abort on contact); such a grasp fails in its approach and is counted (``approach_failures``, beside the free hand's
collisions on the approach in ``sim_bridge.sim.cell_comparison``). ``--push-through`` turns the stop off: the arm then
pushes through what it meets (the cell's behaviour before 2026-12-16).

``--extra-camera-azimuths RAD ...`` adds further fixed cameras (beyond the protocol's one camera: a setting of its
own): sim_node publishes each (its ``extra_camera_azimuths_rad``, under ``/camera2/depth``, ...; all cameras at
``EXTRA_CAMERA_RATE_HZ``, so that rendering leaves the planner its cores) and infer_node pools them
(``extra_cameras``; it then segments every frame itself, since segmentation_node masks the first camera only, whose
object cloud still goes to planner_node).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from bayesgrasp_core.benchmarks.machine import machine_description
from bayesgrasp_core.camera_config import CameraConfigError, load_camera_file
from bayesgrasp_core.metrics import wilson_interval

from bayesgrasp_interfaces.action import ExecuteGrasp
from bayesgrasp_interfaces.srv import NewScene, RequestGrasp, SceneStatus
from bayesgrasp_ros.controller_clients import RaceFreeActionClient
from bayesgrasp_ros.conversions import msg_to_scored_grasp, seconds_to_duration
from bayesgrasp_ros.extra_cameras import numbered_camera

MAX_CONSECUTIVE_FAILURES = 2
SERVER_GONE_S = 3.0
"""A service whose server has not been discoverable for this long while a call waits is gone (killed): the call is
abandoned and, where that is safe, sent again once the server is back."""
RECONNECT_S = 120.0
"""How long the cell waits for a restarted server."""
TRANSIENT_RETRIES = 6
"""RequestGrasp answers that say "try again" (no fresh frame or mask yet, busy, not active) are retried this often,
TRANSIENT_WAIT_S apart, before the round ends on them."""
TRANSIENT_WAIT_S = 5.0
TRANSIENT_PREFIXES = ("no depth frame", "busy", "the node is not configured")
REQUEST_NUM_SAMPLES = 320
"""Posterior samples per RequestGrasp (infer_node's default): the candidates after the MAP are then posterior samples.
With 0, infer_node samples no posterior and ranks prior samples after the MAP, which mostly collide."""
REQUEST_MAX_CANDIDATES = 20
"""Ranked candidates handed to ExecuteGrasp; the planner takes the first it can reach collision-free
(docs/benchmarks/planner_confusion.json measures how its verdicts match the simulator's)."""
EXTRA_CAMERA_RATE_HZ = 2.5
"""sim_node's camera rate with further cameras: every camera renders each tick (~140 ms a frame here)."""
CAMERAS_NOTE = re.compile(r"; (\d+ of \d+ cameras.*)$")
"""The end of infer_node's answer with extra cameras (bayesgrasp_ros.extra_cameras.ExtraViews.note)."""
MASK_TOPIC = "/bayesgrasp/mask"
"""segmentation_node's output; infer_node plans on these masks in the cell (as launch/cell.launch.py sets it)."""
WAIT_S = 120.0
APPROACH_FAILURE = ": approach: "
"""ExecuteGrasp's message for a grasp whose approach motion did not complete ("candidate K: approach: <why>")."""
PHASE_NAMES = {ExecuteGrasp.Feedback.PHASE_PLANNING: "planning", ExecuteGrasp.Feedback.PHASE_READY: "ready",
               ExecuteGrasp.Feedback.PHASE_APPROACH: "approach", ExecuteGrasp.Feedback.PHASE_CLOSE: "close",
               ExecuteGrasp.Feedback.PHASE_LIFT: "lift", ExecuteGrasp.Feedback.PHASE_RETREAT: "retreat"}


def best_first(answer: RequestGrasp.Response) -> list:
    """The candidates handed to ExecuteGrasp: the answer's ``best`` first (the MAP with infer_node's approach_weight
    0, the paper's grasp, which a posterior sample may outrank in ``candidates``), then the others in their order."""
    return [answer.best] + [c for c in answer.candidates if c != answer.best]


def _config_file(package: str, name: str) -> str | None:
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        path = Path(prefix) / "share" / package / "config" / name
        if path.is_file():
            return str(path)
    return None


def bringup(sim_args: list[str], infer_args: list[str] | None = None) -> list[subprocess.Popen]:
    """Start the four nodes; their output goes to ./cell_logs/<node>.log. infer_args replace infer_node's default
    input (segmentation_node's masks)."""
    logs = Path("cell_logs")
    logs.mkdir(exist_ok=True)
    procs = []
    for package, exe, extra in (("sim_bridge", "sim_node", sim_args), ("bayesgrasp_ros", "segmentation_node", []),
                                ("bayesgrasp_ros", "infer_node",
                                 ["-p", f"mask_topic:={MASK_TOPIC}"] if infer_args is None else infer_args),
                                ("bayesgrasp_ros", "planner_node", [])):
        cmd = ["ros2", "run", package, exe, "--ros-args"]
        yaml = _config_file(package, f"{exe}.yaml")
        if yaml:
            cmd += ["--params-file", yaml]
        cmd += extra
        procs.append(subprocess.Popen(cmd, stdout=(logs / f"{exe}.log").open("w"), stderr=subprocess.STDOUT,
                                      env=dict(os.environ, PYTHONUNBUFFERED="1")))
    return procs


class CellDriver:
    """Service clients of the cell and the round loop."""

    def __init__(self, log_path: str | None = None, num_samples: int = REQUEST_NUM_SAMPLES,
                 max_candidates: int = REQUEST_MAX_CANDIDATES) -> None:
        self.log_path = log_path
        self.num_samples, self.max_candidates = num_samples, max_candidates
        self.reconnects = 0
        self.node = Node("cell_driver")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        threading.Thread(target=self.executor.spin, daemon=True).start()
        self.new_scene = self.node.create_client(NewScene, "/sim/new_scene")
        self.status = self.node.create_client(SceneStatus, "/sim/scene_status")
        self.request = self.node.create_client(RequestGrasp, "/bayesgrasp/request_grasp")
        self.execute = RaceFreeActionClient(self.node, ExecuteGrasp, "/bayesgrasp/execute_grasp")
        self.phases: list[int] = []
        """Feedback phases of the last ExecuteGrasp goal, in order of arrival."""

    def call(self, client, request, timeout_s: float = WAIT_S, resend: bool = True):  # noqa: ANN001, ANN201
        """The answer; a server that disappears while the call waits (killed) is waited for and, with resend (safe
        for idempotent requests), asked again. Without resend a lost call returns None (the caller finds out what
        happened). Raises RuntimeError when no server comes back within RECONNECT_S."""
        while True:
            if not client.wait_for_service(timeout_sec=RECONNECT_S):
                raise RuntimeError(f"service {client.srv_name} is not available")
            event = threading.Event()
            future = client.call_async(request)
            future.add_done_callback(lambda _: event.set())
            if self._wait(client.service_is_ready, event, timeout_s):
                return future.result()
            client.remove_pending_request(future)
            self.reconnects += 1
            print(f"  {client.srv_name}: no answer, the server went away; reconnecting", flush=True)
            if not resend:
                return None

    @staticmethod
    def _wait(server_ready: Callable[[], bool], event: threading.Event, timeout_s: float) -> bool:
        """Wait for event at most timeout_s; False early once the server has been gone for SERVER_GONE_S."""
        end, gone_since = time.monotonic() + timeout_s, None
        while time.monotonic() < end:
            if event.wait(0.25):
                return True
            if server_ready():
                gone_since = None
            elif gone_since is None:
                gone_since = time.monotonic()
            elif time.monotonic() - gone_since > SERVER_GONE_S:
                return False
        return event.is_set()

    def execute_grasp(self, candidates: list, timeout_s: float = WAIT_S) -> ExecuteGrasp.Result | None:
        """The ExecuteGrasp action's result; None when the planner went away during the goal (never sent twice).
        Raises RuntimeError when no server comes within RECONNECT_S or the goal is rejected."""
        if not self.execute.wait_for_server(timeout_sec=RECONNECT_S):
            raise RuntimeError("action /bayesgrasp/execute_grasp is not available")
        self.phases = []
        sent, done = threading.Event(), threading.Event()
        goal = self.execute.send_goal_async(ExecuteGrasp.Goal(candidates=candidates, execute=True),
                                            feedback_callback=lambda msg: self.phases.append(msg.feedback.phase))
        goal.add_done_callback(lambda _: sent.set())
        if not self._wait(self.execute.server_is_ready, sent, timeout_s):
            self.reconnects += 1
            return None
        if not goal.result().accepted:
            raise RuntimeError("the ExecuteGrasp goal was rejected")
        result = goal.result().get_result_async()
        result.add_done_callback(lambda _: done.set())
        if not self._wait(self.execute.server_is_ready, done, timeout_s):
            self.reconnects += 1
            print("  /bayesgrasp/execute_grasp: no result, the server went away", flush=True)
            return None
        return result.result().result

    def request_grasp(self) -> RequestGrasp.Response:
        """A grasp request, retried while the answer is transient (a restarted node has no frame or mask yet)."""
        for attempt in range(TRANSIENT_RETRIES + 1):
            answer = self.call(self.request, RequestGrasp.Request(num_samples=self.num_samples,
                                                                  timeout=seconds_to_duration(10.0),
                                                                  max_candidates=self.max_candidates))
            if answer.success or not answer.message.startswith(TRANSIENT_PREFIXES) or attempt == TRANSIENT_RETRIES:
                return answer
            time.sleep(TRANSIENT_WAIT_S)
        return answer

    def round(self, seed: int, num_objects: int, object_set: str, scene_type: str) -> dict:
        scene = self.call(self.new_scene, NewScene.Request(seed=seed, object_set=object_set, num_objects=num_objects,
                                                           scene_type=scene_type))
        if not scene.success:
            raise RuntimeError(scene.message)
        placed, grasps, successes, failures, end = scene.num_objects, 0, 0, 0, ""
        approach_failures = 0
        print(f"round seed {seed}: {placed} objects {list(scene.object_names)}", flush=True)
        while True:
            status = self.call(self.status, SceneStatus.Request())
            if not status.remaining_objects:
                end = "cleared"
                break
            if failures >= MAX_CONSECUTIVE_FAILURES:
                end = f"{failures} consecutive failures"
                break
            answer = self.request_grasp()
            if not answer.success:
                end = f"no grasp ({answer.message})"
                break
            # never sent twice: a planner killed during the motion may have closed the gripper already; the
            # simulator's grasp counter says whether it did (then the grasp counts once), else plan anew
            order = best_first(answer)
            motion = self.execute_grasp(order)
            if motion is None:
                after = self.call(self.status, SceneStatus.Request())
                if after.grasps_attempted == status.grasps_attempted:
                    print("  grasp lost with the planner before the gripper closed; planning again", flush=True)
                    continue
                motion = ExecuteGrasp.Result(success=after.last_grasp_held, chosen=0,
                                               message="executed by a planner that went away")
            if motion.chosen < 0:
                end = f"no reachable grasp ({motion.message})"
                break
            after = self.call(self.status, SceneStatus.Request())
            held = motion.success and after.last_grasp_held
            grasps += 1
            successes += held
            failures = 0 if held else failures + 1
            approach_failures += APPROACH_FAILURE in motion.message
            g = msg_to_scored_grasp(order[motion.chosen])
            cameras = CAMERAS_NOTE.search(answer.message)  # infer_node's words on several cameras
            seen_by = f" ({cameras.group(1)})" if cameras else ""
            print(f"  grasp {grasps}{seen_by}: x_S = ({g.x_S[0]:.3f}, {g.x_S[1]:.3f}, {g.x_S[2]:.3f}) m, yaw "
                  f"{math.degrees(g.yaw_rad):.0f} deg, log p {g.log_posterior:.2f} -> "
                  f"{'held ' + after.last_grasp_object if held else 'failed'} ({motion.message[:80]}) "
                  f"[{' > '.join(PHASE_NAMES.get(p, str(p)) for p in dict.fromkeys(self.phases))}]", flush=True)
        cleared = successes  # objects removed by a grasp that held (the sim takes each held object out)
        sr = successes / grasps if grasps else 0.0
        print(f"  round end: {end}; success {successes}/{grasps} ({100 * sr:.0f} %), cleared {cleared}/{placed}",
              flush=True)
        final = self.call(self.status, SceneStatus.Request())
        result = {"seed": seed, "placed": placed, "grasps": grasps, "successes": successes, "cleared": cleared,
                  "approach_failures": approach_failures, "end": end, "sim_grasps_attempted": final.grasps_attempted,
                  "reconnects": self.reconnects}
        if self.log_path is not None:
            with open(self.log_path, "a") as f:
                f.write(json.dumps(result) + "\n")
        return result


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ros2 run bayesgrasp_ros cell``."""
    parser = argparse.ArgumentParser(prog="cell", description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--num-objects", type=int, default=5)
    parser.add_argument("--objects", default="test")
    parser.add_argument("--scene-type", default="packed")
    parser.add_argument("--no-bringup", action="store_true", help="the nodes are already running (launch file)")
    parser.add_argument("--log", help="append one JSON line per round to this file")
    parser.add_argument("--summary", type=Path, help="write the totals (and the settings) as JSON to this file")
    parser.add_argument("--num-samples", type=int, default=REQUEST_NUM_SAMPLES,
                        help="posterior samples per grasp request (0: the MAP and prior samples only)")
    parser.add_argument("--max-candidates", type=int, default=REQUEST_MAX_CANDIDATES,
                        help="ranked candidates the planner may try per grasp")
    parser.add_argument("--camera", type=Path, help="camera YAML for sim_node (docs/camera.md); default: its YAML's")
    parser.add_argument("--push-through", action="store_true",
                        help="the arm does not stop at a contact while approaching (sim_node abort_on_contact:=false)")
    parser.add_argument("--extra-camera-azimuths", type=float, nargs="+", default=[], metavar="RAD",
                        help="further fixed cameras, the camera turned by each angle about the workspace's vertical "
                             "axis (pi: across it); infer_node pools them (a setting beyond the protocol)")
    args = parser.parse_args(rclpy.utilities.remove_ros_args(sys.argv if argv is None else argv)[1:])
    if args.num_samples < 0 or args.max_candidates < 1:
        parser.error("--num-samples must be >= 0 and --max-candidates >= 1")
    sim_args = []
    if args.push_through:
        if args.no_bringup:
            parser.error("--push-through configures the sim_node this command starts; with --no-bringup set its "
                         "abort_on_contact parameter instead")
        sim_args += ["-p", "abort_on_contact:=false"]
    if args.camera is not None:
        if args.no_bringup:
            parser.error("--camera configures the sim_node this command starts; with --no-bringup give the launch "
                         "file camera_file:=FILE instead")
        try:
            print(f"camera {args.camera}: {load_camera_file(args.camera)}", flush=True)
        except CameraConfigError as err:
            parser.error(str(err))
        sim_args += ["-p", f"camera_file:={args.camera.resolve()}"]
    infer_args = None
    if args.extra_camera_azimuths:
        if args.no_bringup or not all(math.isfinite(a) for a in args.extra_camera_azimuths):
            parser.error("--extra-camera-azimuths configures the nodes this command starts (finite radians); with "
                         "--no-bringup set sim_node's extra_camera_azimuths_rad and infer_node's extra_cameras")
        angles = ", ".join(repr(float(a)) for a in args.extra_camera_azimuths)
        names = ", ".join(f"'{numbered_camera(k)[0]}'" for k in range(len(args.extra_camera_azimuths)))
        sim_args += ["-p", f"extra_camera_azimuths_rad:=[{angles}]", "-p", f"camera_rate_hz:={EXTRA_CAMERA_RATE_HZ}"]
        infer_args = ["-p", f"extra_cameras:=[{names}]"]
    procs = [] if args.no_bringup else bringup(sim_args, infer_args)
    rclpy.init()
    driver = CellDriver(args.log, args.num_samples, args.max_candidates)
    totals = {"placed": 0, "grasps": 0, "successes": 0, "cleared": 0, "approach_failures": 0}
    code = 0
    try:
        for r in range(args.rounds):
            result = driver.round(args.seed + r, args.num_objects, args.objects, args.scene_type)
            for k in totals:
                totals[k] += result[k]
    except (RuntimeError, KeyboardInterrupt) as err:
        print(f"cell stopped: {err}", file=sys.stderr)
        code = 1
    finally:
        driver.executor.shutdown()
        driver.node.destroy_node()
        rclpy.try_shutdown()
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    lo, hi = wilson_interval(totals["successes"], totals["grasps"])
    clo, chi = wilson_interval(totals["cleared"], totals["placed"])
    sr = totals["successes"] / totals["grasps"] if totals["grasps"] else 0.0
    pc = totals["cleared"] / totals["placed"] if totals["placed"] else 0.0
    print(f"cell: {args.rounds} rounds, success rate {100 * sr:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}] of "
          f"{totals['grasps']} grasps, cleared {100 * pc:.1f} % [{100 * clo:.1f}, {100 * chi:.1f}] of "
          f"{totals['placed']} objects; {totals['approach_failures']} failed in the approach", flush=True)
    if args.summary is not None:
        summary = {**totals, "rounds_requested": args.rounds, "first_seed": args.seed, "objects": args.objects,
                   "num_objects": args.num_objects, "scene_type": args.scene_type, "num_samples": args.num_samples,
                   "max_candidates": args.max_candidates, "abort_on_contact": not args.push_through,
                   "extra_camera_azimuths_rad": list(args.extra_camera_azimuths),
                   "completed": code == 0, "success_rate": sr,
                   "success_rate_ci95": [lo, hi], "percent_cleared": 100 * pc,
                   "percent_cleared_ci95": [100 * clo, 100 * chi], "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                   "machine": machine_description()}
        args.summary.parent.mkdir(parents=True, exist_ok=True)
        args.summary.write_text(json.dumps(summary, indent=2))
    return code


if __name__ == "__main__":
    sys.exit(main())
