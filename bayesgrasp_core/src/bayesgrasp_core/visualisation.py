"""A picture of a plan without RViz: a PNG in the camera image, and a 3D recording for the rerun viewer (no ROS).

* :func:`plot_plan` writes a PNG: the depth image with the object mask, the posterior samples' TCP positions
  projected into it (coloured by log posterior), the top candidates and the MAP grasp as gripper outlines (the
  Franka hand's fingers and palm, :class:`bayesgrasp_core.approach.HandGeometry`) projected through K and T_WC.
* :func:`record_plan` writes a rerun recording (``.rrd``; open it with ``rerun FILE.rrd``, the viewer that comes
  with ``pip install rerun-sdk``): the object cloud, the whole observed scene, the camera with its depth image, the
  candidates and the MAP as gripper line strips and the samples as points, all in the workspace frame S (z up).
  rerun-sdk is optional: only this function imports it.
* :class:`PlanImageWriter` writes :func:`plot_plan`'s PNG from a background thread (infer_node's ``debug_dir``).

Frames and units: grasps h = (x, y, z, cos, sin) in S (metres), R_SE = Rz(theta) Rx(pi), fingers closing along E's
y axis; T_WC, T_WS are (4, 4) in W; K is (3, 3) in pixels.

    python -m bayesgrasp_core.visualisation --scene tests/fixtures/scene_test_seed0.npz --png plan.png --rrd plan.rrd

(the scene file: ``depth_mm`` (H, W) uint16 or ``depth_m`` float, ``K``, ``T_WC``, ``T_WS``, optionally ``mask``).
"""

from __future__ import annotations

import argparse
import os
import queue
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bayesgrasp_core.approach import HandGeometry
from bayesgrasp_core.frames import back_project, invert_transform, rot_x, rot_z, transform_points

__all__ = ["VisualisationConfig", "gripper_strips_S", "project_S", "plot_plan", "record_plan", "PlanImageWriter",
           "main"]


@dataclass
class VisualisationConfig:
    """What a plan's picture shows."""

    max_candidates: int = 5
    """Posterior samples drawn as gripper outlines besides the MAP (the best first)."""
    max_samples: int = 512
    """Samples drawn as points (the best first)."""
    hand: HandGeometry = field(default_factory=HandGeometry)
    dpi: int = 100
    map_colour: str = "#e4002b"
    candidate_colour: str = "#ff9f1c"
    mask_colour: tuple[float, float, float, float] = (0.0, 0.9, 1.0, 0.35)
    """RGBA of the mask overlay."""


def _samples(result) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001 - a bayesgrasp_core.posterior.PlanResult
    """The posterior samples (N, 5) best first with log posteriors (N,); the prior samples where none were drawn."""
    if len(result.samples):
        return np.asarray(result.samples), np.asarray(result.sample_log_posterior)
    order = np.argsort(-np.asarray(result.prior_log_posterior))
    return np.asarray(result.prior_samples)[order], np.asarray(result.prior_log_posterior)[order]


def gripper_strips_S(h: np.ndarray, hand: HandGeometry | None = None) -> np.ndarray:
    """Gripper outlines of grasps h (N, 5) in S as line strips (N, 2, 4, 3), metres: per grasp the U of the open
    fingers and palm (fingertip, finger base, other finger base, other fingertip) and the wrist (palm centre, up
    by the palm height, padded by repeating its end)."""
    g = hand if hand is not None else HandGeometry()
    y, base, top = g.opening_m / 2, -g.finger_length_m, -(g.finger_length_m + g.palm_height_m)
    u_E = np.array([[0.0, y, 0.0], [0.0, y, base], [0.0, -y, base], [0.0, -y, 0.0]])
    wrist_E = np.array([[0.0, 0.0, base], [0.0, 0.0, top], [0.0, 0.0, top], [0.0, 0.0, top]])
    strips = []
    for row in np.atleast_2d(h):
        R_SE = rot_z(float(np.arctan2(row[4], row[3]))) @ rot_x(np.pi)
        strips.append([u_E @ R_SE.T + row[:3], wrist_E @ R_SE.T + row[:3]])
    return np.asarray(strips, dtype=np.float64).reshape(-1, 2, 4, 3)


def project_S(points_S: np.ndarray, K: np.ndarray, T_WC: np.ndarray, T_WS: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (..., 3) in S -> pixels (..., 2) as (u, v) and a mask (...) of those in front of the camera."""
    pts = np.asarray(points_S, dtype=np.float64)
    points_C = transform_points(invert_transform(T_WC) @ T_WS, pts.reshape(-1, 3))
    z = points_C[:, 2]
    uv = (points_C @ np.asarray(K, dtype=np.float64).T)[:, :2] / np.where(z > 1e-6, z, np.nan)[:, None]
    return uv.reshape(*pts.shape[:-1], 2), (z > 1e-6).reshape(pts.shape[:-1])


def plot_plan(path: str | Path, depth_m: np.ndarray, K: np.ndarray, T_WC: np.ndarray, T_WS: np.ndarray, result,  # noqa: ANN001
              mask: np.ndarray | None = None, config: VisualisationConfig | None = None) -> Path:
    """Write the PNG of one plan (module docstring) and return its path.

    Args:
        path: the PNG to write (its directory is created).
        depth_m: (H, W) metric depth (0 / NaN = no reading); K: (3, 3); T_WC, T_WS: (4, 4) in W.
        result: plan()'s PlanResult for this frame.
        mask: (H, W) bool object mask the plan used; None: not drawn.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cfg = config if config is not None else VisualisationConfig()
    depth = np.where(np.isfinite(depth_m) & (depth_m > 0), depth_m, np.nan)
    h, w = depth.shape
    fig, ax = plt.subplots(figsize=(w / cfg.dpi * 1.2, h / cfg.dpi * 1.25), dpi=cfg.dpi)
    shown = ax.imshow(depth, cmap="gray_r")
    fig.colorbar(shown, ax=ax, location="bottom", fraction=0.04, pad=0.02, label="depth (m); mask in cyan")
    if mask is not None:
        overlay = np.zeros((h, w, 4))
        overlay[np.asarray(mask, dtype=bool)] = cfg.mask_colour
        ax.imshow(overlay)
    samples, log_post = _samples(result)
    samples, log_post = samples[: cfg.max_samples], log_post[: cfg.max_samples]
    if len(samples):
        uv, front = project_S(samples[:, :3], K, T_WC, T_WS)
        dots = ax.scatter(uv[front, 0], uv[front, 1], c=log_post[front], s=6, cmap="viridis", zorder=3)
        fig.colorbar(dots, ax=ax, fraction=0.035, pad=0.02, label="log posterior of a sample (its TCP)")
    grasps = [(row, cfg.candidate_colour, 1.2) for row in samples[: cfg.max_candidates][::-1]]
    for row, colour, width in grasps + [(np.asarray(result.h_map), cfg.map_colour, 2.5)]:
        for strip in gripper_strips_S(row[None], cfg.hand)[0]:
            uv, front = project_S(strip, K, T_WC, T_WS)
            if front.all():
                ax.plot(uv[:, 0], uv[:, 1], color=colour, lw=width, zorder=4)
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.set_title(f"MAP (red) log p {result.log_posterior_map:.2f}, top {min(cfg.max_candidates, len(samples))} "
                 f"candidates (orange), {len(samples)} samples; {result.num_object_points} object points", fontsize=9)
    ax.set_axis_off()
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.part")  # written whole, then renamed: a watcher never reads half a PNG
    try:
        fig.savefig(partial, format=path.suffix.lstrip(".") or "png")
        os.replace(partial, path)
    finally:
        plt.close(fig)
        partial.unlink(missing_ok=True)
    return path


def record_plan(path: str | Path, depth_m: np.ndarray, K: np.ndarray, T_WC: np.ndarray, T_WS: np.ndarray, result,  # noqa: ANN001
                mask: np.ndarray | None = None, points_S: np.ndarray | None = None,
                config: VisualisationConfig | None = None) -> Path:
    """Write a rerun recording (.rrd) of one plan in S: the scene and object clouds, the camera and its depth image,
    the MAP and candidates as gripper line strips, the samples as points. points_S (M, 3): the object cloud the plan
    used (default: the masked depth back-projected). Raises ImportError with the install line without rerun-sdk."""
    try:
        import rerun as rr
    except ImportError as err:
        raise ImportError("the 3D recording needs rerun-sdk: pip install rerun-sdk==0.41.0") from err
    cfg = config if config is not None else VisualisationConfig()
    T_SC = invert_transform(T_WS) @ T_WC
    valid = np.isfinite(depth_m) & (depth_m > 0)
    scene_S = transform_points(T_SC, back_project(depth_m, K, valid))
    if points_S is None and mask is not None:
        points_S = transform_points(T_SC, back_project(depth_m, K, np.asarray(mask, dtype=bool) & valid))
    rec = rr.RecordingStream("bayesgrasp_plan")
    rec.save(str(path))
    rec.log("workspace", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("workspace/scene", rr.Points3D(scene_S, colors=[150, 150, 150], radii=0.0008))
    if points_S is not None:
        rec.log("workspace/object_cloud", rr.Points3D(points_S, colors=[0, 200, 255], radii=0.0015))
    rec.log("workspace/camera", rr.Transform3D(translation=T_SC[:3, 3], mat3x3=T_SC[:3, :3]))
    rec.log("workspace/camera/image", rr.Pinhole(image_from_camera=K, width=depth_m.shape[1],
                                                 height=depth_m.shape[0]))
    rec.log("workspace/camera/image/depth", rr.DepthImage(np.where(valid, depth_m, 0.0).astype(np.float32), meter=1.0))
    samples, log_post = _samples(result)
    samples, log_post = samples[: cfg.max_samples], log_post[: cfg.max_samples]
    if len(samples):
        rec.log("workspace/samples", rr.Points3D(samples[:, :3], radii=0.002,
                                                 colors=_viridis(log_post)))
        top = gripper_strips_S(samples[: cfg.max_candidates], cfg.hand).reshape(-1, 4, 3)
        rec.log("workspace/candidates", rr.LineStrips3D(top, colors=[255, 159, 28], radii=0.001))
    rec.log("workspace/map_grasp", rr.LineStrips3D(gripper_strips_S(np.asarray(result.h_map)[None], cfg.hand)[0],
                                                   colors=[228, 0, 43], radii=0.002))
    rec.flush()
    rec.disconnect()
    return Path(path)


def _viridis(values: np.ndarray) -> np.ndarray:
    """(N,) values -> (N, 3) uint8 viridis colours over their range."""
    from matplotlib import colormaps

    v = np.asarray(values, dtype=np.float64)
    span = np.ptp(v) if len(v) else 0.0
    return (255 * colormaps["viridis"]((v - v.min()) / span if span > 0 else np.zeros_like(v))[:, :3]).astype(np.uint8)


class PlanImageWriter:
    """Writes :func:`plot_plan`'s PNG for each submitted plan from one background thread, off the caller's path; a
    plan submitted while another is drawn replaces any still waiting (the newest is kept). Errors go to ``log``."""

    def __init__(self, log: Callable[[str], None] = print, config: VisualisationConfig | None = None) -> None:
        self.log, self.config = log, config
        self._queue: queue.Queue = queue.Queue(maxsize=1)
        self._thread: threading.Thread | None = None
        self._submit_lock = threading.Lock()
        self.written: list[Path] = []

    def submit(self, directory: str | Path, name: str, depth_m: np.ndarray, K: np.ndarray, T_WC: np.ndarray,
               T_WS: np.ndarray, result, mask: np.ndarray | None = None,  # noqa: ANN001
               segment: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        """Queue ``directory/name.png``; with no mask, ``segment(depth_m)`` gives it in the writer's thread."""
        with self._submit_lock:  # concurrent callers (the node's request threads) replace, never overfill
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="plan_png", daemon=True)
                self._thread.start()
            try:
                self._queue.get_nowait()  # the one still waiting: replaced by this newer plan
                self._queue.task_done()
            except queue.Empty:
                pass
            self._queue.put_nowait((Path(directory) / f"{name}.png", depth_m, K, T_WC, T_WS, result, mask, segment))

    def join(self) -> None:
        """Wait until every submitted plan is written (tests, the CLI)."""
        self._queue.join()

    def _run(self) -> None:
        while True:
            path, depth_m, K, T_WC, T_WS, result, mask, segment = self._queue.get()
            try:
                if mask is None and segment is not None:
                    mask = segment(depth_m)
                self.written.append(plot_plan(path, depth_m, K, T_WC, T_WS, result, mask, self.config))
            except Exception as err:  # noqa: BLE001 - a debug picture must never stop its caller
                self.log(f"plan picture {path} not written: {err}")
            finally:
                self._queue.task_done()


def _load_scene(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as data:
        scene = {k: data[k] for k in data.files}
    if "depth_m" not in scene:
        if "depth_mm" not in scene:
            raise ValueError(f"{path}: needs depth_m (metres) or depth_mm (millimetres); has {sorted(scene)}")
        scene["depth_m"] = scene["depth_mm"].astype(np.float32) / 1000.0
    missing = sorted({"K", "T_WC", "T_WS"} - set(scene))
    if missing:
        raise ValueError(f"{path}: missing {missing}")
    return scene


def main(argv: list[str] | None = None) -> int:
    """Plan on a saved frame and write its PNG and/or rerun recording (module docstring)."""
    from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels, PlanConfig, plan

    parser = argparse.ArgumentParser(prog="python -m bayesgrasp_core.visualisation", description=__doc__.splitlines()[0])
    parser.add_argument("--scene", type=Path, required=True, help=".npz frame (depth_mm or depth_m, K, T_WC, T_WS)")
    parser.add_argument("--png", type=Path, help="write the PNG here")
    parser.add_argument("--rrd", type=Path, help="write the rerun recording here (needs rerun-sdk)")
    parser.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS_DIR)
    parser.add_argument("--file-mask", action="store_true", help="plan on the file's mask instead of the segmenter's")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.png is None and args.rrd is None:
        parser.error("nothing to write: give --png and/or --rrd")
    try:
        scene = _load_scene(args.scene)
    except (OSError, ValueError) as err:
        parser.error(f"cannot read the scene: {err}")
    models = GraspModels.load(args.weights)
    depth, K, T_WC, T_WS = scene["depth_m"], scene["K"], scene["T_WC"], scene["T_WS"]
    mask = scene["mask"].astype(bool) if args.file_mask and "mask" in scene else models.segmenter.mask(depth)
    result = plan(depth, K, T_WC, T_WS, models, PlanConfig(seed=args.seed), mask=mask)
    if args.png is not None:
        print(f"PNG: {plot_plan(args.png, depth, K, T_WC, T_WS, result, mask)}")
    if args.rrd is not None:
        print(f"rerun recording: {record_plan(args.rrd, depth, K, T_WC, T_WS, result, mask)} (open: rerun {args.rrd})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
