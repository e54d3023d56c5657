"""The clutter-removal benchmark (VGN/GIGA protocol, ../shared/notes/benchmark-protocol.md) with pluggable policies.

``python -m sim_bridge.sim.harness --policy heuristic --rounds 100 [--objects test] [--num-objects 5] [--camera FILE]``

The camera (resolution, K, depth encoding, near/far, noise, pose) is a camera YAML (``--camera FILE``,
:mod:`bayesgrasp_core.camera_config`, docs/camera.md); without one, the protocol's camera. ``--camera-radius``,
``--camera-polar``, ``--camera-azimuth`` and ``--no-noise`` still work and override the file's values.

A round: a new scene (seed = base seed + round), the objects counted right after it settles; then repeatedly
observe (one noisy depth frame from the configured view), ask the policy for ONE grasp, execute it with the free
Franka hand, remove the object if the grasp held, drop objects that left the workspace; the round ends when no
object is left, the policy returns no grasp, or 2 grasps fail in a row.

Metrics over all rounds: success rate = successful / executed grasps; percent cleared = objects removed by
successful grasps / objects placed (objects that fall out of the workspace are logged, not counted as cleared).
Both with a 95 % Wilson score interval (grasps, resp. objects, as Bernoulli trials). Each round is a JSON line in
``rounds.jsonl`` (a collision's attempt names what the hand touched, ``touched``: the table, the target, another object;
:data:`~sim_bridge.sim.gripper.TOUCHED_KINDS`; and where, ``contact_S``, metres);
``summary.json`` holds the totals and the failure breakdown by outcome (``outcomes``) and by what collisions touched
(``touched``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from bayesgrasp_core.camera_config import CameraConfig, CameraConfigError, CameraOnSphere, depth_as_encoded, \
    load_camera_file
from bayesgrasp_core.frames import pose7_to_matrix
from bayesgrasp_core.metrics import wilson_interval
from bayesgrasp_core.multiview import CameraFrame
from sim_bridge.sim.camera import DepthFrame, camera_fields
from sim_bridge.sim.geometry import CameraIntrinsics, WorkspaceConfig, camera_pose_on_sphere
from sim_bridge.sim.gripper import FrankaHand, GripperConfig, GraspResult
from sim_bridge.sim.oracle import OracleConfig, OraclePolicy
from sim_bridge.sim.policies import Grasp, HeuristicPolicy, Observation, Policy, RandomPolicy
from sim_bridge.sim.world import NoiseConfig, SceneConfig, SimWorld

__all__ = ["HarnessConfig", "RoundLog", "PlayedGrasp", "SETTLE_AFTER_GRASP_S", "wilson_interval", "play_grasp",
           "run_round", "run_benchmark", "summarize", "main", "read_jsonl", "camera_pose_W", "extra_camera_poses_W",
           "observe", "add_camera_arguments", "camera_from_args"]

SETTLE_AFTER_GRASP_S = 1.0
"""Simulated seconds the world settles after each grasp, before the next frame."""


@dataclass
class HarnessConfig:
    """A benchmark run: scenes, camera, gripper and stopping rule."""

    scene: SceneConfig = field(default_factory=lambda: SceneConfig(object_set="test"))
    camera: CameraIntrinsics = field(default_factory=CameraIntrinsics)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    gripper: GripperConfig = field(default_factory=GripperConfig)
    camera_radius_m: float = 0.6
    camera_polar_rad: float = math.pi / 3
    """The single side view of the protocol ("elevation" pi/3, measured from the vertical as VGN does)."""
    camera_azimuth_rad: float = 0.0
    camera_pose_W: list[float] | None = None
    """[x, y, z, qx, qy, qz, qw] of the optical frame in world (a camera file's pose_W); None: on the sphere above."""
    depth_encoding: str = "32FC1"
    """The depth as the policy receives it: 16UC1 rounds it to millimetres, as a 16-bit camera delivers it."""
    extra_view_azimuths_rad: tuple[float, ...] = ()
    """Cameras besides the protocol's one, on its sphere (camera_radius_m, camera_polar_rad) at these azimuths, each
    frame handed to the policy too (Observation.other_views; a setting of its own, not the protocol's)."""
    max_consecutive_failures: int = 2
    max_attempts_per_round: int = 50
    """Hard stop (a round cannot take more grasps than this)."""
    seed: int = 0


@dataclass
class RoundLog:
    """One round: seed, objects placed, and each attempt (grasp, outcome)."""

    round_index: int
    seed: int
    objects_placed: int
    attempts: list[dict] = field(default_factory=list)
    objects_cleared: int = 0
    objects_fell_out: int = 0
    end_reason: str = ""
    wall_s: float = 0.0


@dataclass(frozen=True)
class PlayedGrasp:
    """One grasp of clutter removal: the policy's grasp, what the hand did, the objects that then left the workspace."""

    grasp: Grasp
    result: GraspResult
    fell_out: int


def play_grasp(world: SimWorld, hand: FrankaHand, policy: Policy, observation: Callable[[], Observation],
               settle_s: float = SETTLE_AFTER_GRASP_S) -> PlayedGrasp | None:
    """The step of a round (the module docstring): park the hand, observe, ask the policy for one grasp, execute it
    with the free hand and park; a held object is removed, the world settles for settle_s and objects that left the
    workspace are dropped. None: the policy gave no grasp (nothing was executed)."""
    hand.park()
    grasp = policy(observation())
    if grasp is None:
        return None
    result = hand.execute(grasp.x_S, grasp.yaw_rad)
    hand.park()
    if result.success:
        world.remove_object(result.object_id)
    world.settle(settle_s)
    return PlayedGrasp(grasp, result, len(world.remove_outside_workspace()))


def camera_pose_W(cfg: HarnessConfig, workspace: WorkspaceConfig) -> np.ndarray:
    """T_WC (4, 4) of the configured camera: camera_pose_W when set, else on the sphere around the workspace."""
    if cfg.camera_pose_W is not None:
        return pose7_to_matrix(cfg.camera_pose_W)
    return camera_pose_on_sphere(workspace, cfg.camera_radius_m, cfg.camera_polar_rad, cfg.camera_azimuth_rad)


def extra_camera_poses_W(cfg: HarnessConfig, workspace: WorkspaceConfig) -> list[np.ndarray]:
    """T_WC (4, 4) of each extra camera (HarnessConfig.extra_view_azimuths_rad), in that order."""
    return [camera_pose_on_sphere(workspace, cfg.camera_radius_m, cfg.camera_polar_rad, azimuth)
            for azimuth in cfg.extra_view_azimuths_rad]


def observe(world: SimWorld, cfg: HarnessConfig, T_WC: np.ndarray) -> DepthFrame:
    """One frame of the configured camera (intrinsics, near/far, noise), its depth as the encoding delivers it."""
    frame = world.render_depth(cfg.camera, T_WC, cfg.noise)
    return replace(frame, depth_m=depth_as_encoded(frame.depth_m, cfg.depth_encoding))


def add_camera_arguments(parser: argparse.ArgumentParser) -> None:
    """``--camera FILE`` and the older per-value options (which override the file's values when given)."""
    parser.add_argument("--camera", type=Path, default=None,
                        help="camera YAML (docs/camera.md: resolution, K, encoding, near/far, noise, pose); "
                             "default: the protocol's camera")
    parser.add_argument("--camera-radius", type=float, default=None,
                        help=f"m from the workspace centre (default {CameraOnSphere.radius_m})")
    parser.add_argument("--camera-polar", type=float, default=None,
                        help=f"rad from the vertical (default {CameraOnSphere.polar_rad:.4f}, pi/3)")
    parser.add_argument("--camera-azimuth", type=float, default=None,
                        help=f"rad (default {CameraOnSphere.azimuth_rad})")
    parser.add_argument("--no-noise", action="store_true", help="noise-free depth")


def camera_from_args(parser: argparse.ArgumentParser, args: argparse.Namespace) -> CameraConfig:
    """The camera of the parsed arguments: the file (or the defaults) with the per-value options applied; a bad file
    or value ends the command with the reason (parser.error)."""
    try:
        camera = load_camera_file(args.camera) if args.camera is not None else CameraConfig()
        sphere = {key: value for key, value in (("radius_m", args.camera_radius), ("polar_rad", args.camera_polar),
                                                ("azimuth_rad", args.camera_azimuth)) if value is not None}
        if sphere and camera.pose_W is not None:
            raise CameraConfigError(f"{args.camera}: pose_W is set; --camera-radius/--camera-polar/--camera-azimuth "
                                    "place the camera on the sphere instead: use one or the other")
        if sphere:
            camera = replace(camera, on_sphere=replace(camera.on_sphere, **sphere))
        if args.no_noise:
            camera = replace(camera, noise=replace(camera.noise, enabled=False))
    except CameraConfigError as err:
        parser.error(str(err))
    return camera


def _attempt_record(played: PlayedGrasp) -> dict:
    """An attempt of rounds.jsonl: the grasp, its outcome, what a collision touched and where, the policy's info."""
    grasp, result = played.grasp, played.result
    attempt = {"x_S": [round(float(v), 5) for v in grasp.x_S], "yaw_rad": round(float(grasp.yaw_rad), 5),
               "success": result.success, "outcome": result.outcome.value}
    if result.touched:
        attempt["touched"] = list(result.touched)
    if result.contact_S is not None:
        attempt["contact_S"] = [round(float(v), 5) for v in result.contact_S]
    if grasp.info:
        attempt["info"] = {name: round(float(v), 5) for name, v in grasp.info.items() if math.isfinite(v)}
    return attempt


def run_round(world: SimWorld, policy: Policy, cfg: HarnessConfig, round_index: int) -> RoundLog:
    """Play one round of clutter removal (see the module docstring)."""
    t0 = time.perf_counter()
    seed = cfg.seed + round_index
    placed = world.new_scene(cfg.scene, seed=seed)
    log = RoundLog(round_index, seed, placed)
    T_WC = camera_pose_W(cfg, world.workspace)
    extra_T_WC = extra_camera_poses_W(cfg, world.workspace)
    hand = FrankaHand(world, cfg.gripper)
    failures = 0
    start_round, record_outcome = getattr(policy, "start_round", None), getattr(policy, "record_outcome", None)
    if start_round is not None:  # a policy that remembers its round (e.g. methods' full_memory)
        start_round()

    def observation() -> Observation:
        frame = observe(world, cfg, T_WC)
        others = tuple(CameraFrame(observe(world, cfg, T).depth_m, frame.K, T) for T in extra_T_WC)
        return Observation(frame.depth_m, frame.K, T_WC, world.workspace, frame.mask, others)

    try:
        while True:
            if not world.objects:
                log.end_reason = "cleared"
                break
            if failures >= cfg.max_consecutive_failures:
                log.end_reason = f"{failures} consecutive failures"
                break
            if len(log.attempts) >= cfg.max_attempts_per_round:
                log.end_reason = "attempt limit"
                break
            played = play_grasp(world, hand, policy, observation)
            if played is None:
                log.end_reason = "no grasp"
                break
            log.attempts.append(_attempt_record(played))
            if record_outcome is not None:
                record_outcome(played.grasp, played.result.success)
            log.objects_cleared += played.result.success
            failures = 0 if played.result.success else failures + 1
            log.objects_fell_out += played.fell_out
    finally:
        hand.close()
    log.wall_s = time.perf_counter() - t0
    return log


def read_jsonl(path: Path) -> list[dict]:
    """The records of a JSON-lines file up to the first incomplete one (a run killed while writing leaves one)."""
    records = []
    for line in path.read_text().splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return records


def summarize(logs: list[RoundLog]) -> dict:
    """Totals, rates with 95 % intervals, and the outcome breakdown of a list of rounds."""
    attempts = [a for r in logs for a in r.attempts]
    successes = sum(a["success"] for a in attempts)
    placed = sum(r.objects_placed for r in logs)
    cleared = sum(r.objects_cleared for r in logs)
    sr_lo, sr_hi = wilson_interval(successes, len(attempts))
    pc_lo, pc_hi = wilson_interval(cleared, placed)
    return {
        "rounds": len(logs),
        "grasps": len(attempts),
        "successes": successes,
        "objects_placed": placed,
        "objects_cleared": cleared,
        "objects_fell_out": sum(r.objects_fell_out for r in logs),
        "success_rate": successes / len(attempts) if attempts else 0.0,
        "success_rate_ci95": [sr_lo, sr_hi],
        "percent_cleared": 100.0 * cleared / placed if placed else 0.0,
        "percent_cleared_ci95": [100.0 * pc_lo, 100.0 * pc_hi],
        "outcomes": dict(Counter(a["outcome"] for a in attempts)),
        "touched": dict(Counter(f"{a['outcome']}: {' and '.join(a['touched'])}"
                                for a in attempts if a.get("touched"))),
        "end_reasons": dict(Counter(r.end_reason for r in logs)),
        "wall_s": sum(r.wall_s for r in logs),
    }


def run_benchmark(policy_factory: Callable[[], Policy], cfg: HarnessConfig, rounds: int, out: Path | None = None,
                  show_progress: bool = True, resume: bool = False) -> dict:
    """Run rounds with a fresh world; write rounds.jsonl and summary.json into out (if given). With resume, the
    rounds already in out/rounds.jsonl are kept and only the missing ones run (a round is fully determined by its
    scene seed, which also seeds the depth noise)."""
    from tqdm.auto import tqdm

    logs: list[RoundLog] = []
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        path = out / "rounds.jsonl"
        if resume and path.exists():
            logs = [RoundLog(**record) for record in read_jsonl(path)][:rounds]
            path.write_text("".join(json.dumps(asdict(log)) + "\n" for log in logs))
        else:
            path.write_text("")
    if len(logs) < rounds:
        policy = policy_factory()
        world = SimWorld(seed=cfg.seed)
        if hasattr(policy, "bind_world"):  # only the oracle, which cheats by design (sim_bridge.sim.oracle)
            policy.bind_world(world)
        try:
            for r in tqdm(range(len(logs), rounds), desc="rounds", disable=not show_progress):
                log = run_round(world, policy, cfg, r)
                logs.append(log)
                if out is not None:
                    with (out / "rounds.jsonl").open("a") as f:
                        f.write(json.dumps(asdict(log)) + "\n")
        finally:
            world.close()
    summary = summarize(logs)
    if out is not None:
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


POLICIES: dict[str, Callable[[int], Policy]] = {
    "random": lambda seed: RandomPolicy(seed),
    "heuristic": lambda seed: HeuristicPolicy(),
    "oracle": lambda seed: OraclePolicy(OracleConfig(seed=seed)),
}


def format_summary(name: str, s: dict) -> str:
    """One line per policy: success rate and percent cleared with intervals."""
    sr, (sl, sh) = 100 * s["success_rate"], s["success_rate_ci95"]
    pc, (pl, ph) = s["percent_cleared"], s["percent_cleared_ci95"]
    return (f"{name:<10} success {sr:5.1f} % [{100 * sl:4.1f}, {100 * sh:4.1f}]  cleared {pc:5.1f} % [{pl:4.1f}, "
            f"{ph:4.1f}]  ({s['rounds']} rounds, {s['grasps']} grasps, {s['objects_placed']} objects)")


def plot_summaries(summaries: dict[str, dict], path: Path) -> None:
    """Bar chart of success rate and percent cleared (95 % intervals) and the outcome breakdown, per policy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summaries)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(max(11.0, 0.75 * len(names)), 4.6))  # room for every name
    x = np.arange(len(names))
    for offset, key, ci_key, label, scale in ((-0.2, "success_rate", "success_rate_ci95", "success rate", 100.0),
                                              (0.2, "percent_cleared", "percent_cleared_ci95", "% cleared", 1.0)):
        values = np.array([scale * summaries[n][key] for n in names])
        ci = np.array([[scale * v for v in summaries[n][ci_key]] for n in names])  # (P, 2), in %
        ax1.bar(x + offset, values, 0.4, yerr=np.abs(ci.T - values), capsize=4, label=label)
    ax1.set_xticks(x, names, rotation=30, ha="right", fontsize=8)
    ax1.set_ylabel("%")
    ax1.set_ylim(0, 100)
    ax1.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2, fontsize=8, frameon=False)  # above the bars
    ax1.set_title("clutter removal (95 % Wilson intervals)", pad=22)
    outcomes = sorted({o for s in summaries.values() for o in s["outcomes"]})
    bottom = np.zeros(len(names))
    for outcome in outcomes:
        counts = np.array([summaries[n]["outcomes"].get(outcome, 0) for n in names], dtype=float)
        ax2.bar(x, counts, 0.5, bottom=bottom, label=outcome)
        bottom += counts
    ax2.set_xticks(x, names, rotation=30, ha="right", fontsize=8)
    ax2.set_ylabel("grasps")
    ax2.set_title("outcome of every grasp", pad=22)
    ax2.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=len(outcomes), fontsize=7, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description="Clutter-removal benchmark in simulation (VGN protocol).")
    parser.add_argument("--policy", choices=sorted(POLICIES), action="append",
                        help="repeatable; default: random and heuristic (oracle: the cell's ceiling, it cheats)")
    parser.add_argument("--rounds", type=int, default=100)
    parser.add_argument("--objects", default="test", help='"train", "test", a .urdf, or a file listing URDFs')
    parser.add_argument("--num-objects", type=int, default=5)
    parser.add_argument("--scene-type", choices=["packed", "pile"], default="packed")
    parser.add_argument("--scale-range", type=float, nargs=2, default=(0.6, 0.8))
    add_camera_arguments(parser)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("runs/harness"))
    args = parser.parse_args(argv)
    camera = camera_from_args(parser, args)
    cfg = HarnessConfig(
        scene=SceneConfig(scene_type=args.scene_type, num_objects=args.num_objects, object_set=args.objects,
                          scale_range=tuple(args.scale_range)),
        **camera_fields(camera), depth_encoding=camera.depth_encoding, seed=args.seed)
    summaries = {}
    for name in args.policy or ["random", "heuristic"]:
        summaries[name] = run_benchmark(lambda: POLICIES[name](args.seed), cfg, args.rounds, args.out / name)
        print(format_summary(name, summaries[name]), flush=True)
        print(f"           outcomes {summaries[name]['outcomes']}", flush=True)
    plot_summaries(summaries, args.out / "summary.png")
    print(f"per-round logs and summaries in {args.out}/<policy>/, plot {args.out}/summary.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
