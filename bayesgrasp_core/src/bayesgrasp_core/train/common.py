"""Shared pieces of the training commands: reading data shards, resumable checkpoints, metrics.

Shards are the ``.npz`` files written by ``sim_bridge.sim.datagen`` (schema versions 1 and 2; the keys are
documented there). The core reads them as plain arrays and imports nothing from the simulator.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from bayesgrasp_core.frames import camera_centre_S

__all__ = ["load_scenes", "proposal_indices", "scene_viewpoints_S", "VIEW_KEYS", "SOURCE_KEY", "RAY_ORIGINS_KEY",
           "RAY_FILL", "one_camera_ray_origins_S", "MM", "scene_probabilities",
           "Checkpoint", "run_steps", "binary_auc", "save_json", "save_measurement", "add_data_arguments"]

SCHEMA_VERSIONS = (1, 2)
"""Data-set schemas this code reads (sim_bridge.sim.datagen; 2 adds the proposal and label-path tags)."""


MM = 1e-3
"""Metres per millimetre: the shards' ``depth_mm`` times this is depth in metres."""

SOURCE_KEY = "source_index"
"""Key :func:`load_scenes` adds: the index (into the given directories) of the directory each scene came from."""


Fill = Mapping[str, Callable[[dict[str, np.ndarray]], np.ndarray]]


def load_scenes(directory: Path | str | Sequence[Path | str], keys: list[str],
                max_scenes: int | None = None, fill: Fill | None = None) -> dict[str, np.ndarray]:
    """Concatenate the given keys of every shard in directory (or in each of several directories, in order: a data
    set and its sequential rounds) along the scene axis; the first max_scenes scenes only when given.

    fill: keys some shards may lack, each with the function that makes it from a shard's ``keys`` arrays where it is
    missing (:data:`RAY_FILL`: a one-camera shard's rays, beside shards that pool several cameras). The result also
    holds ``SOURCE_KEY``: (S,) int64, the directory index of each scene."""
    fill = fill or {}
    directories = [directory] if isinstance(directory, (str, Path)) else list(directory)
    paths = [(i, p) for i, d in enumerate(directories) for p in sorted(Path(d).glob("shard_*.npz"))]
    if not paths:
        raise FileNotFoundError(f"no shard_*.npz in {', '.join(map(str, directories))}: generate data first "
                                "(python -m sim_bridge.sim.datagen)")
    out: dict[str, list[np.ndarray]] = {k: [] for k in [*keys, *fill, SOURCE_KEY]}
    count = 0
    for source, path in paths:
        with np.load(path) as data:
            if int(data["schema_version"]) not in SCHEMA_VERSIONS:
                raise ValueError(f"{path}: schema {int(data['schema_version'])}, this code reads {SCHEMA_VERSIONS}")
            loaded = {k: data[k] for k in keys}
            for k, make in fill.items():
                loaded[k] = data[k] if k in data.files else make(loaded)
            for k, value in loaded.items():
                out[k].append(value)
            out[SOURCE_KEY].append(np.full(len(data[keys[0]]), source, dtype=np.int64))
            count += len(data[keys[0]])
        if max_scenes is not None and count >= max_scenes:
            break
    arrays = {k: np.concatenate(v) for k, v in out.items()}
    if max_scenes is not None:
        arrays = {k: v[:max_scenes] for k, v in arrays.items()}
    return arrays


def proposal_indices(directories: Sequence[Path | str], names: Sequence[str]) -> np.ndarray:
    """(D, len(names)) int64: each data directory's index of each named proposal (``grasp_proposal`` values; the
    manifest of every directory names its own). Raises ValueError naming the directory and its proposals when one
    lacks a name, FileNotFoundError when one has no manifest."""
    out = np.zeros((len(directories), len(names)), dtype=np.int64)
    for i, directory in enumerate(directories):
        proposals = json.loads((Path(directory) / "manifest.json").read_text())["proposals"]
        unknown = sorted(set(names) - set(proposals))
        if unknown:
            raise ValueError(f"{directory}: no proposal {unknown}; its proposals are {proposals}")
        out[i] = [proposals.index(n) for n in names]
    return out


VIEW_KEYS = ["T_WC", "T_WS"]
"""The shard keys :func:`scene_viewpoints_S` reads (every schema records them)."""


def scene_viewpoints_S(T_WC: np.ndarray, T_WS: np.ndarray) -> np.ndarray:
    """Each scene's camera optical centre in S, (S, 3) float32 metres, from its poses T_WC, T_WS (S, 4, 4) in W."""
    return camera_centre_S(T_WC, T_WS).astype(np.float32)


RAY_ORIGINS_KEY = "ray_origins_S"
"""(S, N, 3) float32: each point's own camera centre in S, in clouds pooled from several cameras
(``train.recloud --views all``)."""


def one_camera_ray_origins_S(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """(S, N, 3) float32: every point's ray origin in a one-camera shard, its scene's camera centre (needs
    ``points_S`` and :data:`VIEW_KEYS`)."""
    centre = scene_viewpoints_S(arrays["T_WC"], arrays["T_WS"])[:, None, :]
    return np.ascontiguousarray(np.broadcast_to(centre, arrays["points_S"].shape), dtype=np.float32)


RAY_FILL: Fill = {RAY_ORIGINS_KEY: one_camera_ray_origins_S}
"""load_scenes' fill for the rays: pooled shards keep theirs, one-camera shards get their camera's."""


def scene_probabilities(source_index: np.ndarray, shares: Sequence[float] | None) -> np.ndarray | None:
    """Per-scene sampling probabilities (S,) that give directory i the share shares[i] of the drawn scenes (uniform
    within a directory); None (draw scenes uniformly, so a directory's share is its scene count) without shares.

    Raises ValueError for a share per directory missing, a negative share, or all shares zero."""
    if shares is None:
        return None
    shares_arr = np.asarray(shares, dtype=np.float64)
    counts = np.bincount(source_index, minlength=len(shares_arr))
    if len(counts) != len(shares_arr):
        raise ValueError(f"{len(shares_arr)} shares for {len(counts)} training directories")
    if np.any(shares_arr < 0) or not np.any(shares_arr[counts > 0] > 0):
        raise ValueError(f"shares must be >= 0 with one > 0 on a non-empty directory, got {list(shares_arr)}")
    per_scene = np.where(counts > 0, shares_arr / np.maximum(counts, 1), 0.0)[source_index]
    return per_scene / per_scene.sum()


def save_measurement(path: Path, fields: dict, render: Callable[[dict], list[str]]) -> dict:
    """Write a measurement's JSON (today's date and this machine, then fields) and print its table (render's
    markdown lines); returns what was written."""
    import datetime

    from bayesgrasp_core.benchmarks.machine import machine_description

    result = {"date": datetime.date.today().isoformat(), "machine": machine_description(), **fields}
    path.parent.mkdir(parents=True, exist_ok=True)
    save_json(path, result)
    print("\n".join(render(result)))
    return result


def save_json(path: Path, payload: Any) -> None:
    """Write JSON (dataclasses converted)."""
    def convert(o: Any) -> Any:
        if is_dataclass(o):
            return asdict(o)
        if isinstance(o, (np.floating, np.integer)):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        return str(o)

    path.write_text(json.dumps(payload, indent=2, default=convert))


def _same_config(saved: dict, now: dict, config: Any) -> bool:
    """Whether a checkpoint's saved config is the config `now` (both as JSON): fields added to the config class
    since the checkpoint was written count as the same where `now` holds their default."""
    if saved == now:
        return True
    added = [k for k in now if k not in saved]
    if not added or any(k not in now or saved[k] != now[k] for k in saved):
        return False
    try:
        default = json.loads(json.dumps(asdict(type(config)()), default=str))
    except TypeError:  # a config class without defaults for every field
        return False
    return all(now[k] == default.get(k) for k in added)


class Checkpoint:
    """model + optimiser + step in one file, written atomically every ``every`` steps; resumed on start.

    Loaded with ``weights_only=True`` (no pickle of arbitrary objects). The config is saved beside it and a
    resume with another config is refused.
    """

    def __init__(self, path: Path, config: Any) -> None:
        self.path = path
        self.config_path = path.with_suffix(".config.json")
        path.parent.mkdir(parents=True, exist_ok=True)
        config_json = json.loads(json.dumps(asdict(config), default=str))
        if self.config_path.exists():
            saved = json.loads(self.config_path.read_text())
            if not _same_config(saved, config_json, config):
                raise ValueError(f"{path} belongs to another config ({self.config_path}); remove it or use another "
                                 "--out")
        self.config_path.write_text(json.dumps(config_json, indent=2))

    def load(self, model: torch.nn.Module, optimizer: torch.optim.Optimizer) -> tuple[int, float]:
        """Restore and return (step, wall seconds so far); (0, 0) without a checkpoint."""
        if not self.path.exists():
            return 0, 0.0
        state = torch.load(self.path, weights_only=True)
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        return int(state["step"]), float(state["wall_s"])

    def save(self, model: torch.nn.Module, optimizer: torch.optim.Optimizer, step: int, wall_s: float) -> None:
        tmp = self.path.with_suffix(".tmp")
        torch.save({"model": model.state_dict(), "optimizer": optimizer.state_dict(), "step": step, "wall_s": wall_s}, tmp)
        tmp.replace(self.path)


def run_steps(name: str, model: torch.nn.Module, optimizer: torch.optim.Optimizer, checkpoint: Checkpoint,
              steps: int, every: int, loss_fn: Callable[[np.random.Generator], torch.Tensor], seed: int,
              show_progress: bool = True) -> tuple[int, float]:
    """The shared training loop: resume from the checkpoint, take optimiser steps on loss_fn(rng) until `steps`,
    checkpoint every `every` steps and at the end; returns (steps done, training wall seconds).

    The batch generator is seeded with seed + step, so a resumed run draws fresh batches deterministically.
    """
    from tqdm.auto import tqdm

    step, wall = checkpoint.load(model, optimizer)
    rng = np.random.default_rng(seed + step)
    model.train()
    with tqdm(total=steps, initial=step, desc=name, disable=not show_progress) as bar:
        while step < steps:
            t0 = time.perf_counter()
            loss = loss_fn(rng)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            step += 1
            wall += time.perf_counter() - t0
            bar.update(1)
            bar.set_postfix(loss=f"{loss.item():.4f}")
            if step % every == 0 or step == steps:
                checkpoint.save(model, optimizer, step, wall)
    model.eval()
    return step, wall


def binary_auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """Area under the ROC curve (Mann-Whitney, ties counted half)."""
    labels = labels.astype(bool)
    pos, neg = scores[labels], scores[~labels]
    if len(pos) == 0 or len(neg) == 0:
        return float("nan")
    order = np.argsort(np.concatenate([pos, neg]), kind="mergesort")
    ranks = np.empty(len(order))
    sorted_scores = np.concatenate([pos, neg])[order]
    # average ranks for ties
    i = 0
    while i < len(sorted_scores):
        j = i
        while j + 1 < len(sorted_scores) and sorted_scores[j + 1] == sorted_scores[i]:
            j += 1
        ranks[order[i:j + 1]] = 0.5 * (i + j) + 1.0
        i = j + 1
    return float((ranks[: len(pos)].sum() - len(pos) * (len(pos) + 1) / 2) / (len(pos) * len(neg)))


def add_data_arguments(parser: argparse.ArgumentParser) -> None:
    """The data and output options every training command takes: --train, --test, --out."""
    parser.add_argument("--train", type=Path, nargs="+", default=[Path("data/train")],
                        help="training shards: one directory or several (a data set and its sequential rounds)")
    parser.add_argument("--test", type=Path, default=Path("data/test"), help="test shards")
    parser.add_argument("--out", type=Path, default=Path("runs/train"), help="checkpoints and metrics")
