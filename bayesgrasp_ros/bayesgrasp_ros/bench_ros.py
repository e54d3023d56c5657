"""Latency, cost, load and soak of the grasp service through ROS 2 (the report's Secs. 3-4).

Processes, as in the cell (each its own ``ros2 run``): a live camera stand-in (``play_bag --loop 0 --restamp`` of
the committed sim bag at ``camera_rate_hz``: frames stamped when sent), ``segmentation_node`` and ``infer_node`` on
its output: the object cloud (``input = "cloud"``, the default since issue 15) or the depth + mask (``"mask"``, what
the cell's bringup sets). This process is the client. ``python -m bayesgrasp_ros.bench_latency`` runs the latency
part alone (docs/latency.md). Measured:

* **Service round trip** (``/bayesgrasp/request_grasp``), ``requests`` sequential calls each of ``map_only`` (the
  MAP and ranked prior samples) and of the default request (``num_samples`` posterior samples): p50 / p95 of the
  client's send -> response time, and the node's per-stage times from the response (wait_for_frame, cloud,
  encoding, prior_sampling, map, posterior_sampling); "transport + executor" is the round trip minus the node's
  wait and plan times.
* **Topic path** (``continuous:=true``, MAP only): frame to grasp = the time ``/bayesgrasp/grasp`` arrives here
  minus its header stamp (the frame's stamp, set when the camera sent it; one host, one clock).
* **Cost**: CPU time (user + system) and peak resident memory (VmHWM) of each node's process tree, from /proc.
* **Soak**: ``soak_requests`` consecutive calls; **concurrency**: ``clients`` clients calling at once,
  ``requests_per_client`` each. Checked: every call answered exactly once within its timeout + 20 s (lost: none
  in that time; late or repeated: answers after that or a second one; busy: answered at once because
  ``max_pending_requests`` were waiting), no node exited,
  and infer_node's resident memory after the soak against after the warm-up (``warmup_requests``). Also counted:
  answers on a frame stamped before the request (the node takes a frame as new when its depth image *arrives*
  after the request, so one in flight at that moment counts; ``max_stamp_lead_ms`` says by how much).

Linux only (/proc). Every node gets this process's ROS environment (domain, loopback discovery).
"""

from __future__ import annotations

import os
import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node

from bayesgrasp_interfaces.srv import RequestGrasp
from bayesgrasp_ros.conversions import seconds_to_duration, time_to_seconds
from bayesgrasp_ros.qos import LATCHED

__all__ = ["RosBenchConfig", "ProcessTree", "run_ros_benchmark"]

FIXTURE_BAG = Path(__file__).resolve().parents[2] / "tests" / "fixtures" / "bags" / "sim_seed3"


def _find_bag() -> Path:
    """The committed sim bag: beside the source tree (symlink-installed packages) or under BAYESGRASP_ROOT."""
    for candidate in (FIXTURE_BAG, Path(os.environ.get("BAYESGRASP_ROOT", ".")) / "tests" / "fixtures" / "bags" /
                      "sim_seed3"):
        if (candidate / "metadata.yaml").is_file():
            return candidate
    raise FileNotFoundError("the fixture bag tests/fixtures/bags/sim_seed3 was not found (set BAYESGRASP_ROOT)")


@dataclass
class RosBenchConfig:
    """Request counts and the camera stand-in's rate."""

    requests: int = 100
    """Sequential requests per latency mode (map_only, default)."""
    topic_frames: int = 100
    """Grasps collected on the topic path."""
    soak_requests: int = 1000
    warmup_requests: int = 100
    """Soak requests before the memory baseline is taken."""
    clients: int = 10
    requests_per_client: int = 20
    camera_rate_hz: float = 15.0
    timeout_s: float = 10.0
    """Per request, as the request's timeout (the node waits at most this for a fresh frame)."""
    start_timeout_s: float = 120.0
    bag: Path | None = None
    input: str = "cloud"
    """What infer_node plans on: "cloud" (segmentation_node's object cloud) or "mask" (depth + mask)."""

    def infer_args(self) -> list[str]:
        """infer_node's arguments for the input."""
        topic = {"cloud": "cloud_topic:=/bayesgrasp/object_points", "mask": "mask_topic:=/bayesgrasp/mask"}
        if self.input not in topic:
            raise ValueError(f"input must be one of {sorted(topic)}, got {self.input!r}")
        return ["infer_node", "--ros-args", "-p", topic[self.input]]


class ProcessTree:
    """CPU time and memory of a process and its descendants (``ros2 run`` may start the node as a child)."""

    TICKS = os.sysconf("SC_CLK_TCK")

    def __init__(self, pid: int) -> None:
        self.pid = pid

    def pids(self) -> list[int]:
        out, todo = [], [self.pid]
        while todo:
            pid = todo.pop()
            out.append(pid)
            for task in Path(f"/proc/{pid}/task").glob("*/children"):
                try:
                    todo += [int(c) for c in task.read_text().split()]
                except OSError:
                    pass
        return out

    @staticmethod
    def _status(pid: int, key: str) -> float:
        try:
            for line in Path(f"/proc/{pid}/status").read_text().splitlines():
                if line.startswith(key + ":"):
                    return float(line.split()[1]) / 1024.0  # kB -> MB
        except OSError:
            pass
        return 0.0

    def cpu_s(self) -> float:
        total = 0.0
        for pid in self.pids():
            try:
                fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
                total += (int(fields[11]) + int(fields[12])) / self.TICKS  # utime, stime
            except (OSError, IndexError):
                pass
        return total

    def rss_mb(self) -> float:
        return sum(self._status(pid, "VmRSS") for pid in self.pids())

    def peak_mb(self) -> float:
        return sum(self._status(pid, "VmHWM") for pid in self.pids())


def _percentiles(values: list[float]) -> dict[str, float]:
    a = np.asarray(values, dtype=float)
    if not len(a):
        return {"n": 0}
    return {"n": int(len(a)), "p50": float(np.percentile(a, 50)), "p95": float(np.percentile(a, 95)),
            "mean": float(a.mean()), "max": float(a.max())}


class _Client:
    """Service clients on one node spun by a multi-threaded executor; call() is safe from several threads."""

    def __init__(self, clients: int) -> None:
        self.node = Node("bench_client")
        self.executor = MultiThreadedExecutor(num_threads=4)
        self.executor.add_node(self.node)
        self.clients = [self.node.create_client(RequestGrasp, "/bayesgrasp/request_grasp") for _ in range(clients)]
        self.answers = 0
        self.late_or_repeated = 0
        """Answers after the client gave up (timeout + grace_s) or a second answer to one call."""
        self.grace_s = 20.0
        self._lock = threading.Lock()
        self.grasps: list[tuple[float, float]] = []  # (receive wall time, header stamp)
        self.node.create_subscription(PoseStamped, "/bayesgrasp/grasp", self._on_grasp, LATCHED)
        self._spin = threading.Thread(target=self.executor.spin, daemon=True)
        self._spin.start()

    def _on_grasp(self, msg: PoseStamped) -> None:
        self.grasps.append((time.time(), time_to_seconds(msg.header.stamp)))

    def wait_ready(self, timeout_s: float) -> bool:
        return all(c.wait_for_service(timeout_sec=timeout_s) for c in self.clients)

    def call(self, index: int, map_only: bool, timeout_s: float, max_frame_age_s: float = 0.0) -> dict:
        request = RequestGrasp.Request(map_only=map_only, timeout=seconds_to_duration(timeout_s),
                                       max_frame_age=seconds_to_duration(max_frame_age_s))
        done = threading.Event()
        sent_wall, sent = time.time(), time.perf_counter()
        future = self.clients[index].call_async(request)
        record: dict = {"answered": False, "sent_wall": sent_wall, "answers": 0}

        def on_done(_: object) -> None:
            with self._lock:
                self.answers += 1
                record["answers"] += 1
                if done.is_set() or record.get("gave_up"):
                    self.late_or_repeated += 1
            done.set()

        future.add_done_callback(on_done)
        if not done.wait(timeout_s + self.grace_s):
            with self._lock:
                record["gave_up"] = True
            return record
        rtt_ms = 1000.0 * (time.perf_counter() - sent)
        r = future.result()
        record.update({"answered": True, "success": bool(r.success), "message": r.message, "rtt_ms": rtt_ms,
                       "stamp": time_to_seconds(r.observation_stamp), "stages": dict(zip(r.stage_names, r.stage_ms)),
                       "shared_plan": bool(r.shared_plan)})
        return record

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def _start(args: list[str], log: Path, env: dict[str, str]) -> subprocess.Popen:
    return subprocess.Popen(["ros2", "run", "bayesgrasp_ros", *args], stdout=log.open("w"), stderr=subprocess.STDOUT,
                            env=env)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _latency(records: list[dict]) -> dict:
    ok = [r for r in records if r.get("success")]
    stages = sorted({k for r in ok for k in r["stages"]})
    out = {"requests": len(records), "succeeded": len(ok), "round_trip_ms": _percentiles([r["rtt_ms"] for r in ok]),
           "stages_ms": {k: _percentiles([r["stages"][k] for r in ok if k in r["stages"]]) for k in stages}}
    out["stages_ms"]["transport_and_executor"] = _percentiles(
        [r["rtt_ms"] - r["stages"].get("wait_for_frame", 0.0) - r["stages"].get("plan_total", 0.0) for r in ok])
    failures = [r.get("message", "no answer") for r in records if not r.get("success")]
    out["failure_messages"] = sorted(set(failures))[:5]
    out["round_trips_ms"] = [round(r["rtt_ms"], 2) for r in ok]
    return out


def _integrity(records: list[dict], late_before: int, late_after: int) -> dict:
    """Lost / late / repeated answers and fresh-frame checks of a batch of calls."""
    answered = sum(r["answered"] for r in records)
    leads = [r["sent_wall"] - r["stamp"] for r in records if r.get("success")]
    return {"requests": len(records), "answered": answered, "lost": len(records) - answered,
            "late_or_repeated": late_after - late_before,
            "duplicated": sum(1 for r in records if r.get("answers", 0) > 1),
            "busy_answers": sum(1 for r in records if r.get("message", "").startswith("busy")),
            "succeeded": sum(bool(r.get("success")) for r in records),
            "frames_stamped_before_the_request": sum(lead > 0 for lead in leads),
            "max_stamp_lead_ms": 1000.0 * max(leads, default=0.0)}


def concurrent_clients(client: "_Client", cfg: RosBenchConfig) -> dict:
    """cfg.clients threads sending cfg.requests_per_client map_only requests each, all at once: the integrity figures
    (answered, lost, late, duplicated, busy), the wall time, how many answers came from a shared plan, and the round
    trips of the successful ones."""
    before = client.late_or_repeated
    batches: list[list[dict]] = [[] for _ in range(cfg.clients)]

    def worker(i: int) -> None:
        for _ in range(cfg.requests_per_client):
            batches[i].append(client.call(i, True, cfg.timeout_s))

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(cfg.clients)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    records = [r for b in batches for r in b]
    result = _integrity(records, before, client.late_or_repeated)
    result.update(clients=cfg.clients, wall_s=time.perf_counter() - t0,
                  shared_plans=sum(bool(r.get("shared_plan")) for r in records),
                  round_trip_ms=_percentiles([r["rtt_ms"] for r in records if r.get("success")]),
                  round_trips_ms=[round(r["rtt_ms"], 2) for r in records if r.get("success")])
    return result


def run_ros_benchmark(cfg: RosBenchConfig, out: Path, progress: bool = True) -> dict:
    """Bring the camera stand-in and the two nodes up, measure (see the module docstring), tear down."""
    from tqdm.auto import tqdm

    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    bag = cfg.bag or _find_bag()
    camera = _start(["play_bag", "--bag", str(bag), "--loop", "0", "--restamp", "--period",
                     str(1.0 / cfg.camera_rate_hz)], out / "camera.log", env)
    seg = _start(["segmentation_node"], out / "segmentation_node.log", env)
    infer_args = cfg.infer_args()
    infer = _start(infer_args, out / "infer_node.log", env)
    procs = {"camera (play_bag)": camera, "segmentation_node": seg, "infer_node": infer}
    result: dict = {"config": {k: str(v) for k, v in cfg.__dict__.items()}}
    context_owned = not rclpy.ok()
    if context_owned:
        rclpy.init()
    client = _Client(max(1, cfg.clients))
    try:
        if not client.wait_ready(cfg.start_timeout_s):
            raise RuntimeError(f"infer_node did not serve within {cfg.start_timeout_s:.0f} s (see {out}/infer_node.log)")
        for _ in range(5):  # warm: the first frames, torch's first calls
            client.call(0, True, cfg.timeout_s)
        cpu0 = {name: ProcessTree(p.pid).cpu_s() for name, p in procs.items()}
        t0 = time.perf_counter()
        for mode, map_only in (("map_only", True), ("default", False)):
            records = [client.call(0, map_only, cfg.timeout_s)
                       for _ in tqdm(range(cfg.requests), desc=f"latency {mode}", disable=not progress)]
            result[f"service_{mode}"] = _latency(records)
        wall = time.perf_counter() - t0
        result["cost_during_latency_runs"] = {
            name: {"cpu_s": ProcessTree(p.pid).cpu_s() - cpu0[name], "wall_s": wall,
                   "cpu_percent_of_one_core": 100.0 * (ProcessTree(p.pid).cpu_s() - cpu0[name]) / wall}
            for name, p in procs.items()}
        # soak
        before = client.late_or_repeated
        records, rss_warm = [], None
        for k in tqdm(range(cfg.soak_requests), desc="soak", disable=not progress):
            records.append(client.call(0, True, cfg.timeout_s))
            if k + 1 == min(cfg.warmup_requests, cfg.soak_requests):
                rss_warm = ProcessTree(infer.pid).rss_mb()
        rss_end = ProcessTree(infer.pid).rss_mb()
        soak = _integrity(records, before, client.late_or_repeated)
        soak["infer_node_rss_mb_after_warmup"] = rss_warm
        soak["infer_node_rss_mb_end"] = rss_end
        soak["memory_growth_percent"] = 100.0 * (rss_end - rss_warm) / rss_warm if rss_warm else None
        soak["round_trip_ms"] = _percentiles([r["rtt_ms"] for r in records if r.get("success")])
        result["soak"] = soak
        result["concurrent"] = concurrent_clients(client, cfg)
        result["peak_memory_mb"] = {name: ProcessTree(p.pid).peak_mb() for name, p in procs.items()}
        result["exited_early"] = [name for name, p in procs.items() if p.poll() is not None]
        # topic path: a continuous infer_node (MAP only) in place of the service-driven one
        _stop(infer)
        infer = _start(infer_args + ["-p", "continuous:=true", "-p", "num_samples:=0"], out / "infer_node_continuous.log",
                       env)
        procs["infer_node"] = infer
        client.grasps.clear()
        deadline = time.monotonic() + cfg.start_timeout_s + cfg.topic_frames
        while len(client.grasps) < cfg.topic_frames + 5 and time.monotonic() < deadline and infer.poll() is None:
            time.sleep(0.05)
        latencies = [1000.0 * (received - stamp) for received, stamp in client.grasps[5:]]  # first ones: warm-up
        result["topic_frame_to_grasp_ms"] = _percentiles(latencies)
    finally:
        client.close()
        if context_owned:
            rclpy.shutdown()
        for p in procs.values():
            _stop(p)
    return result
