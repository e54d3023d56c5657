"""Data-set generator: simulated scenes with depth, masks, clouds, occupancy samples and grasp trials.

``python -m sim_bridge.sim.datagen --out data/train --scenes 1000 [--workers 2] [--seed 0] [--objects train]``

Each scene (seed = base seed + scene index, so any scene can be regenerated alone): a packed (or pile) scene of N
objects; one depth frame from a random viewpoint on the camera sphere (radius 0.6 m, polar angle ~ U(0, pi/3),
azimuth ~ U(0, 2 pi)) with the dex noise; the object cloud P in S from the noisy depth under the ground-truth mask,
subsampled to 2048 points (uniformly without replacement; with replacement when fewer pixels are valid, flagged);
occupancy queries (half uniform in the workspace, half near the object surfaces: surface samples plus N(0, 1 cm)),
labelled exactly (:mod:`sim_bridge.sim.objects`); grasp trials h = (x, yaw) from the proposal

* with probability ``near_surface_fraction`` (0.8): x = a surface point + N(0, 1.5 cm) per axis, yaw ~ U(0, 2 pi);
* otherwise uniform h: x uniform in the workspace above the table, yaw ~ U(0, 2 pi),

each executed from the same settled state (a pybullet snapshot), with its success and outcome label.

Output: ``shard_00000.npz``, ... (``scenes_per_shard`` scenes each; written atomically, so an interrupted run
resumes by skipping finished shards) and ``manifest.json`` (schema, config, counts, throughput). Schema version 1,
arrays with a leading scene axis S:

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
grasp_from_surface (S, G) bool       drawn by the near-surface branch of the proposal
scene_seed         (S,) int64        seed of the scene
num_objects        (S,) int32        objects in the workspace after settling
================== ================= =====================================================================
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from sim_bridge.sim.geometry import CameraIntrinsics, back_project, camera_pose_on_sphere, invert_transform, transform_points
from sim_bridge.sim.gripper import FrankaHand, GraspOutcome, GripperConfig
from sim_bridge.sim.world import NoiseConfig, SceneConfig, SimWorld

__all__ = ["DataConfig", "SCHEMA_VERSION", "generate_scene", "generate", "load_shard", "main"]

SCHEMA_VERSION = 1
OUTCOMES = [o.value for o in GraspOutcome]


@dataclass
class DataConfig:
    """Everything that decides the generated data (saved in the manifest)."""

    scene: SceneConfig = field(default_factory=SceneConfig)
    camera: CameraIntrinsics = field(default_factory=CameraIntrinsics)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    gripper: GripperConfig = field(default_factory=GripperConfig)
    camera_radius_m: float = 0.6
    max_polar_rad: float = math.pi / 3
    num_points: int = 2048
    num_occupancy_queries: int = 8192
    grasps_per_scene: int = 64
    near_surface_fraction: float = 0.8
    near_surface_sigma_m: float = 0.015
    occupancy_surface_sigma_m: float = 0.01
    scenes_per_shard: int = 4
    seed: int = 0


def generate_scene(world: SimWorld, cfg: DataConfig, scene_seed: int) -> dict[str, np.ndarray]:
    """Build, observe, label and grasp one scene; arrays without the scene axis."""
    rng = np.random.default_rng(scene_seed)
    world.new_scene(cfg.scene, seed=scene_seed)
    ws = world.workspace
    T_WC = camera_pose_on_sphere(ws, cfg.camera_radius_m, float(rng.uniform(0.0, cfg.max_polar_rad)),
                                 float(rng.uniform(0.0, 2.0 * math.pi)))
    frame = world.render_depth(cfg.camera, T_WC, cfg.noise)
    T_SC = invert_transform(ws.T_WS) @ T_WC
    cloud = transform_points(T_SC, back_project(frame.depth_m, frame.K, frame.mask))
    points = np.zeros((cfg.num_points, 3), np.float32)
    if len(cloud):
        idx = rng.choice(len(cloud), cfg.num_points, replace=len(cloud) < cfg.num_points)
        points = cloud[idx].astype(np.float32)

    n_uniform = cfg.num_occupancy_queries // 2
    uniform = rng.uniform(ws.lower_S, ws.upper_S, size=(n_uniform, 3))
    surface = world.sample_surface_S(cfg.num_occupancy_queries - n_uniform)
    near = surface + rng.normal(0.0, cfg.occupancy_surface_sigma_m, size=surface.shape)
    queries = np.concatenate([uniform, near]) if len(surface) else rng.uniform(ws.lower_S, ws.upper_S,
                                                                              size=(cfg.num_occupancy_queries, 3))
    labels = world.occupancy_S(queries)

    hand = FrankaHand(world, cfg.gripper)
    state = world.save_state()
    g = cfg.grasps_per_scene
    from_surface = rng.random(g) < cfg.near_surface_fraction
    lo = np.array([0.0, 0.0, ws.table_height_S_m])
    x = rng.uniform(lo, ws.upper_S, size=(g, 3))
    if world.objects:
        anchors = world.sample_surface_S(g) + rng.normal(0.0, cfg.near_surface_sigma_m, size=(g, 3))
        x[from_surface] = anchors[from_surface]
    else:
        from_surface[:] = False
    x = np.clip(x, lo + np.array([0.0, 0.0, 0.005]), ws.upper_S)
    yaw = rng.uniform(0.0, 2.0 * math.pi, size=g)
    success = np.zeros(g, bool)
    outcome = np.zeros(g, np.uint8)
    for i in range(g):
        world.restore_state(state)
        result = hand.execute(x[i], float(yaw[i]))
        success[i] = result.success
        outcome[i] = OUTCOMES.index(result.outcome.value)
    hand.close()
    return {
        "depth_mm": np.clip(np.round(frame.depth_m * 1000.0), 0, 65535).astype(np.uint16),
        "mask": frame.mask,
        "K": frame.K.astype(np.float32),
        "T_WC": T_WC,
        "T_WS": ws.T_WS.copy(),
        "points_S": points,
        "points_valid": np.int32(len(cloud)),
        "occ_points_S": queries.astype(np.float32),
        "occ_labels": labels,
        "grasp_h": np.concatenate([x, np.cos(yaw)[:, None], np.sin(yaw)[:, None]], axis=1).astype(np.float32),
        "grasp_success": success,
        "grasp_outcome": outcome,
        "grasp_from_surface": from_surface,
        "scene_seed": np.int64(scene_seed),
        "num_objects": np.int32(len(world.objects)),
    }


def _shard_path(out: Path, index: int) -> Path:
    return out / f"shard_{index:05d}.npz"


def _write_shard(args: tuple[Path, int, int, DataConfig]) -> tuple[int, int, int, float]:
    """Generate one shard in this process; returns (index, scenes, trials, seconds)."""
    out, index, num_scenes, cfg = args
    t0 = time.perf_counter()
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
    return index, num_scenes, num_scenes * cfg.grasps_per_scene, time.perf_counter() - t0


def load_shard(path: str | Path) -> dict[str, np.ndarray]:
    """Read a shard (checks the schema version)."""
    with np.load(path) as data:
        version = int(data["schema_version"])
        if version != SCHEMA_VERSION:
            raise ValueError(f"{path}: schema version {version}, this code reads {SCHEMA_VERSION}")
        return {k: data[k] for k in data.files if k != "schema_version"}


def generate(out: Path, num_scenes: int, cfg: DataConfig, workers: int = 2, show_progress: bool = True) -> dict:
    """Generate (or resume) a data set of num_scenes scenes into out; returns the manifest."""
    from tqdm.auto import tqdm

    out.mkdir(parents=True, exist_ok=True)
    manifest_path = out / "manifest.json"
    config_json = json.loads(json.dumps(asdict(cfg), default=lambda o: o.tolist() if isinstance(o, np.ndarray) else str(o)))
    if manifest_path.exists():
        previous = json.loads(manifest_path.read_text())
        if previous["config"] != config_json:
            raise ValueError(f"{out} holds data made with another config; use another --out")
    num_shards = math.ceil(num_scenes / cfg.scenes_per_shard)
    todo = [(out, i, min(cfg.scenes_per_shard, num_scenes - i * cfg.scenes_per_shard), cfg)
            for i in range(num_shards) if not _shard_path(out, i).exists()]
    manifest = {"schema_version": SCHEMA_VERSION, "config": config_json, "outcomes": OUTCOMES,
                "num_scenes": num_scenes, "num_shards": num_shards}
    manifest_path.write_text(json.dumps(manifest, indent=2))
    t0 = time.perf_counter()
    scenes = trials = 0
    bar = tqdm(total=num_shards, initial=num_shards - len(todo), desc="shards", unit="shard", disable=not show_progress)
    if todo:
        ctx = mp.get_context("spawn")
        with ctx.Pool(processes=max(1, min(workers, len(todo)))) as pool:
            for _, n, t, _ in pool.imap_unordered(_write_shard, todo):
                scenes += n
                trials += t
                bar.update(1)
                bar.set_postfix(trials_per_s=f"{trials / (time.perf_counter() - t0):.1f}")
    bar.close()
    wall = time.perf_counter() - t0
    sizes = [p.stat().st_size for p in out.glob("shard_*.npz")]
    manifest.update({
        "this_run": {"scenes": scenes, "grasp_trials": trials, "wall_s": wall, "workers": workers,
                     "scenes_per_s": scenes / wall if scenes else None,
                     "grasp_trials_per_s": trials / wall if trials else None},
        "bytes_per_scene": sum(sizes) / max(1, num_scenes),
    })
    manifest_path.write_text(json.dumps(manifest, indent=2))
    return manifest


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description="Generate a bayesgrasp data set in simulation (resumable).")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--scenes", type=int, required=True)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--objects", default="train", help='"train", "test", a .urdf, or a file listing URDFs')
    parser.add_argument("--num-objects", type=int, default=5)
    parser.add_argument("--scene-type", choices=["packed", "pile"], default="packed")
    parser.add_argument("--grasps-per-scene", type=int, default=64)
    parser.add_argument("--queries", type=int, default=8192, help="occupancy queries per scene")
    parser.add_argument("--scenes-per-shard", type=int, default=4)
    parser.add_argument("--no-noise", action="store_true")
    args = parser.parse_args(argv)
    cfg = DataConfig(
        scene=SceneConfig(scene_type=args.scene_type, num_objects=args.num_objects, object_set=args.objects),
        noise=NoiseConfig(enabled=not args.no_noise), grasps_per_scene=args.grasps_per_scene,
        num_occupancy_queries=args.queries, scenes_per_shard=args.scenes_per_shard, seed=args.seed)
    manifest = generate(args.out, args.scenes, cfg, args.workers)
    run = manifest["this_run"]
    if run["scenes"]:
        print(f"{run['scenes']} scenes, {run['grasp_trials']} grasp trials in {run['wall_s']:.1f} s with "
              f"{args.workers} workers: {run['scenes_per_s']:.2f} scenes/s, {run['grasp_trials_per_s']:.1f} trials/s; "
              f"{manifest['bytes_per_scene'] / 1e3:.0f} kB per scene")
    else:
        print(f"nothing to do: all {manifest['num_shards']} shards of {args.out} exist")
    return 0


if __name__ == "__main__":
    sys.exit(main())
