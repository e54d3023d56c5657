r"""Widen trained weights' feature planes by a whole factor without changing what they compute (Net2WiderNet).

``python -m bayesgrasp_core.train.widen --from WEIGHTS --to WIDE --factor 2 [--part members]``

The occupancy network's planes carry C channels, and so does every layer of its plane U-Net (widths
C, 2C, 4C, ...); the ratio members read the C channels at each gripper-grid point and at the grasp. Capacity is
tried here by a warm start (Chen et al. 2016, "Net2Net"), not from scratch: training the network again on this CPU
costs more than all its fine-tunes so far. With k = ``factor``, channel i of every such layer becomes the k copies
:math:`i k, \dots, i k + k - 1` (its incoming weights, biases and GroupNorm parameters repeated), and a layer that
reads copies splits each old weight w over them,

.. math:: w'_{j} = w / k + e_j, \qquad \textstyle\sum_j e_j = 0, \quad e_j \sim \mathcal{N}(0, (\eta\,\sigma_w)^2),

so :math:`\sum_j w'_j a = w a` for the copies' identical activations a: the widened network computes exactly the
old function (to rounding), and the unequal splits give the copies different gradients, so training can tell them
apart (equal splits would keep them copies for ever). :math:`\sigma_w` is the standard deviation of the layer's old
weights, :math:`\eta` = ``noise``. GroupNorm keeps its number of groups (``unet._groups``: 8 for these widths) and so
maps each old group onto one new group of k times the channels, the copies of the old group's: its mean and variance
are the old group's.

``--part members`` widens the ratio members' hidden width H instead (crop embedding and head), by the same copies and
splits: the occupancy network is left as it is. Measured (session 18, docs/training.md "Wider planes"): under Adam the
copies barely separate (Adam scales each weight's step by its own gradient's size, and the copies' gradients differ
only by the splits' small noise), so a copy-widened network stays close to the narrow one for thousands of steps.
``--new-units`` (members only) adds fresh units instead: their incoming weights newly initialised, every weight
from a new unit into an old unit or the output zero, which computes the old function exactly and trains at once.

Shapes: a map is a LongTensor (new width,) giving each new index its old index; copies are contiguous.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import torch
from torch import Tensor

from bayesgrasp_core.models.convonet import ConvONet, ConvONetConfig
from bayesgrasp_core.models.ratio import RatioConfig, RatioEnsemble, RatioNet
from bayesgrasp_core.models.unet import _groups
from bayesgrasp_core.posterior import GraspModels

__all__ = ["copies", "widen_convonet", "widen_member", "widen_member_hidden", "add_member_units", "widen_models",
           "main"]

DEFAULT_NOISE = 0.05
"""eta: the splits' noise against the layer's weight spread (the function is exact for any value)."""
WIDEN_PARTS = ("planes", "members")
"""What --part widens: the planes' channels (and what reads them), or the members' hidden width."""


def copies(n: int, factor: int) -> Tensor:
    """The map of n channels widened k-fold: (n * k,) = 0, .., 0, 1, .., 1, ... (each old index k times)."""
    return torch.arange(n).repeat_interleave(factor)


def _rows(tensor: Tensor, out_map: Tensor) -> Tensor:
    return tensor[out_map].clone()


def _split_inputs(weight: Tensor, in_map: Tensor, noise: float, generator: torch.Generator) -> Tensor:
    """weight (O, I, ...) -> (O, len(in_map), ...): each new input j takes old input in_map[j]'s weight divided by
    its number of copies, plus noise that sums to zero over the copies (exactly the old sum on equal inputs)."""
    counts = torch.bincount(in_map, minlength=weight.shape[1]).to(weight.dtype)
    shape = (1, -1) + (1,) * (weight.dim() - 2)
    split = weight[:, in_map] / counts[in_map].reshape(shape)
    e = torch.randn(split.shape, generator=generator, dtype=weight.dtype) * noise * weight.std()
    e = e * (counts[in_map] > 1).to(weight.dtype).reshape(shape)  # an input kept once keeps its weight
    group_mean = torch.zeros_like(weight).index_add_(1, in_map, e) / counts.reshape(shape)
    return split + e - group_mean[:, in_map]


def _widen_unet(state: dict[str, Tensor], prefix: str, c: int, depth: int, k: int, noise: float,
                generator: torch.Generator) -> dict[str, Tensor]:
    """The plane U-Net ``UNet2d(c, c, base=c, depth)`` at ``prefix`` widened k-fold (inputs and outputs included)."""
    widths = [c * 2**i for i in range(depth)]
    if any(_groups(w) != _groups(k * w) for w in widths):
        raise ValueError(f"GroupNorm groups change between widths {widths} and their {k}-fold: not exact")
    out: dict[str, Tensor] = {}

    def block(name: str, in_map: Tensor, width: int) -> None:
        out_map = copies(width, k)
        for conv, norm, cin in (("0", "1", in_map), ("3", "4", out_map)):
            w = state[f"{name}.{conv}.weight"]
            out[f"{name}.{conv}.weight"] = _split_inputs(_rows(w, out_map), cin, noise, generator)
            for p in ("weight", "bias"):
                out[f"{name}.{norm}.{p}"] = _rows(state[f"{name}.{norm}.{p}"], out_map)

    cin = copies(c, k)
    for i, w in enumerate(widths):
        block(f"{prefix}.down.{i}", cin, w)
        cin = copies(w, k)
    for j, i in enumerate(reversed(range(depth - 1))):
        x_map = copies(widths[i + 1], k)
        block(f"{prefix}.up.{j}", torch.cat([x_map, widths[i + 1] + copies(widths[i], k)]), widths[i])
    head_out = copies(c, k)
    out[f"{prefix}.head.weight"] = _split_inputs(_rows(state[f"{prefix}.head.weight"], head_out),
                                                 copies(widths[0], k), noise, generator)
    out[f"{prefix}.head.bias"] = _rows(state[f"{prefix}.head.bias"], head_out)
    return out


def widen_convonet(net: ConvONet, factor: int, noise: float = DEFAULT_NOISE, seed: int = 0) -> ConvONet:
    """The occupancy network with ``factor`` times the plane channels (C and its U-Net), the same function."""
    cfg, k = net.config, int(factor)
    if k < 1:
        raise ValueError(f"factor must be a whole number >= 1, got {factor}")
    generator = torch.Generator().manual_seed(seed)
    state = {name: t.detach().clone() for name, t in net.state_dict().items()}
    c_map = copies(cfg.feature_dim, k)
    state["point_out.weight"] = _rows(state["point_out.weight"], c_map)
    state["point_out.bias"] = _rows(state["point_out.bias"], c_map)
    state.update(_widen_unet(state, "plane_unet", cfg.feature_dim, cfg.unet_depth, k, noise, generator))
    for b in range(cfg.decoder_blocks):
        state[f"dec_c.{b}.weight"] = _split_inputs(state[f"dec_c.{b}.weight"], c_map, noise, generator)
    wide = ConvONet(replace(cfg, feature_dim=k * cfg.feature_dim))
    wide.load_state_dict(state)
    return wide


def _crop_map(cfg: RatioConfig, k: int) -> Tensor:
    """The crop embedding's inputs widened: point-major (P, C [+ 1]) on the gripper grid, channel-major (C, K, K)
    for the xy crop; the occupancy channel (one per point) is kept once."""
    c = cfg.feature_dim
    if cfg.crop_kind == "gripper":
        per_point = c + int(cfg.occupancy_inputs)
        inner = torch.cat([copies(c, k), torch.arange(c, per_point)])
        points = cfg.crop_inputs() // per_point
        return (torch.arange(points)[:, None] * per_point + inner[None]).reshape(-1)
    cells = cfg.crop_cells * cfg.crop_cells
    return (copies(c, k)[:, None] * cells + torch.arange(cells)[None]).reshape(-1)


def widen_member(member: RatioNet, factor: int, noise: float = DEFAULT_NOISE, seed: int = 0) -> RatioNet:
    """A ratio member reading ``factor`` times the plane channels (copies, as :func:`widen_convonet` makes them):
    its crop embedding and the psi inputs of its head split over the copies; the same function on widened planes."""
    cfg, k = member.config, int(factor)
    generator = torch.Generator().manual_seed(seed)
    state = {name: t.detach().clone() for name, t in member.state_dict().items()}
    state["crop_net.1.weight"] = _split_inputs(state["crop_net.1.weight"], _crop_map(cfg, k), noise, generator)
    h, c = cfg.hidden_dim, cfg.feature_dim
    rest = cfg.point_inputs() - c  # the head's inputs: [embedding (H), psi (C), height, view ...]
    head_map = torch.cat([torch.arange(h), h + copies(c, k), h + c + torch.arange(rest)])
    state["head.0.weight"] = _split_inputs(state["head.0.weight"], head_map, noise, generator)
    wide = RatioNet(replace(cfg, feature_dim=k * c))
    wide.load_state_dict(state)
    return wide


def widen_member_hidden(member: RatioNet, factor: int, noise: float = DEFAULT_NOISE, seed: int = 0) -> RatioNet:
    """A ratio member with ``factor`` times the hidden width H of its crop embedding and head (every hidden unit
    copied, the layers after it splitting their weights over the copies; ReLU acts on each copy alike): the same
    function on the same planes."""
    cfg, k = member.config, int(factor)
    generator = torch.Generator().manual_seed(seed)
    state = {name: t.detach().clone() for name, t in member.state_dict().items()}
    h = copies(cfg.hidden_dim, k)
    point = torch.arange(cfg.point_inputs())
    layers = (("crop_net.1", None, h), ("crop_net.3", h, h),
              ("head.0", torch.cat([h, cfg.hidden_dim + point]), h), ("head.2", h, h), ("head.4", h, None))
    for name, in_map, out_map in layers:
        weight, bias = state[f"{name}.weight"], state[f"{name}.bias"]
        if out_map is not None:
            weight, bias = _rows(weight, out_map), _rows(bias, out_map)
        if in_map is not None:
            weight = _split_inputs(weight, in_map, noise, generator)
        state[f"{name}.weight"], state[f"{name}.bias"] = weight, bias
    wide = RatioNet(replace(cfg, hidden_dim=k * cfg.hidden_dim))
    wide.load_state_dict(state)
    return wide


def add_member_units(member: RatioNet, factor: int, seed: int = 0) -> RatioNet:
    """A ratio member with ``factor`` times the hidden width H by new units rather than copies: the new units take
    freshly initialised incoming weights (``nn.Linear``'s), and every weight from a new unit into an old unit or the
    output is zero, so the old units, hence the logits, are what they were; the zero weights have gradients at once
    (the new units are active), unlike copies, which Adam's per-weight step sizes keep nearly equal."""
    cfg, k = member.config, int(factor)
    with torch.random.fork_rng():  # the new units' initial weights from seed, torch's global stream untouched
        torch.manual_seed(seed)
        wide = RatioNet(replace(cfg, hidden_dim=k * cfg.hidden_dim))
    state, old = wide.state_dict(), member.state_dict()
    h = cfg.hidden_dim
    new_in = {"crop_net.1": slice(0, 0), "crop_net.3": slice(h, k * h), "head.0": slice(h, k * h),
              "head.2": slice(h, k * h), "head.4": slice(h, k * h)}
    for name, new_inputs in new_in.items():
        weight, bias, w_old = state[f"{name}.weight"], state[f"{name}.bias"], old[f"{name}.weight"]
        rows = w_old.shape[0]
        if name == "head.0":  # inputs [embedding (k H), point]: the old embedding units, then the point inputs
            weight[:rows, :h] = w_old[:, :h]
            weight[:rows, k * h:] = w_old[:, h:]
        else:
            weight[:rows, :w_old.shape[1]] = w_old
        weight[:rows, new_inputs] = 0.0
        bias[:rows] = old[f"{name}.bias"]
    wide.load_state_dict(state)
    return wide


def widen_models(models: GraspModels, factor: int, noise: float = DEFAULT_NOISE, seed: int = 0,
                 part: str = "planes", new_units: bool = False) -> GraspModels:
    """Weights with ``factor`` times the plane channels (``part`` "planes": the occupancy network and every member
    widened) or the members' hidden width ("members": the occupancy network as it is; by copies, or with
    new_units by :func:`add_member_units`); member i's noise (or new units) from seed + 1 + i, the segmenter as it
    is."""
    if part not in WIDEN_PARTS:
        raise ValueError(f"part {part!r}: expected one of {WIDEN_PARTS}")
    if new_units and part != "members":
        raise ValueError("new units are for the members' hidden width (part 'members'); the planes widen by copies")
    if part == "members":
        members = [add_member_units(m, factor, seed + 1 + i) if new_units
                   else widen_member_hidden(m, factor, noise, seed + 1 + i)
                   for i, m in enumerate(models.ratio.members)]
        return GraspModels(models.segmenter, models.occupancy, RatioEnsemble(members))
    occupancy = widen_convonet(models.occupancy, factor, noise, seed)
    members = [widen_member(m, factor, noise, seed + 1 + i) for i, m in enumerate(models.ratio.members)]
    return GraspModels(models.segmenter, occupancy, RatioEnsemble(members))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--from", dest="source", type=Path, required=True, help="a weights directory")
    parser.add_argument("--to", type=Path, required=True, help="the widened weights directory to write")
    parser.add_argument("--factor", type=int, default=2, help="channels multiplied by this whole number")
    parser.add_argument("--noise", type=float, default=DEFAULT_NOISE, help="eta of the splits (module docstring)")
    parser.add_argument("--part", choices=WIDEN_PARTS, default="planes",
                        help="planes: the occupancy planes' channels and the members' inputs; members: the members' "
                             "hidden width")
    parser.add_argument("--new-units", action="store_true",
                        help="with --part members: add new units (zero weights into the old ones) instead of copies")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.factor < 2:
        parser.error(f"--factor {args.factor}: widening needs a whole factor >= 2")
    if not (args.noise >= 0 and args.noise == args.noise):
        parser.error(f"--noise {args.noise}: expected a finite value >= 0")
    from bayesgrasp_core.posterior import WeightsError

    try:
        models = GraspModels.load(args.source)
    except WeightsError as err:
        parser.error(f"--from: {err}")
    try:
        wide = widen_models(models, args.factor, args.noise, args.seed, args.part, args.new_units)
    except ValueError as err:
        parser.error(str(err))
    wide.save(args.to)
    print(f"wrote {args.to}: planes of {wide.occupancy.config.feature_dim} channels "
          f"(from {models.occupancy.config.feature_dim}), {len(wide.ratio.members)} members of hidden width "
          f"{wide.ratio.members[0].config.hidden_dim} (from {models.ratio.members[0].config.hidden_dim})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
