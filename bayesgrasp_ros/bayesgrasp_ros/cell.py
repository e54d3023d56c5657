"""``ros2 run bayesgrasp_ros cell``: the sim-in-the-loop cell over ROS topics, clutter-removal rounds.

Starts (as their own processes, with the packages' YAML parameters) ``sim_node``, ``segmentation_node``,
``infer_node`` and ``planner_node`` (the pip-only bringup, infer_node on segmentation_node's masks; ``launch/cell.launch.py`` starts the same on a regular
install, then run this with ``--no-bringup``). Each round: ``/sim/new_scene`` (seed = base seed + round); then per
step ``/bayesgrasp/request_grasp`` -> ``/bayesgrasp/execute_grasp`` (plan + execute on the arm) ->
``/sim/scene_status`` (did the grasp hold? the sim then removes the object); the round ends when no object is left,
no grasp is found or reachable, or 2 grasps fail in a row, as the VGN protocol. Prints every grasp and each round's
success rate and percent cleared, and the totals with 95 % Wilson intervals.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import threading
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from bayesgrasp_core.metrics import wilson_interval
from bayesgrasp_interfaces.srv import ExecuteGrasp, NewScene, RequestGrasp, SceneStatus
from bayesgrasp_ros.conversions import msg_to_scored_grasp, seconds_to_duration

MAX_CONSECUTIVE_FAILURES = 2
MASK_TOPIC = "/bayesgrasp/mask"
"""segmentation_node's output; infer_node plans on these masks in the cell (as launch/cell.launch.py sets it)."""
WAIT_S = 120.0


def _config_file(package: str, name: str) -> str | None:
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        path = Path(prefix) / "share" / package / "config" / name
        if path.is_file():
            return str(path)
    return None


def bringup(sim_args: list[str]) -> list[subprocess.Popen]:
    """Start the four nodes; their output goes to ./cell_logs/<node>.log."""
    logs = Path("cell_logs")
    logs.mkdir(exist_ok=True)
    procs = []
    for package, exe, extra in (("sim_bridge", "sim_node", sim_args), ("bayesgrasp_ros", "segmentation_node", []),
                                ("bayesgrasp_ros", "infer_node", ["-p", f"mask_topic:={MASK_TOPIC}"]),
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

    def __init__(self) -> None:
        self.node = Node("cell_driver")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        threading.Thread(target=self.executor.spin, daemon=True).start()
        self.new_scene = self.node.create_client(NewScene, "/sim/new_scene")
        self.status = self.node.create_client(SceneStatus, "/sim/scene_status")
        self.request = self.node.create_client(RequestGrasp, "/bayesgrasp/request_grasp")
        self.execute = self.node.create_client(ExecuteGrasp, "/bayesgrasp/execute_grasp")

    def call(self, client, request, timeout_s: float = WAIT_S):  # noqa: ANN001, ANN201
        if not client.wait_for_service(timeout_sec=WAIT_S):
            raise RuntimeError(f"service {client.srv_name} is not available")
        event = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _: event.set())
        if not event.wait(timeout_s):
            raise RuntimeError(f"no answer from {client.srv_name} within {timeout_s:.0f} s")
        return future.result()

    def round(self, seed: int, num_objects: int, object_set: str, scene_type: str) -> dict:
        scene = self.call(self.new_scene, NewScene.Request(seed=seed, object_set=object_set, num_objects=num_objects,
                                                           scene_type=scene_type))
        if not scene.success:
            raise RuntimeError(scene.message)
        placed, grasps, successes, failures, end = scene.num_objects, 0, 0, 0, ""
        print(f"round seed {seed}: {placed} objects {list(scene.object_names)}", flush=True)
        while True:
            status = self.call(self.status, SceneStatus.Request())
            if not status.remaining_objects:
                end = "cleared"
                break
            if failures >= MAX_CONSECUTIVE_FAILURES:
                end = f"{failures} consecutive failures"
                break
            answer = self.call(self.request, RequestGrasp.Request(num_samples=0, timeout=seconds_to_duration(10.0),
                                                                  max_candidates=5))
            if not answer.success:
                end = f"no grasp ({answer.message})"
                break
            motion = self.call(self.execute, ExecuteGrasp.Request(candidates=answer.candidates, execute=True))
            if motion.chosen < 0:
                end = f"no reachable grasp ({motion.message})"
                break
            after = self.call(self.status, SceneStatus.Request())
            held = motion.success and after.last_grasp_held
            grasps += 1
            successes += held
            failures = 0 if held else failures + 1
            g = msg_to_scored_grasp(answer.candidates[motion.chosen])
            print(f"  grasp {grasps}: x_S = ({g.x_S[0]:.3f}, {g.x_S[1]:.3f}, {g.x_S[2]:.3f}) m, yaw "
                  f"{math.degrees(g.yaw_rad):.0f} deg, log p {g.log_posterior:.2f} -> "
                  f"{'held ' + after.last_grasp_object if held else 'failed'} ({motion.message[:80]})", flush=True)
        cleared = successes  # objects removed by a grasp that held (the sim takes each held object out)
        sr = successes / grasps if grasps else 0.0
        print(f"  round end: {end}; success {successes}/{grasps} ({100 * sr:.0f} %), cleared {cleared}/{placed}",
              flush=True)
        return {"placed": placed, "grasps": grasps, "successes": successes, "cleared": cleared, "end": end}


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ros2 run bayesgrasp_ros cell``."""
    parser = argparse.ArgumentParser(prog="cell", description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--num-objects", type=int, default=5)
    parser.add_argument("--objects", default="test")
    parser.add_argument("--scene-type", default="packed")
    parser.add_argument("--no-bringup", action="store_true", help="the nodes are already running (launch file)")
    args = parser.parse_args(rclpy.utilities.remove_ros_args(sys.argv if argv is None else argv)[1:])
    procs = [] if args.no_bringup else bringup([])
    rclpy.init()
    driver = CellDriver()
    totals = {"placed": 0, "grasps": 0, "successes": 0, "cleared": 0}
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
        rclpy.shutdown()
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
          f"{totals['placed']} objects", flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
