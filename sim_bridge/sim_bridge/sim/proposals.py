r"""Where the data engine tries its grasps: a mix of proposal distributions q(h | scene), every trial tagged.

Neural ratio estimation learns r(h, P) = p(S | h, P) / p(S | P) from pairs (h, S) where h is drawn from *some*
proposal; which one changes only the per-scene constant p(S | P), not the ratio's dependence on h, so the proposal is
ours to choose for information (more positives, harder negatives). The mix (fractions in :class:`ProposalMix`, saved
in the data set's manifest; per-scene counts by largest remainder, so every scene has the same split):

* ``near_surface``: x = a point on the objects' surfaces + N(0, sigma^2 I), yaw ~ U(0, 2 pi) (the original proposal);
* ``informed``: a visible segment (the simulator's per-pixel object ids on a privileged noiseless top-down view,
  ``informed_view = "top"``, or on the observed frame, ``"observed"``) chosen uniformly;
  the centroid of its top band (points within ``top_band_m`` of its top, the 98th height percentile);
  the segment's extent along each of ``jaw_angles`` closing directions within the fingers' band through that
  centroid; a direction drawn uniformly among those whose extent fits the open jaw (< ``max_jaw_width_m``; else the
  narrowest), the centre moved to the extent's midpoint, + N(0, ``xy_sigma_m``^2) in x, y and
  N(0, ``yaw_sigma_rad``^2) in yaw, + pi with probability 1/2 (a symmetric jaw); z = top - u * finger depth with
  u ~ U(``depth_fraction``), never below ``informed_min_height_m`` above the table;
* ``posterior``: draws from a given model's grasp posterior on the rendered frame (the gHMC samples and the MAP of
  :func:`bayesgrasp_core.posterior.plan`), for the sequential rounds of training; needs ``posterior_weights``.
  ``posterior_pick = "random"`` draws among them uniformly; ``"top"`` takes the MAP and the distinct samples of
  highest log posterior (the paper's ranking, lambda = 0): the grasps that model would execute first, where its
  mistakes cost most;
* ``uniform``: x uniform in the workspace above the table, yaw ~ U(0, 2 pi).

A proposal that cannot draw in a scene (no visible segment; no posterior) falls back to ``near_surface`` (or
``uniform`` without objects), and the trial is tagged with the proposal that actually drew it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from sim_bridge.sim.geometry import CameraIntrinsics, back_project, camera_pose_on_sphere, invert_transform, transform_points
from sim_bridge.sim.world import DepthFrame, SimWorld

__all__ = ["PROPOSALS", "POSTERIOR_PICKS", "ProposalMix", "allocate", "draw_grasps", "posterior_models"]

PROPOSALS = ("near_surface", "informed", "posterior", "uniform")
"""Proposal names; a trial's ``grasp_proposal`` is an index into this tuple."""
POSTERIOR_PICKS = ("random", "top")
"""How the ``posterior`` proposal picks its grasps among the model's candidates (``ProposalMix.posterior_pick``)."""


@dataclass
class ProposalMix:
    """Fractions of each proposal (normalised) and their settings."""

    near_surface: float = 0.25
    informed: float = 0.65
    posterior: float = 0.0
    uniform: float = 0.1
    near_surface_sigma_m: float = 0.015
    xy_sigma_m: float = 0.006
    yaw_sigma_rad: float = 0.2
    jaw_angles: int = 18
    """Closing directions tried per segment (over pi)."""
    max_jaw_width_m: float = 0.068
    """A closing direction fits when the segment's extent along it is below this (the open fingers leave 7.2 cm)."""
    finger_half_width_m: float = 0.0145
    """Half the fingers' width across the closing direction (the Franka finger meshes, fully open) ..."""
    finger_inner_m: float = 0.036
    """... their inner faces' distance from the TCP along the closing direction ..."""
    finger_outer_m: float = 0.0705
    """... their outer faces' ..."""
    fingertip_below_tcp_m: float = 0.0112
    """... and how far the fingertips reach below the TCP (tests/test_data_engine.py checks these against the meshes)."""
    palm_above_tcp_m: float = 0.036
    """The palm's underside above the TCP ..."""
    palm_half_length_m: float = 0.105
    """... its half length along the closing direction ..."""
    palm_half_width_m: float = 0.035
    """... and its half width across it."""
    max_scene_points: int = 3000
    """Points of the view kept for the finger clearance test."""
    depth_fraction: tuple[float, float] = (0.1, 0.65)
    """u's range: the TCP goes u finger depths below the segment's top."""
    finger_depth_m: float = 0.05
    top_band_m: float = 0.03
    top_percentile: float = 98.0
    min_height_above_table_m: float = 0.005
    """Lowest TCP of any proposal (clip)."""
    informed_min_height_m: float = 0.015
    """Lowest TCP of the informed proposal: the fingertips reach ~1.1 cm below the TCP."""
    min_segment_pixels: int = 30
    top_view_height_m: float = 0.6
    """Distance of the informed proposal's privileged top view above the workspace centre."""
    informed_view: str = "top"
    """"top": segments from a noiseless top-down view; "observed": from the observed (noisy side) frame."""
    posterior_weights: str | None = None
    """Weights directory of the model whose posterior the ``posterior`` proposal draws from."""
    posterior_pick: str = "random"
    """"random": the posterior proposal's grasps drawn among the MAP and the samples; "top": the highest ranked."""

    def __post_init__(self) -> None:
        fractions = self.fractions()
        if any(f < 0 for f in fractions) or sum(fractions) <= 0:
            raise ValueError(f"proposal fractions must be >= 0 with a positive sum, got {fractions}")
        if self.posterior > 0 and not self.posterior_weights:
            raise ValueError("the posterior proposal needs posterior_weights (a weights directory)")
        if self.posterior_pick not in POSTERIOR_PICKS:
            raise ValueError(f"posterior_pick must be one of {POSTERIOR_PICKS}, got {self.posterior_pick!r}")

    def fractions(self) -> tuple[float, ...]:
        """The raw fractions in PROPOSALS order."""
        return (self.near_surface, self.informed, self.posterior, self.uniform)


def allocate(mix: ProposalMix, count: int) -> np.ndarray:
    """Trials per proposal (len(PROPOSALS),) summing to count: the fractions by largest remainder."""
    f = np.asarray(mix.fractions(), dtype=float)
    exact = count * f / f.sum()
    n = np.floor(exact).astype(int)
    n[np.argsort(-(exact - n), kind="stable")[: count - n.sum()]] += 1
    return n


def _uniform(world: SimWorld, rng: np.random.Generator, n: int) -> np.ndarray:
    ws = world.workspace
    lo = np.array([0.0, 0.0, ws.table_height_S_m])
    return np.concatenate([rng.uniform(lo, ws.upper_S, size=(n, 3)), rng.uniform(0.0, 2 * math.pi, (n, 1))], axis=1)


def _near_surface(world: SimWorld, rng: np.random.Generator, n: int, mix: ProposalMix) -> np.ndarray:
    x = world.sample_surface_S(n) + rng.normal(0.0, mix.near_surface_sigma_m, size=(n, 3))
    return np.concatenate([x, rng.uniform(0.0, 2 * math.pi, (n, 1))], axis=1)


def _segments_S(world: SimWorld, frame: DepthFrame, mix: ProposalMix) -> list[np.ndarray]:
    """The observed points (N_k, 3) in S of every visible object with enough pixels."""
    T_SC = invert_transform(world.workspace.T_WS) @ frame.T_WC
    segments = []
    for body in sorted(world.objects):
        pixels = (frame.body_ids == body) & (frame.depth_m > 0)
        if pixels.sum() >= mix.min_segment_pixels:
            segments.append(transform_points(T_SC, back_project(frame.depth_m, frame.K, pixels)))
    return segments


def _jaw_widths(xy: np.ndarray, centre: np.ndarray, angles: np.ndarray, finger_half_width_m: float) -> tuple[np.ndarray, np.ndarray]:
    """For closing directions d = (cos a, sin a) (A,): the segment's extent along d within the fingers' band
    (|offset across d| < finger_half_width) through centre, (A,), and the extent's midpoint offset along d, (A,)."""
    rel = xy - centre
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (A, 2)
    along, across = rel @ d.T, rel @ np.stack([-d[:, 1], d[:, 0]], axis=1).T  # (N, A)
    band = np.abs(across) < finger_half_width_m
    hi = np.where(band, along, -np.inf).max(axis=0)
    lo = np.where(band, along, np.inf).min(axis=0)
    empty = ~band.any(axis=0)
    width = np.where(empty, np.inf, hi - lo)
    return width, np.where(empty, 0.0, 0.5 * (hi + lo))


def _blocking_heights(scene_S: np.ndarray, centres_xy: np.ndarray, angles: np.ndarray,
                      mix: ProposalMix) -> tuple[np.ndarray, np.ndarray]:
    """For closing directions (A,) at their own centres (A, 2): the highest scene point (of (N, 3)) in the open
    fingers' footprints (|along| in [``finger_inner_m``, ``finger_outer_m``], |across| < ``finger_half_width_m``)
    and in the palm's footprint, (A,) each (-inf where none). A finger comes down free iff its tip stays above
    the first; the palm iff its underside stays above the second."""
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (A, 2)
    rel = scene_S[None, :, :2] - centres_xy[:, None, :]  # (A, N, 2)
    along = np.abs(np.einsum("anj,aj->an", rel, d))
    across = np.abs(np.einsum("anj,aj->an", rel, np.stack([-d[:, 1], d[:, 0]], axis=1)))
    z = scene_S[None, :, 2]
    finger = (along >= mix.finger_inner_m) & (along <= mix.finger_outer_m) & (across < mix.finger_half_width_m)
    palm = (along <= mix.palm_half_length_m) & (across < mix.palm_half_width_m)
    return np.where(finger, z, -np.inf).max(axis=1), np.where(palm, z, -np.inf).max(axis=1)


def _informed(world: SimWorld, frame: DepthFrame, rng: np.random.Generator, n: int, mix: ProposalMix) -> np.ndarray | None:
    segments = _segments_S(world, frame, mix)
    if not segments:
        return None
    scene = np.concatenate(segments)
    scene = scene[rng.permutation(len(scene))[: mix.max_scene_points]]
    table_z = world.workspace.table_height_S_m
    angles = np.linspace(0.0, math.pi, mix.jaw_angles, endpoint=False)
    out = np.zeros((n, 4))
    picks = rng.integers(0, len(segments), n)
    for k, seg in enumerate(segments):
        rows = np.flatnonzero(picks == k)
        if not len(rows):
            continue
        top = float(np.percentile(seg[:, 2], mix.top_percentile))
        band = seg[seg[:, 2] >= top - mix.top_band_m]
        centre = band[:, :2].mean(axis=0)
        width, offset = _jaw_widths(seg[:, :2], centre, angles, mix.finger_half_width_m)
        depth = rng.uniform(*mix.depth_fraction, len(rows)) * mix.finger_depth_m
        z = np.maximum(top - depth, table_z + mix.informed_min_height_m)
        centres = centre[None, :] + offset[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (A, 2)
        finger_top, palm_top = _blocking_heights(scene, centres, angles, mix)
        tip = z - mix.fingertip_below_tcp_m  # (R,)
        clear = (finger_top[None, :] < tip[:, None]) & (palm_top[None, :] < (z + mix.palm_above_tcp_m)[:, None])
        fits = width < mix.max_jaw_width_m
        # free and fitting directions first, then fitting ones, then the narrowest
        score = np.where(clear & fits[None, :], 0.0, np.where(fits, 1.0, 2.0 + width)[None, :])
        pick = np.array([rng.choice(np.flatnonzero(r == r.min())) for r in score])
        phi = angles[pick] + rng.normal(0.0, mix.yaw_sigma_rad, len(rows))
        xy = centres[pick] + rng.normal(0.0, mix.xy_sigma_m, (len(rows), 2))
        # the fingers close along Rz(yaw) Rx(pi) e_y = (sin yaw, -cos yaw, 0) = (cos phi, sin phi): yaw = phi + pi/2
        yaw = phi + 0.5 * math.pi + math.pi * (rng.random(len(rows)) < 0.5)
        out[rows] = np.column_stack([xy, z, np.mod(yaw, 2 * math.pi)])
    return out


@lru_cache(maxsize=2)
def posterior_models(weights_dir: str):  # noqa: ANN202  (GraspModels; imported lazily: torch is heavy)
    """The models of a weights directory, loaded once per process (torch on 1 thread: the data engine's workers
    share the cores)."""
    import torch

    from bayesgrasp_core.posterior import GraspModels

    torch.set_num_threads(1)
    return GraspModels.load(weights_dir)


def _posterior(world: SimWorld, frame: DepthFrame, rng: np.random.Generator, n: int, mix: ProposalMix) -> np.ndarray | None:
    from bayesgrasp_core.perception import PerceptionError
    from bayesgrasp_core.posterior import PlanConfig, plan

    models = posterior_models(str(mix.posterior_weights))
    cfg = PlanConfig(seed=int(rng.integers(0, 2**31 - 1)))
    if mix.posterior_pick == "top":
        cfg.approach_weight = 0.0  # the paper's ranking: by log posterior
    try:
        result = plan(frame.depth_m, frame.K, frame.T_WC, world.workspace.T_WS, models, cfg)
    except PerceptionError:
        return None
    h = result.candidates()
    if mix.posterior_pick == "top":
        from bayesgrasp_core.candidates import ranked_rows

        top = np.array([row.h for row in ranked_rows(result, n)[1]])
        rows = np.vstack([top, h[rng.integers(0, len(h), n - len(top))]]) if len(top) < n else top[:n]
    else:
        rows = h[rng.integers(0, len(h), n)] if n > len(h) else h[rng.permutation(len(h))[:n]]
    return np.column_stack([rows[:, :3], np.mod(np.arctan2(rows[:, 4], rows[:, 3]), 2 * math.pi)])


def top_view(world: SimWorld, intrinsics: CameraIntrinsics, mix: ProposalMix) -> DepthFrame:
    """A noiseless frame straight down from ``top_view_height_m`` above the workspace centre (privileged: the
    informed proposal sees every object's top whole, which one side view does not)."""
    ws = world.workspace
    return world.render_depth(intrinsics, camera_pose_on_sphere(ws, mix.top_view_height_m, 0.0, 0.0), None)


def draw_grasps(world: SimWorld, frame: DepthFrame | None, count: int, mix: ProposalMix, rng: np.random.Generator,
                intrinsics: CameraIntrinsics | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``count`` grasps from the mix in the current scene: (x, y, z, yaw) rows (count, 4) in S (metres, radians,
    x clipped into the workspace above the table) and the proposal index of each (count,) uint8. ``frame`` is the
    observation (the posterior proposal plans on it, and the informed one with ``informed_view = "observed"``; None
    when neither is in the mix); ``intrinsics`` those of the informed proposal's top view
    (default: the protocol's camera)."""
    ws = world.workspace
    counts = allocate(mix, count)
    if frame is None and (mix.posterior > 0 or (mix.informed > 0 and mix.informed_view == "observed")):
        raise ValueError("the posterior proposal and the informed one on the observed view need the frame")
    rows, tags = [], []
    for name, n in zip(PROPOSALS, counts):
        if n == 0:
            continue
        drawn = None
        if not world.objects:
            name, drawn = "uniform", _uniform(world, rng, n)
        elif name == "informed":
            view = top_view(world, intrinsics or CameraIntrinsics(), mix) if mix.informed_view == "top" else frame
            drawn = _informed(world, view, rng, n, mix)
        elif name == "posterior":
            drawn = _posterior(world, frame, rng, n, mix)
        elif name == "uniform":
            drawn = _uniform(world, rng, n)
        if drawn is None or name == "near_surface":
            name, drawn = "near_surface", _near_surface(world, rng, n, mix)
        rows.append(drawn)
        tags.append(np.full(n, PROPOSALS.index(name), np.uint8))
    h = np.concatenate(rows)
    lo = np.array([0.0, 0.0, ws.table_height_S_m + mix.min_height_above_table_m])
    h[:, :3] = np.clip(h[:, :3], lo, ws.upper_S)
    return h, np.concatenate(tags)
