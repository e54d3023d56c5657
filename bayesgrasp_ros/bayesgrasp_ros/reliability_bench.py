"""``python -m bayesgrasp_ros.reliability_bench``: measures issue 12's reliability figures and writes them to
``docs/benchmarks/reliability.json`` (``--out``).

1. The corpus (``tests/test_reliability_corpus.py``, one test per numbered item): ``corpus_cases`` tests run,
   ``corpus_crashes`` of them failed (a node died, stalled or answered wrongly).
2. The fuzz suite (``tests/test_fuzz_nodes.py``, ``--fuzz-examples`` per strategy): ``fuzz_examples`` messages and
   requests sent, ``fuzz_node_crashes`` node deaths; with ``--soak-s`` the soak test runs too (the fuzz load on the
   four nodes for that long) and gives ``soak_memory_growth_pct`` (resident memory, summed over the nodes, at the
   end against after the warm-up).
3. Fault injection around the cell (bringup as ``ros2 run bayesgrasp_ros cell``): for each round one node in turn
   (infer_node, segmentation_node, planner_node) is SIGKILLed while the cell is in the middle of a call it serves,
   and restarted a second later; the cell must finish every round. ``faults_survived``: faults after which the
   round finished and the restarted node served again; ``requests_lost``: cell calls given up or rounds ended on a
   transient answer ("no depth frame", "busy"); ``double_executions``: grasps the simulator counted beyond those
   the cell counted (a grasp executed twice).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
import xml.etree.ElementTree as ET
from datetime import date
from pathlib import Path
from bayesgrasp_core.benchmarks.machine import machine_description

REPO = Path(__file__).resolve().parents[2]
TARGETS = {"infer_node": "/bayesgrasp/request_grasp", "segmentation_node": "/bayesgrasp/request_grasp",
           "planner_node": "/bayesgrasp/execute_grasp"}
"""The node killed, and the cell call during which it is killed."""
RESTART_DELAY_S = 1.0


def _pytest(test: str, env: dict[str, str], junit: Path, *args: str) -> tuple[int, int]:
    """(tests run, tests failed or errored) of one test file."""
    subprocess.run([sys.executable, "-m", "pytest", test, "-q", "-p", "no:cacheprovider", f"--junitxml={junit}",
                    *args], cwd=REPO, env=env, check=False)
    suite = ET.parse(junit).getroot()
    suite = suite if suite.tag == "testsuite" else suite[0]
    return int(suite.get("tests", 0)) - int(suite.get("skipped", 0)), int(suite.get("failures", 0)) + int(
        suite.get("errors", 0))


def run_soak(fuzz_examples: int, soak_s: float) -> dict:
    """The soak alone (the fuzz suite's soak test on fresh nodes): its memory figures."""
    tmp = Path(tempfile.mkdtemp(prefix="soak_"))
    env = dict(os.environ, BAYESGRASP_FUZZ_EXAMPLES=str(fuzz_examples), BAYESGRASP_FUZZ_STATS=str(tmp / "fuzz.json"),
               BAYESGRASP_SOAK_S=str(soak_s))
    _, failed = _pytest("tests/test_fuzz_nodes.py", env, tmp / "soak.xml", "-k", "soak")
    stats = json.loads((tmp / "fuzz.json").read_text()) if (tmp / "fuzz.json").exists() else {}
    return {k: v for k, v in stats.items() if k.startswith("soak")} | {"soak_failed": bool(failed)}


def run_tests(fuzz_examples: int, soak_s: float) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="reliability_"))
    env = dict(os.environ, BAYESGRASP_FUZZ_EXAMPLES=str(fuzz_examples), BAYESGRASP_FUZZ_STATS=str(tmp / "fuzz.json"),
               BAYESGRASP_SOAK_S=str(soak_s))
    cases, failed = _pytest("tests/test_reliability_corpus.py", env, tmp / "corpus.xml")
    _pytest("tests/test_fuzz_nodes.py", env, tmp / "fuzz.xml", "-k", "not soak")
    stats = json.loads((tmp / "fuzz.json").read_text()) if (tmp / "fuzz.json").exists() else {}
    figures = {"fuzz_examples": stats.get("fuzz_examples"), "fuzz_node_crashes": stats.get("fuzz_node_crashes"),
               "corpus_cases": cases, "corpus_crashes": failed}
    return figures | (run_soak(fuzz_examples, soak_s) if soak_s > 0 else {})


class Injector:
    """Kills the scheduled node while the cell waits on the call it serves, and restarts it."""

    def __init__(self, procs: dict[str, subprocess.Popen], logs: Path, seed: int) -> None:
        self.procs, self.logs, self.rng = procs, logs, random.Random(seed)
        self.target: str | None = None
        self.in_flight = ""
        self.injected: list[dict] = []
        self._cv = threading.Condition()

    def arm(self, target: str) -> None:
        with self._cv:
            self.target = target

    def calling(self, service: str) -> None:
        with self._cv:
            self.in_flight = service
            self._cv.notify_all()

    def run(self, stop: threading.Event) -> None:
        while not stop.is_set():
            with self._cv:
                self._cv.wait_for(lambda: stop.is_set() or (self.target and self.in_flight == TARGETS[self.target]),
                                  timeout=0.5)
                target = self.target if self.target and self.in_flight == TARGETS[self.target] else None
            if target is None:
                continue
            time.sleep(self.rng.uniform(0.1, 0.6))  # somewhere inside the call
            old = self.procs[target]
            old.send_signal(signal.SIGKILL)
            old.wait()
            time.sleep(RESTART_DELAY_S)
            log = (self.logs / f"{target}.log").open("a")
            self.procs[target] = subprocess.Popen(old.args, stdout=log, stderr=subprocess.STDOUT,
                                                  env=dict(os.environ, PYTHONUNBUFFERED="1"))
            self.injected.append({"node": target, "during": TARGETS[target], "t": time.time()})
            print(f"[faults] killed and restarted {target}", flush=True)
            with self._cv:
                self.target = None


def run_faults(rounds: int, seed: int, num_objects: int) -> dict:
    import rclpy

    from bayesgrasp_ros import cell

    workdir = Path(tempfile.mkdtemp(prefix="faults_"))
    os.chdir(workdir)
    procs = dict(zip(("sim_node", "segmentation_node", "infer_node", "planner_node"), cell.bringup([])))
    rclpy.init()
    driver = cell.CellDriver(str(workdir / "rounds.jsonl"))
    injector = Injector(procs, workdir / "cell_logs", seed)
    original_call = driver.call

    def call(client, request, timeout_s=cell.WAIT_S, resend=True):  # noqa: ANN001, ANN202
        injector.calling(client.srv_name)
        try:
            return original_call(client, request, timeout_s, resend)
        finally:
            injector.calling("")

    driver.call = call
    stop = threading.Event()
    thread = threading.Thread(target=injector.run, args=(stop,), daemon=True)
    thread.start()
    results, lost, survived = [], 0, 0
    targets = list(TARGETS)
    try:
        for r in range(rounds):
            injector.arm(targets[r % len(targets)])
            n_before = len(injector.injected)
            try:
                result = driver.round(seed + r, num_objects, "test", "packed")
            except RuntimeError as err:
                print(f"[faults] round {r} lost: {err}", flush=True)
                lost += 1
                continue
            results.append(result)
            transient = result["end"].startswith("no grasp (") and any(
                p in result["end"] for p in cell.TRANSIENT_PREFIXES)
            lost += int(transient)
            if len(injector.injected) > n_before and not transient:
                survived += 1
            injector.arm("")
    finally:
        stop.set()
        driver.executor.shutdown()
        driver.node.destroy_node()
        rclpy.try_shutdown()
        for p in procs.values():
            p.terminate()
        for p in procs.values():
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    logged = [json.loads(line) for line in (workdir / "rounds.jsonl").read_text().splitlines()] if (
        workdir / "rounds.jsonl").exists() else []
    return {"faults_injected": len(injector.injected), "faults_survived": survived, "requests_lost": lost,
            "double_executions": sum(max(0, r["sim_grasps_attempted"] - r["grasps"]) for r in logged),
            "rounds": rounds, "rounds_logged": len(logged), "grasps": sum(r["grasps"] for r in logged),
            "reconnects": driver.reconnects, "faults": injector.injected}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="reliability_bench", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks" / "reliability.json")
    parser.add_argument("--rounds", type=int, default=6, help="cell rounds, one fault each (nodes in turn)")
    parser.add_argument("--num-objects", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--fuzz-examples", type=int, default=25)
    parser.add_argument("--soak-s", type=float, default=0.0, help="run the soak for this long (0: not run)")
    parser.add_argument("--skip-tests", action="store_true", help="fault injection only (keeps the other figures)")
    parser.add_argument("--soak-only", action="store_true", help="the soak only (keeps the other figures)")
    args = parser.parse_args(argv)
    t0 = time.monotonic()
    figures = json.loads(args.out.read_text()) if args.out.exists() else {}
    if args.soak_only:
        figures.update(run_soak(args.fuzz_examples, args.soak_s))
    else:
        if not args.skip_tests:
            figures.update({k: v for k, v in run_tests(args.fuzz_examples, args.soak_s).items()
                            if v is not None or k not in figures})
        figures.update(run_faults(args.rounds, args.seed, args.num_objects))
    figures.update({"date": date.today().isoformat(), "machine": machine_description(),
                    "command" + ("_soak" if args.soak_only else ""):
                        "python -m bayesgrasp_ros.reliability_bench " + " ".join(argv or sys.argv[1:]),
                    "wall_s" + ("_soak" if args.soak_only else ""): round(time.monotonic() - t0, 1)})
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(figures, indent=2) + "\n")
    print(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
