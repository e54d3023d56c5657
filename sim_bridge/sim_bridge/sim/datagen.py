"""Data-set generator: simulated scenes with depth, masks, clouds, occupancy samples and labelled grasp trials.

``python -m sim_bridge.sim.datagen --out data/train --scenes 1000 [--engine process|ray|inline] [--workers 2]
[--ray-address ADDR] [--seed 0] [--objects train] [--grasps-per-scene 128] [--labels fast|dynamic]
[--mix near_surface=0.3,informed=0.6,uniform=0.1] [--posterior-weights DIR] [--num-objects 5]
[--min-objects N] [--polar-range MIN MAX] [--rollout-grasps K [--rollout-min-grasps M] [--rollout-weights DIR]]
[--extra-view-azimuths RAD ...]``

Each scene (seed = base seed + scene index, so any scene can be regenerated alone, by any engine and worker): a packed
(or pile) scene of N objects (``--num-objects``; with ``--min-objects``, N ~ U{min, ..., num-objects} per scene: the
sparse scenes that clutter removal reaches, which 5-object scenes never show), settled further until every object is
slower than ``settle_max_speed_m_s`` (at most ``settle_extra_s``: objects still creeping would move between the frame
and the trials); with ``--rollout-grasps K``, played first by up to K grasps of a model's own MAP under the
benchmark's rules and settled again (the states clutter removal leaves: :mod:`sim_bridge.sim.rollout`); one depth
frame from a random viewpoint on the camera sphere (radius 0.6 m, polar angle ~ U(0, pi/3), or U(``--polar-range``),
azimuth ~ U(0, 2 pi)) with the dex noise; the object cloud P in S from the noisy depth under
the ground-truth mask, subsampled to 2048 points (uniformly without replacement; with replacement when fewer pixels
are valid, flagged); occupancy queries (half uniform in the workspace, half near the object surfaces: surface samples
plus N(0, 1 cm)), labelled exactly (:mod:`sim_bridge.sim.objects`); grasp trials h = (x, yaw) from the proposal mix of
:mod:`sim_bridge.sim.proposals`, each labelled from the same settled state (a pybullet snapshot) by the fast labeller
of :mod:`sim_bridge.sim.fastlabel` (default) or the full dynamic trial (``--labels dynamic``).

Output: ``shard_00000.npz``, ... (``scenes_per_shard`` scenes each; written atomically, so an interrupted run
resumes by skipping finished shards) and ``manifest.json`` (schema, config, counts, throughput, the engine, the
success rate per proposal and the label paths). Schema version 2 (version 1 lacks the last two grasp keys), arrays
with a leading scene axis S:

================== ================= =====================================================================
key                shape, dtype      meaning
================== ================= =====================================================================
depth_mm           (S, H, W) uint16  noisy depth, millimetres, 0 = no reading (what a RealSense gives)
mask               (S, H, W) bool    ground-truth object mask
K                  (S, 3, 3) f32     intrinsics
T_WC               (S, 4, 4) f64     camera pose in W (optical frame)
T_WS               (S, 4, 4) f64     workspace pose in W
points_S           (S, 2048, 3) f32  object cloud in S, metres
points_valid       (S,) int32        valid object pixels before subsampling (< 2048: sampled with replacement)
occ_points_S       (S, Q, 3) f32     occupancy queries in S
occ_labels         (S, Q) bool       inside any object
grasp_h            (S, G, 5) f32     grasps (x, y, z, cos yaw, sin yaw) in S
grasp_success      (S, G) bool       the trial succeeded
grasp_outcome      (S, G) uint8      index into manifest["outcomes"]
grasp_from_surface (S, G) bool       drawn by the near-surface proposal
grasp_proposal     (S, G) uint8      index into manifest["proposals"] (sim_bridge.sim.proposals.PROPOSALS)
grasp_label_path   (S, G) uint8      index into manifest["label_paths"]: how the label was decided
scene_seed         (S,) int64        seed of the scene
num_objects        (S,) int32        objects in the workspace after settling
rollout_grasps     (S,) int32        grasps the rollout played before the frame (0: a fresh scene; newer sets)
rollout_successes  (S,) int32        of which held (each removed an object)
================== ================= =====================================================================

With ``--extra-view-azimuths``, further cameras' frames too (``view_depth_mm``, ``view_mask``, ``view_T_WC``; the
first view's arrays above are unchanged): :mod:`sim_bridge.sim.extra_views`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from sim_bridge.sim.datagen_stats import DYNAMIC_TRIAL, LABEL_PATHS, label_totals, summarize_labels
from sim_bridge.sim.engines import ENGINES, fan_out
from sim_bridge.sim.extra_views import depth_mm_of, extra_view_poses_W, render_extra_views
from sim_bridge.sim.fastlabel import FastLabelConfig, FastTrial
from sim_bridge.sim.geometry import CameraIntrinsics, back_project, camera_pose_on_sphere, invert_transform, transform_points
from sim_bridge.sim.gripper import FrankaHand, GraspOutcome, GripperConfig
from sim_bridge.sim.proposals import POSTERIOR_PICKS, PROPOSALS, ProposalMix, draw_grasps
from sim_bridge.sim.rollout import RolloutConfig, advance
from sim_bridge.sim.world import NoiseConfig, SceneConfig, SimWorld

__all__ = ["DataConfig", "SCHEMA_VERSION", "LABEL_PATHS", "generate_scene", "generate", "load_shard",
           "summarize_labels", "parse_mix", "main"]

SCHEMA_VERSION = 2
READABLE_SCHEMAS = (1, 2)
OUTCOMES = [o.value for o in GraspOutcome]
OBJECT_COUNT_STREAM = 1
"""Second word of the seed of the generator that draws a scene's object count (``DataConfig.min_objects``)."""
ADDED_FIELDS = {"min_objects": None, "min_polar_rad": 0.0, "rollout": asdict(RolloutConfig()),
                "rollout.min_grasps": 0, "extra_view_azimuths_rad": []}
"""DataConfig fields newer than some data sets, with the value those sets were made with (a dotted name: a field of
a nested config)."""


@dataclass
class DataConfig:
    """Everything that decides the generated data (saved in the manifest)."""

    scene: SceneConfig = field(default_factory=SceneConfig)
    camera: CameraIntrinsics = field(default_factory=CameraIntrinsics)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    gripper: GripperConfig = field(default_factory=GripperConfig)
    proposals: ProposalMix = field(default_factory=ProposalMix)
    labels: str = "fast"
    """"fast" (sim_bridge.sim.fastlabel) or "dynamic" (the full trial of every grasp)."""
    fast_label: FastLabelConfig = field(default_factory=FastLabelConfig)
    camera_radius_m: float = 0.6
    max_polar_rad: float = math.pi / 3
    min_polar_rad: float = 0.0
    """The viewpoint's polar angle (from the vertical) is drawn uniformly in [min_polar_rad, max_polar_rad]; the
    benchmark's fixed camera sits at pi/3, the top of the default range."""
    num_points: int = 2048
    num_occupancy_queries: int = 8192
    grasps_per_scene: int = 128
    settle_extra_s: float = 2.0
    """Extra settling after the scene is built, at most this long ..."""
    settle_max_speed_m_s: float = 0.001
    """... until every object is slower than this."""
    occupancy_surface_sigma_m: float = 0.01
    scenes_per_shard: int = 4
    seed: int = 0
    min_objects: int | None = None
    """None: every scene places ``scene.num_objects``; n: each scene places a count drawn uniformly in
    [n, scene.num_objects] from its own seed (the sparse scenes clutter removal reaches once objects are gone)."""
    rollout: RolloutConfig = field(default_factory=RolloutConfig)
    """How many grasps of which model's MAP play each scene before its frame (default: none, fresh scenes)."""
    extra_view_azimuths_rad: tuple[float, ...] = ()
    """Further cameras, each at the first view's polar angle and its azimuth plus this (sim_bridge.sim.extra_views)."""

    def __post_init__(self) -> None:
        if self.labels not in ("fast", "dynamic"):
            raise ValueError(f"labels must be 'fast' or 'dynamic', got {self.labels!r}")
        if self.grasps_per_scene < 1 or self.scenes_per_shard < 1:
            raise ValueError("grasps_per_scene and scenes_per_shard must be >= 1")
        if not 0.0 <= self.min_polar_rad <= self.max_polar_rad <= math.pi / 2:
            raise ValueError(f"need 0 <= min_polar_rad <= max_polar_rad <= pi/2, got [{self.min_polar_rad}, "
                             f"{self.max_polar_rad}]")
        if not all(math.isfinite(a) for a in self.extra_view_azimuths_rad):
            raise ValueError(f"extra_view_azimuths_rad must be finite radians, got {self.extra_view_azimuths_rad}")
        if self.min_objects is not None and not 1 <= self.min_objects <= self.scene.num_objects:
            raise ValueError(f"min_objects must be in [1, num_objects = {self.scene.num_objects}], "
                             f"got {self.min_objects}")

    def scene_for(self, scene_seed: int) -> SceneConfig:
        """The scene config of one scene: ``scene`` with its object count drawn when ``min_objects`` is set (from a
        generator of its own, so the scene's other draws are those of a fixed-count scene of that size)."""
        if self.min_objects is None:
            return self.scene
        count = np.random.default_rng([scene_seed, OBJECT_COUNT_STREAM]).integers(self.min_objects,
                                                                                 self.scene.num_objects + 1)
        return replace(self.scene, num_objects=int(count))


def _observe(world: SimWorld, cfg: DataConfig, rng: np.random.Generator):  # noqa: ANN202
    """The scene's frame from a viewpoint drawn on the camera sphere, its object cloud in S (from the ground-truth
    mask), and the viewpoint's polar angle and azimuth (rad)."""
    ws = world.workspace
    polar_rad = float(rng.uniform(cfg.min_polar_rad, cfg.max_polar_rad))
    azimuth_rad = float(rng.uniform(0.0, 2.0 * math.pi))
    T_WC = camera_pose_on_sphere(ws, cfg.camera_radius_m, polar_rad, azimuth_rad)
    frame = world.render_depth(cfg.camera, T_WC, cfg.noise)
    T_SC = invert_transform(ws.T_WS) @ T_WC
    return frame, transform_points(T_SC, back_project(frame.depth_m, frame.K, frame.mask)), polar_rad, azimuth_rad


def _occupancy(world: SimWorld, cfg: DataConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    ws = world.workspace
    n_uniform = cfg.num_occupancy_queries // 2
    uniform = rng.uniform(ws.lower_S, ws.upper_S, size=(n_uniform, 3))
    surface = world.sample_surface_S(cfg.num_occupancy_queries - n_uniform)
    near = surface + rng.normal(0.0, cfg.occupancy_surface_sigma_m, size=surface.shape)
    queries = np.concatenate([uniform, near]) if len(surface) else rng.uniform(ws.lower_S, ws.upper_S,
                                                                              size=(cfg.num_occupancy_queries, 3))
    return queries, world.occupancy_S(queries)


def _label(world: SimWorld, cfg: DataConfig, h: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Success (G,), outcome index (G,) and label path index (G,) of the grasps h (G, 4) from the current state."""
    hand = FrankaHand(world, cfg.gripper)
    fast = FastTrial(world, hand, cfg.fast_label) if cfg.labels == "fast" else None
    hand.park()
    state = world.save_state()
    g = len(h)
    success, outcome, path = np.zeros(g, bool), np.zeros(g, np.uint8), np.zeros(g, np.uint8)
    try:
        for i in range(g):
            world.restore_state(state)
            if fast is None:
                result, how = hand.execute(h[i, :3], float(h[i, 3])), DYNAMIC_TRIAL
            else:
                labelled = fast.run(h[i, :3], float(h[i, 3]))
                result, how = labelled.result, labelled.path.value
            success[i] = result.success
            outcome[i] = OUTCOMES.index(result.outcome.value)
            path[i] = LABEL_PATHS.index(how)
    finally:
        world.restore_state(state)
        if fast is not None:
            fast.close()
        hand.close()
    return success, outcome, path


def generate_scene(world: SimWorld, cfg: DataConfig, scene_seed: int) -> dict[str, np.ndarray]:
    """Build, observe, label and grasp one scene; arrays without the scene axis."""
    rng = np.random.default_rng(scene_seed)
    world.new_scene(cfg.scene_for(scene_seed), seed=scene_seed)
    world.settle(cfg.settle_extra_s, cfg.settle_max_speed_m_s)
    world.remove_outside_workspace()
    rollout = advance(world, cfg.rollout, scene_seed, cfg.camera, cfg.noise, cfg.gripper)
    if rollout.played:
        world.settle(cfg.settle_extra_s, cfg.settle_max_speed_m_s)
        world.remove_outside_workspace()
    frame, cloud, polar_rad, azimuth_rad = _observe(world, cfg, rng)
    points = np.zeros((cfg.num_points, 3), np.float32)
    if len(cloud):
        idx = rng.choice(len(cloud), cfg.num_points, replace=len(cloud) < cfg.num_points)
        points = cloud[idx].astype(np.float32)
    queries, labels = _occupancy(world, cfg, rng)
    h, proposal = draw_grasps(world, frame, cfg.grasps_per_scene, cfg.proposals, rng)
    success, outcome, path = _label(world, cfg, h)
    views = {} if not cfg.extra_view_azimuths_rad else render_extra_views(
        world, cfg.camera, cfg.noise, extra_view_poses_W(world, cfg.camera_radius_m, polar_rad, azimuth_rad,
                                                         cfg.extra_view_azimuths_rad), scene_seed)
    yaw = h[:, 3]
    return {
        "depth_mm": depth_mm_of(frame.depth_m),
        "mask": frame.mask,
        "K": frame.K.astype(np.float32),
        "T_WC": frame.T_WC,
        "T_WS": world.workspace.T_WS.copy(),
        "points_S": points,
        "points_valid": np.int32(len(cloud)),
        "occ_points_S": queries.astype(np.float32),
        "occ_labels": labels,
        "grasp_h": np.concatenate([h[:, :3], np.cos(yaw)[:, None], np.sin(yaw)[:, None]], axis=1).astype(np.float32),
        "grasp_success": success,
        "grasp_outcome": outcome,
        "grasp_from_surface": proposal == PROPOSALS.index("near_surface"),
        "grasp_proposal": proposal,
        "grasp_label_path": path,
        "scene_seed": np.int64(scene_seed),
        "num_objects": np.int32(len(world.objects)),
        "rollout_grasps": np.int32(rollout.played),
        "rollout_successes": np.int32(rollout.successes),
        **views,
    }


def _shard_path(out: Path, index: int) -> Path:
    return out / f"shard_{index:05d}.npz"


def write_shard(out: Path, index: int, num_scenes: int, cfg: DataConfig) -> dict:
    """Generate one shard in this process; returns its counts: index, scenes, trials, seconds, and per proposal
    the (trials, successes), per label path the trials (for the manifest)."""
    t0, cpu0 = time.perf_counter(), time.process_time()
    world = SimWorld(seed=cfg.seed)
    try:
        first = index * cfg.scenes_per_shard
        scenes = [generate_scene(world, cfg, cfg.seed + first + k) for k in range(num_scenes)]
    finally:
        world.close()
    stacked = {key: np.stack([s[key] for s in scenes]) for key in scenes[0]}
    tmp = out / f".shard_{index:05d}.tmp.npz"
    np.savez_compressed(tmp, schema_version=np.int32(SCHEMA_VERSION), **stacked)
    os.replace(tmp, _shard_path(out, index))
    return {"index": index, "scenes": num_scenes, "trials": num_scenes * cfg.grasps_per_scene,
            "seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - cpu0, **summarize_labels(stacked)}


def load_shard(path: str | Path) -> dict[str, np.ndarray]:
    """Read a shard (checks the schema version)."""
    with np.load(path) as data:
        version = int(data["schema_version"])
        if version not in READABLE_SCHEMAS:
            raise ValueError(f"{path}: schema version {version}, this code reads {READABLE_SCHEMAS}")
        return {k: data[k] for k in data.files if k != "schema_version"}


def _config_json(cfg: DataConfig) -> dict:
    """The manifest's config; fields added after data sets were made are left out while at the value those sets were
    made with (:data:`ADDED_FIELDS`), so an old data set still resumes."""
    config = json.loads(json.dumps(asdict(cfg), default=lambda o: o.tolist() if isinstance(o, np.ndarray) else str(o)))
    for name, old_value in ADDED_FIELDS.items():
        *parents, leaf = name.split(".")
        fields = config
        for parent in parents:
            fields = fields.get(parent, {}) if isinstance(fields, dict) else {}
        if isinstance(fields, dict) and leaf in fields and fields[leaf] == old_value:
            fields.pop(leaf)
    return config


def generate(out: Path, num_scenes: int, cfg: DataConfig, workers: int = 2, show_progress: bool = True,
             engine: str = "process", ray_address: str | None = None) -> dict:
    """Generate (or resume) a data set of num_scenes scenes into out with the given engine; returns the manifest."""
    from tqdm.auto import tqdm

    out.mkdir(parents=True, exist_ok=True)
    manifest_path = out / "manifest.json"
    config_json = _config_json(cfg)
    previous: dict = {}
    if manifest_path.exists():
        previous = json.loads(manifest_path.read_text())
        if previous["config"] != config_json:
            raise ValueError(f"{out} holds data made with another config; use another --out")
    num_shards = math.ceil(num_scenes / cfg.scenes_per_shard)
    todo = [(out, i, min(cfg.scenes_per_shard, num_scenes - i * cfg.scenes_per_shard), cfg)
            for i in range(num_shards) if not _shard_path(out, i).exists()]
    manifest = {"schema_version": SCHEMA_VERSION, "config": config_json, "outcomes": OUTCOMES,
                "proposals": list(PROPOSALS), "label_paths": LABEL_PATHS,
                "num_scenes": num_scenes, "num_shards": num_shards}
    manifest_path.write_text(json.dumps(manifest, indent=2))
    t0 = time.perf_counter()
    scenes = trials = 0
    cpu_s = 0.0
    bar = tqdm(total=num_shards, initial=num_shards - len(todo), desc="shards", unit="shard", disable=not show_progress)
    for done in fan_out(write_shard, todo, engine, workers, ray_address):
        scenes += done["scenes"]
        trials += done["trials"]
        cpu_s += done["cpu_seconds"]
        bar.update(1)
        bar.set_postfix(trials_per_s=f"{trials / (time.perf_counter() - t0):.1f}")
    bar.close()
    wall = time.perf_counter() - t0
    sizes = [p.stat().st_size for p in out.glob("shard_*.npz")]
    run = {"scenes": scenes, "grasp_trials": trials, "wall_s": wall, "engine": engine, "workers": workers,
           "ray_address": ray_address, "scenes_per_s": scenes / wall if scenes else None,
           "grasp_trials_per_s": trials / wall if trials else None, "worker_cpu_s": cpu_s,
           "grasp_trials_per_worker_cpu_s": trials / cpu_s if cpu_s else None}
    manifest.update({
        # a resume that found every shard made keeps the record of the run that made them
        "this_run": previous["this_run"] if not scenes and "this_run" in previous else run,
        "totals": label_totals(out),
        "bytes_per_scene": sum(sizes) / max(1, num_scenes),
    })
    manifest_path.write_text(json.dumps(manifest, indent=2))
    return manifest


def parse_mix(text: str, posterior_weights: str | None = None, posterior_pick: str = "random") -> ProposalMix:
    """"near_surface=0.3,informed=0.6,uniform=0.1" -> ProposalMix (unnamed proposals get 0)."""
    fractions = dict.fromkeys(PROPOSALS, 0.0)
    for item in filter(None, (t.strip() for t in text.split(","))):
        name, _, value = item.partition("=")
        if name not in fractions:
            raise ValueError(f"unknown proposal {name!r} in --mix; known: {', '.join(PROPOSALS)}")
        fractions[name] = float(value)
    return ProposalMix(**fractions, posterior_weights=posterior_weights, posterior_pick=posterior_pick)


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    default_mix = ProposalMix()
    parser = argparse.ArgumentParser(description="Generate a bayesgrasp data set in simulation (resumable).")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--scenes", type=int, required=True)
    parser.add_argument("--engine", choices=ENGINES, default="process",
                        help="process: a local process pool; ray: Ray tasks (local, or a cluster with --ray-address); "
                             "inline: this process")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--ray-address", default=None, help='a Ray cluster ("auto", "ray://host:10001"); default: local')
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--objects", default="train", help='"train", "test", a .urdf, or a file listing URDFs')
    parser.add_argument("--num-objects", type=int, default=5, help="objects per scene (the most, with --min-objects)")
    parser.add_argument("--min-objects", type=int, default=None,
                        help="draw each scene's object count uniformly in [this, --num-objects] (sparse scenes, as "
                             "clutter removal leaves them)")
    parser.add_argument("--scene-type", choices=["packed", "pile"], default="packed")
    parser.add_argument("--grasps-per-scene", type=int, default=DataConfig.grasps_per_scene)
    parser.add_argument("--labels", choices=["fast", "dynamic"], default="fast")
    parser.add_argument("--mix", default=",".join(f"{n}={f:g}" for n, f in zip(PROPOSALS, default_mix.fractions()) if f),
                        help="proposal fractions, e.g. near_surface=0.3,informed=0.6,uniform=0.1 (see proposals.py)")
    parser.add_argument("--posterior-weights", default=None, help="weights directory for the posterior proposal")
    parser.add_argument("--posterior-pick", choices=POSTERIOR_PICKS, default="random",
                        help="the posterior proposal's grasps: random among its samples and the MAP, or the top ranked")
    parser.add_argument("--queries", type=int, default=8192, help="occupancy queries per scene")
    parser.add_argument("--scenes-per-shard", type=int, default=4)
    parser.add_argument("--settle-extra", type=float, default=DataConfig.settle_extra_s,
                        help="s of extra settling at most (0: the protocol's settling only, as schema-1 data)")
    parser.add_argument("--no-noise", action="store_true")
    parser.add_argument("--polar-range", type=float, nargs=2, default=(0.0, DataConfig.max_polar_rad),
                        metavar=("MIN", "MAX"), help="the viewpoint's polar angle range, rad from the vertical "
                        "(default 0 to pi/3; the benchmark's camera is at pi/3)")
    parser.add_argument("--rollout-grasps", type=int, default=0, metavar="K",
                        help="play each scene first with up to K grasps (drawn in 0..K) of a model's MAP under the "
                             "benchmark's rules: the states clutter removal leaves (default 0: fresh scenes)")
    parser.add_argument("--rollout-min-grasps", type=int, default=0, metavar="M",
                        help="draw the rollout's grasps in M..K instead (M > 0 leans the data towards a round's last "
                             "objects; default 0)")
    parser.add_argument("--rollout-weights", default=None,
                        help="weights directory of the model that plays the rollout (default: --posterior-weights)")
    parser.add_argument("--extra-view-azimuths", type=float, nargs="+", default=(), metavar="RAD",
                        help="record further cameras' frames, each at the first view's polar angle and its azimuth "
                             "plus this (pi: across the workspace; sim_bridge.sim.extra_views)")
    args = parser.parse_args(argv)
    try:
        cfg = DataConfig(
            scene=SceneConfig(scene_type=args.scene_type, num_objects=args.num_objects, object_set=args.objects),
            noise=NoiseConfig(enabled=not args.no_noise), grasps_per_scene=args.grasps_per_scene,
            proposals=parse_mix(args.mix, args.posterior_weights, args.posterior_pick), labels=args.labels,
            num_occupancy_queries=args.queries, scenes_per_shard=args.scenes_per_shard, seed=args.seed,
            settle_extra_s=args.settle_extra, min_objects=args.min_objects, min_polar_rad=args.polar_range[0],
            max_polar_rad=args.polar_range[1], extra_view_azimuths_rad=tuple(args.extra_view_azimuths),
            rollout=RolloutConfig(max_grasps=args.rollout_grasps, min_grasps=args.rollout_min_grasps,
                                  weights=args.rollout_weights or (args.posterior_weights if args.rollout_grasps else None)))
    except ValueError as err:
        parser.error(str(err))
    manifest = generate(args.out, args.scenes, cfg, args.workers, engine=args.engine, ray_address=args.ray_address)
    run, totals = manifest["this_run"], manifest["totals"]
    if run["scenes"]:
        print(f"{run['scenes']} scenes, {run['grasp_trials']} grasp trials in {run['wall_s']:.1f} s with "
              f"{args.workers} workers ({args.engine}): {run['scenes_per_s']:.2f} scenes/s, "
              f"{run['grasp_trials_per_s']:.1f} trials/s; {manifest['bytes_per_scene'] / 1e3:.0f} kB per scene")
    else:
        print(f"nothing to do: all {manifest['num_shards']} shards of {args.out} exist")
    if totals["grasp_trials"]:
        rates = ", ".join(f"{n} {100 * v['success_rate']:.1f} %" for n, v in totals["per_proposal_success"].items())
        print(f"positives {100 * totals['positive_fraction']:.1f} % of {totals['grasp_trials']} trials ({rates})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
