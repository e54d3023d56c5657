"""Train the ratio ensemble by neural ratio estimation on the simulated grasp trials; report AUC and calibration.

``python -m bayesgrasp_core.train.ratio --train data/train --test data/test --out runs/train --members 6``

The occupancy network is frozen and its planes are computed once per scene and cached. Each step takes
``scenes_per_batch`` scenes with all their trials; the loss is :func:`~bayesgrasp_core.models.ratio.nre_loss_within_scene`
(joint pairs vs. outcomes rolled within the scene). Members differ only by their seed (initialisation and batches).

A sequential round can start from shipped weights instead of from scratch (``--init-from WEIGHTS_DIR``): the
occupancy network is that directory's (frozen, as always), member k starts from its ``ratio_{k mod M}`` and keeps its
configuration, and the steps fine-tune on the given data (usually the new round beside a replay of the old sets, with
``--train-shares``, and a lower ``--learning-rate``); ``--view-inputs`` there adds the viewing ray to the members'
inputs, ``--occupancy-inputs`` the occupancy network's probability at each gripper-grid point, ``--depth-inputs``
the depth frame's signed distance there (:mod:`bayesgrasp_core.models.depth_view`) (:func:`~bayesgrasp_core.train.member_inputs.widen_state`:
their weights start at zero, so the fine-tune starts from the members' exact function). ``--trial-proposals
posterior`` keeps only the trials of the named proposals (:func:`keep_trials`): a round's executed posterior
candidates alone, to learn to order one scene's candidates (``sim_bridge.sim.candidate_picks`` judges that ordering
offline). ``--pose-jitter`` feeds the trials at poses moved by noise, outcomes kept (:mod:`~.pose_jitter`).

Metrics on the test scenes, per member and for the ensemble (mean of log ratios):

* AUC of log r(S = 1 | h, P) for predicting the trial's success;
* calibration: since r_s = p(s | h, P) / p(s | P), the success log-odds are f_1 - f_0 + logit(p(S=1 | P)); with the
  training base rate for p(S = 1 | P) (Laplace-smoothed), the predicted probability against the observed frequency in 10 bins
  (reliability diagram, PNG) and the expected calibration error (ECE).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from bayesgrasp_core.models.convonet import ConvONet, Planes
from bayesgrasp_core.models.depth_view import DepthView, depth_view_of
from bayesgrasp_core.models.ratio import CROP_KINDS, RatioConfig, RatioNet, nre_loss_within_scene
from bayesgrasp_core.train.common import (add_data_arguments, Checkpoint, binary_auc, load_scenes, proposal_indices,
                                          run_steps, save_json, scene_probabilities, scene_viewpoints_S, SOURCE_KEY,
                                          MM, RAY_FILL, RAY_ORIGINS_KEY, VIEW_KEYS)
from bayesgrasp_core.train.consistency import ConsistencyConfig, consistency_penalty
from bayesgrasp_core.train.member_inputs import widen_state
from bayesgrasp_core.train.pose_jitter import jitter_poses, PoseJitter

if TYPE_CHECKING:
    from bayesgrasp_core.posterior import GraspModels

__all__ = ["RatioTrainConfig", "encode_scenes", "scene_depth_views", "widen_state", "keep_trials", "train_ratio_member",
           "member_logits", "success_probability", "evaluate_ratios", "main"]

DEPTH_KEYS = ["depth_mm", "K", "T_WC", "T_WS"]
"""The shard keys :func:`scene_depth_views` reads."""
"""Metres per unit of the shards' ``depth_mm``."""


@dataclass
class RatioTrainConfig:
    model: RatioConfig = field(default_factory=RatioConfig)
    steps: int = 3000
    scenes_per_batch: int = 8
    learning_rate: float = 1e-3
    weight_decay: float = 1e-4
    seed: int = 0
    checkpoint_every: int = 250
    directory_shares: tuple[float, ...] | None = None
    """share of the drawn scenes per training directory (--train order); None: uniform over all scenes"""
    init_from: str | None = None
    """weights directory whose members start the training (a fine-tune); None: a fresh initialisation"""
    consistency: ConsistencyConfig = field(default_factory=ConsistencyConfig)
    """the heads' consistency penalty (:mod:`bayesgrasp_core.train.consistency`); off by default"""
    jitter: PoseJitter = field(default_factory=PoseJitter)
    """noise on the training trials' poses, outcomes kept (:mod:`bayesgrasp_core.train.pose_jitter`); off by default"""


def encode_scenes(occupancy: ConvONet, points: np.ndarray, batch: int = 8, T_WC: np.ndarray | None = None,
                  T_WS: np.ndarray | None = None, ray_origins_S: np.ndarray | None = None) -> Planes:
    """Planes of every scene's cloud (S, N, 3) with the frozen encoder; with the scenes' camera and workspace poses
    (S, 4, 4) each, also their viewpoints (the camera's optical centre in S); with ray_origins_S (S, N, 3), each
    point's own camera centre (clouds pooled from several cameras, ``train.recloud --views all``)."""
    view = None
    if T_WC is not None and T_WS is not None:
        view = torch.from_numpy(scene_viewpoints_S(T_WC, T_WS))
    parts = []
    with torch.no_grad():
        for i in range(0, len(points), batch):
            rays = None if ray_origins_S is None else torch.from_numpy(ray_origins_S[i:i + batch])
            parts.append(occupancy.encode(torch.from_numpy(points[i:i + batch]),
                                          None if view is None else view[i:i + batch], rays))
    return Planes(*(torch.cat([p.as_tuple()[k] for p in parts]) for k in range(3)), view)


def scene_depth_views(scenes: dict[str, np.ndarray], stride: int, chunk: int = 256) -> DepthView:
    """Every scene's recorded frame (``DEPTH_KEYS``: depth_mm (S, H, W) millimetres, K, T_WC, T_WS) as the members
    read it, subsampled by stride (:func:`~bayesgrasp_core.models.depth_view.depth_view_of`), chunk scenes at a time."""
    parts = [depth_view_of(scenes["depth_mm"][i:i + chunk], scenes["K"][i:i + chunk], scenes["T_WC"][i:i + chunk],
                           scenes["T_WS"][i:i + chunk], stride, unit_m=MM)
             for i in range(0, len(scenes["depth_mm"]), chunk)]
    return DepthView(*(torch.cat([getattr(p, k) for p in parts]) for k in ("depth_m", "K", "T_CS")))


def keep_trials(scenes: dict[str, np.ndarray], directories: list[Path], proposals: list[str]) -> dict[str, np.ndarray]:
    """Only the trials drawn by the named proposals (each directory's manifest names its proposal indices), the
    same number in every scene (the fewest any scene has, in trial order), and only the scenes that have some (the
    posterior proposal falls back to another where the segmenter saw nothing); scenes keyed as
    :func:`load_scenes`'s output with ``grasp_proposal``. Raises ValueError for an unknown name or no trial left."""
    keep = np.zeros(scenes["grasp_proposal"].shape, dtype=bool)
    for i, indices in enumerate(proposal_indices(directories, proposals)):
        rows = scenes[SOURCE_KEY] == i
        keep[rows] = np.isin(scenes["grasp_proposal"][rows], indices)
    has = keep.any(axis=1)
    if not has.any():
        raise ValueError(f"no scene has a trial of {proposals}")
    out = {key: value[has] for key, value in scenes.items()}
    keep = keep[has]
    order = np.argsort(~keep, axis=1, kind="stable")[:, :int(keep.sum(axis=1).min())]  # kept trials first, in order
    for key in ("grasp_h", "grasp_success", "grasp_proposal"):
        out[key] = np.take_along_axis(out[key], order[..., None] if out[key].ndim == 3 else order, axis=1)
    return out


def _logits(member: RatioNet, occupancy: ConvONet, planes: Planes, h: torch.Tensor) -> torch.Tensor:
    with torch.no_grad():
        psi = occupancy.point_features(planes, h[..., :3])
    return member(planes, psi, h)


def _subset(planes: Planes, idx: np.ndarray) -> Planes:
    return planes.select(torch.from_numpy(idx))


def train_ratio_member(occupancy: ConvONet, planes: Planes, grasp_h: np.ndarray, success: np.ndarray, out: Path,
                       cfg: RatioTrainConfig, show_progress: bool = True,
                       source_index: np.ndarray | None = None,
                       init_state: dict[str, torch.Tensor] | None = None) -> tuple[RatioNet, dict]:
    """Train one member on scenes (S, ...) with trials grasp_h (S, M, 4) and success (S, M); source_index (S,) is
    each scene's training directory, needed with ``cfg.directory_shares``; init_state, a member's state dict to start
    from (a resumed checkpoint still wins)."""
    torch.manual_seed(cfg.seed)
    member = RatioNet(cfg.model)
    if init_state is not None:
        member.load_state_dict(widen_state(init_state, cfg.model))
    member.bind_occupancy(occupancy)
    opt = torch.optim.AdamW(member.parameters(), lr=cfg.learning_rate, weight_decay=cfg.weight_decay)
    if cfg.directory_shares is not None and source_index is None:
        raise ValueError("directory_shares needs the scenes' source_index")
    probability = scene_probabilities(source_index, cfg.directory_shares) if source_index is not None else None

    def loss_fn(rng: np.random.Generator) -> torch.Tensor:
        if probability is None:
            idx = rng.integers(0, len(grasp_h), cfg.scenes_per_batch)
        else:
            idx = rng.choice(len(grasp_h), cfg.scenes_per_batch, p=probability)
        h = torch.from_numpy(jitter_poses(grasp_h[idx], cfg.jitter, rng))
        s, sub = torch.from_numpy(success[idx]), _subset(planes, idx)
        logits = _logits(member, occupancy, sub, h)
        loss = nre_loss_within_scene(logits, s)
        if cfg.consistency.weight > 0.0:
            loss = loss + consistency_penalty(member, occupancy, sub, h, logits, s, cfg.consistency, rng)
        return loss

    step, wall = run_steps(f"ratio seed {cfg.seed}", member, opt, Checkpoint(out / f"ratio_seed{cfg.seed}.pt", cfg),
                           cfg.steps, cfg.checkpoint_every, loss_fn, cfg.seed * 7919, show_progress)
    return member, {"seed": cfg.seed, "steps": step, "train_wall_s": wall}


def _calibration(prob: np.ndarray, label: np.ndarray, bins: int = 10) -> tuple[float, list[dict]]:
    edges = np.linspace(0, 1, bins + 1)
    rows, ece = [], 0.0
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (prob >= lo) & ((prob < hi) | (hi == 1.0))
        if sel.any():
            rows.append({"bin": [float(lo), float(hi)], "count": int(sel.sum()), "mean_predicted": float(prob[sel].mean()),
                         "observed": float(label[sel].mean())})
            ece += sel.mean() * abs(prob[sel].mean() - label[sel].mean())
    return float(ece), rows


def member_logits(occupancy: ConvONet, members: list[RatioNet], planes: Planes, grasp_h: np.ndarray,
                  scenes_per_batch: int = 8) -> np.ndarray:
    """Every member's two logits (f_0, f_1) on the trials grasp_h (S, T, 5) of the scenes of planes: (K, S, T, 2)."""
    out = []
    with torch.no_grad():
        for m in members:
            out.append(torch.cat([_logits(m, occupancy, _subset(planes, np.arange(i, min(i + scenes_per_batch,
                                                                                      len(grasp_h)))),
                                          torch.from_numpy(grasp_h[i:i + scenes_per_batch]))
                                  for i in range(0, len(grasp_h), scenes_per_batch)]).numpy())
    return np.stack(out)


def success_probability(logit_difference: np.ndarray, base_rate: float) -> np.ndarray:
    """p(S = 1 | h, P) from f_1 - f_0 (any shape) and the base rate p(S = 1 | P) (the module docstring)."""
    return 1.0 / (1.0 + np.exp(-(logit_difference + math.log(base_rate / (1.0 - base_rate)))))


def evaluate_ratios(occupancy: ConvONet, members: list[RatioNet], planes: Planes, grasp_h: np.ndarray,
                    success: np.ndarray, base_rate: float, png: Path | None = None) -> dict:
    """AUC and calibration per member and for the ensemble on the given scenes."""
    f = member_logits(occupancy, members, planes, grasp_h)
    f1s = list(f[..., 1].reshape(len(members), -1))
    diffs = list((f[..., 1] - f[..., 0]).reshape(len(members), -1))
    labels = success.ravel().astype(bool)
    result: dict = {"members": [], "base_rate": base_rate, "test_trials": int(labels.size),
                    "test_successes": int(labels.sum())}
    curves = {}
    for k, (f1, diff) in enumerate(zip(f1s, diffs)):
        ece, rows = _calibration(success_probability(diff, base_rate), labels)
        result["members"].append({"member": k, "auc": binary_auc(f1, labels), "ece": ece})
        curves[f"member {k}"] = rows
    f1_ens, diff_ens = np.mean(f1s, axis=0), np.mean(diffs, axis=0)
    ece, rows = _calibration(success_probability(diff_ens, base_rate), labels)
    result["ensemble"] = {"auc": binary_auc(f1_ens, labels), "ece": ece, "reliability": rows}
    curves["ensemble"] = rows
    if png is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(4.5, 4.5))
        ax.plot([0, 1], [0, 1], color="0.6", ls="--", lw=1)
        for name, rws in curves.items():
            style = dict(color="black", lw=2, marker="o") if name == "ensemble" else dict(alpha=0.5, lw=1, marker=".")
            ax.plot([r["mean_predicted"] for r in rws], [r["observed"] for r in rws], label=name, **style)
        ax.set_xlabel("predicted success probability")
        ax.set_ylabel("observed success frequency")
        ax.set_title(f"ratio calibration on test trials\nensemble AUC {result['ensemble']['auc']:.3f}, ECE {ece:.3f}")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(png, dpi=110)
        plt.close(fig)
    return result


DEFAULT_OCCUPANCY_CHECKPOINT = Path("runs/train/occupancy.pt")
"""The occupancy checkpoint the members read when neither --occupancy nor --init-from names one."""

CAPACITY_OPTIONS = ("hidden_dim", "crop_size_m", "crop_cells", "crop_kind", "gripper_cells", "gripper_half_span_m",
                    "gripper_height_range_m")
"""The options that shape a member: a fine-tune (--init-from) takes them from the weights and refuses them here
(``--view-inputs`` and ``--occupancy-inputs`` add inputs to its members instead: :func:`widen_state`)."""


def _start(parser: argparse.ArgumentParser, args: argparse.Namespace) -> GraspModels | None:
    """The --init-from weights (GraspModels) or None; a parser error for weights that do not load or for capacity
    options given beside them."""
    if args.init_from is None:
        return None
    given = [f"--{name.replace('_', '-')}" for name in CAPACITY_OPTIONS
             if getattr(args, name) != parser.get_default(name)]
    if given:
        parser.error(f"--init-from takes the members' shape from {args.init_from}; drop {', '.join(given)}")
    from bayesgrasp_core.posterior import GraspModels, WeightsError

    try:
        return GraspModels.load(args.init_from)
    except WeightsError as err:
        parser.error(f"--init-from: {err}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_data_arguments(parser)
    parser.add_argument("--occupancy", type=Path, default=None,
                        help="the occupancy checkpoint the members read (default: runs/train/occupancy.pt, or the "
                             "--init-from weights' network)")
    parser.add_argument("--init-from", type=Path, default=None,
                        help="a weights directory to fine-tune: its occupancy network and members (and their "
                             "configuration: the capacity options are then refused)")
    parser.add_argument("--learning-rate", type=float, default=RatioTrainConfig.learning_rate)
    parser.add_argument("--members", type=int, default=6)
    parser.add_argument("--steps", type=int, default=RatioTrainConfig.steps)
    parser.add_argument("--max-scenes", type=int, default=None, help="train on the first N scenes only (scaling runs)")
    parser.add_argument("--hidden-dim", type=int, default=RatioConfig.hidden_dim, help="capacity of each member")
    parser.add_argument("--crop-size-m", type=float, default=RatioConfig.crop_size_m,
                        help="side of the rotated crop the ratio sees (metres)")
    parser.add_argument("--crop-cells", type=int, default=RatioConfig.crop_cells, help="samples per side of the crop")
    parser.add_argument("--crop-kind", choices=CROP_KINDS, default=RatioConfig.crop_kind,
                        help="xy: the rotated crop of the top plane; gripper: psi on a 3-D grid in the gripper's frame")
    parser.add_argument("--gripper-cells", type=int, nargs=3, default=RatioConfig.gripper_cells,
                        help="gripper grid points along the closing axis, across the fingers, in height")
    parser.add_argument("--gripper-half-span-m", type=float, nargs=2, default=RatioConfig.gripper_half_span_m,
                        help="half extent of the gripper grid along the closing axis and across the fingers (m)")
    parser.add_argument("--gripper-height-range-m", type=float, nargs=2, default=RatioConfig.gripper_height_range_m,
                        help="lowest and highest grid height above the TCP (m)")
    parser.add_argument("--occupancy-inputs", action="store_true",
                        help="also feed the occupancy network's probability at every gripper-grid point (gripper "
                             "only; with --init-from: added to the members, starting at zero weight)")
    parser.add_argument("--depth-inputs", action="store_true",
                        help="also feed the depth frame's signed distance at every gripper-grid point (gripper "
                             "only; with --init-from: added to the members, starting at zero weight)")
    parser.add_argument("--view-inputs", action="store_true",
                        help="also feed the viewing ray in the gripper's frame (with --init-from: added to the "
                             "members, starting at zero weight)")
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    parser.add_argument("--scenes-per-batch", type=int, default=RatioTrainConfig.scenes_per_batch)
    parser.add_argument("--train-shares", type=float, nargs="+", default=None,
                        help="share of the drawn scenes per --train directory, in its order (e.g. 1 1 2 to give a "
                             "round as many scenes as two other sets); default: uniform over all scenes")
    parser.add_argument("--trial-proposals", nargs="+", default=None,
                        help="train and test on the trials of these proposals only (e.g. posterior: the model's own "
                             "executed candidates, to learn to rank them)")
    parser.add_argument("--first-member", type=int, default=0, help="seed of the first member (members are seeds)")
    parser.add_argument("--consistency-weight", type=float, default=ConsistencyConfig.weight,
                        help="lambda on the two heads' consistency at the trials and at the member's own ascent "
                             "points (bayesgrasp_core.train.consistency; 0: the plain NRE loss)")
    parser.add_argument("--consistency-ascent-steps", type=int, default=ConsistencyConfig.ascent_steps)
    parser.add_argument("--consistency-ascent-points", type=int, default=ConsistencyConfig.ascent_points,
                        help="trials per scene the consistency's ascent moves")
    parser.add_argument("--consistency-both-heads", action="store_true",
                        help="the consistency's gradient reaches f_0 too (default: f_1 only, f_0 its teacher)")
    parser.add_argument("--pose-jitter", type=float, nargs=2, default=(0.0, 0.0), metavar=("METRES", "RADIANS"),
                        help="std of the noise on the training trials' position (each axis) and yaw, outcomes kept")
    args = parser.parse_args(argv)
    if args.train_shares is not None and len(args.train_shares) != len(args.train):
        parser.error(f"--train-shares: {len(args.train_shares)} shares for {len(args.train)} --train directories")
    start = _start(parser, args)
    try:
        consistency = ConsistencyConfig(weight=args.consistency_weight, ascent_steps=args.consistency_ascent_steps,
                                        ascent_points=args.consistency_ascent_points,
                                        teacher_f0=not args.consistency_both_heads)
        jitter = PoseJitter(*args.pose_jitter)
    except ValueError as err:
        parser.error(str(err))
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    from bayesgrasp_core.train.occupancy import load_occupancy_checkpoint

    occupancy = start.occupancy if start is not None and args.occupancy is None else \
        load_occupancy_checkpoint(args.occupancy or DEFAULT_OCCUPANCY_CHECKPOINT)
    view = args.view_inputs or (start is not None and start.ratio.members[0].config.view_inputs)
    depth = args.depth_inputs or (start is not None and start.ratio.members[0].config.depth_inputs)
    keys = ["points_S", "grasp_h", "grasp_success"] + (["grasp_proposal"] if args.trial_proposals else []) + \
        (VIEW_KEYS if view or occupancy.config.view_inputs else [])
    keys += [k for k in DEPTH_KEYS if depth and k not in keys]
    fill = RAY_FILL if occupancy.config.view_inputs else None  # clouds pooled from several cameras keep their rays
    train = load_scenes(args.train, keys, max_scenes=args.max_scenes, fill=fill)
    test = load_scenes(args.test, keys, fill=fill)
    if args.trial_proposals:
        try:
            train = keep_trials(train, args.train, args.trial_proposals)
            test = keep_trials(test, [args.test], args.trial_proposals)
        except ValueError as err:
            parser.error(f"--trial-proposals: {err}")
        print(f"--trial-proposals {' '.join(args.trial_proposals)}: {train['grasp_h'].shape[:2]} training and "
              f"{test['grasp_h'].shape[:2]} test (scenes, trials)")
    planes_train, planes_test = (encode_scenes(occupancy, d["points_S"], T_WC=d.get("T_WC"), T_WS=d.get("T_WS"),
                                               ray_origins_S=d.get(RAY_ORIGINS_KEY)) for d in (train, test))
    shares = tuple(args.train_shares) if args.train_shares is not None else None
    if shares is not None:
        scene_probabilities(train[SOURCE_KEY], shares)  # refuse a wrong count or sign before the first step
    members, runs = [], []
    grid_options = [option for option, on in (("--occupancy-inputs", args.occupancy_inputs),
                                              ("--depth-inputs", args.depth_inputs)) if on]
    if start is not None and grid_options and start.ratio.members[0].config.crop_kind != "gripper":
        parser.error(f"{' and '.join(grid_options)} needs gripper-grid members; {args.init_from}'s read the xy crop")
    model = replace(start.ratio.members[0].config, view_inputs=view, depth_inputs=depth,
                    occupancy_inputs=args.occupancy_inputs or start.ratio.members[0].config.occupancy_inputs) \
        if start is not None else RatioConfig(
        feature_dim=occupancy.config.feature_dim, hidden_dim=args.hidden_dim, crop_size_m=args.crop_size_m,
        crop_cells=args.crop_cells, crop_kind=args.crop_kind, gripper_cells=tuple(args.gripper_cells),
        gripper_half_span_m=tuple(args.gripper_half_span_m), gripper_height_range_m=tuple(args.gripper_height_range_m),
        occupancy_inputs=args.occupancy_inputs, view_inputs=args.view_inputs, depth_inputs=args.depth_inputs)
    if model.depth_inputs:  # the frames as the members read them; the full-size frames are let go
        planes_train = planes_train.with_depth(scene_depth_views(train, model.depth_stride))
        planes_test = planes_test.with_depth(scene_depth_views(test, model.depth_stride))
        for scenes in (train, test):
            scenes.pop("depth_mm")
    for k in range(args.first_member, args.first_member + args.members):
        init = None if start is None else start.ratio.members[k % len(start.ratio.members)].state_dict()
        m, info = train_ratio_member(occupancy, planes_train, train["grasp_h"], train["grasp_success"], args.out,
                                     RatioTrainConfig(model=model, steps=args.steps, seed=k,
                                                      scenes_per_batch=args.scenes_per_batch,
                                                      learning_rate=args.learning_rate, directory_shares=shares,
                                                      init_from=None if start is None else str(args.init_from),
                                                      consistency=consistency, jitter=jitter),
                                     source_index=train[SOURCE_KEY], init_state=init)
        members.append(m)
        runs.append(info)
    # p(S=1 | P) for the calibration, Laplace-smoothed so that a tiny data set without successes stays finite
    base = (float(train["grasp_success"].sum()) + 1.0) / (train["grasp_success"].size + 2.0)
    metrics = evaluate_ratios(occupancy, members, planes_test, test["grasp_h"], test["grasp_success"], base,
                              args.out / "ratio_reliability.png")
    metrics["training"] = runs
    metrics["train_trials"] = int(train["grasp_success"].size)
    metrics["train_scenes"] = int(len(train["grasp_success"]))
    save_json(args.out / "ratio_metrics.json", metrics)
    for row in metrics["members"]:
        print(f"ratio member {row['member']}: AUC {row['auc']:.3f}, ECE {row['ece']:.3f}")
    print(f"ratio ensemble ({len(members)}): AUC {metrics['ensemble']['auc']:.3f}, ECE {metrics['ensemble']['ece']:.3f} "
          f"on {metrics['test_trials']} test trials ({metrics['test_successes']} successes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
