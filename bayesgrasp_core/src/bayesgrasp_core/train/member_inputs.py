"""New inputs for trained ratio members, at zero weight: a fine-tune (``train.ratio --init-from W`` with
``--view-inputs``, ``--occupancy-inputs`` or ``--depth-inputs``) starts from the members' exact function and learns
what the new inputs add. The view's three inputs widen the head's first layer [embedding, point]; the gripper grid's
extra channels (the occupancy's, the depth frame's) widen the crop embedding's first layer, point-major."""

from __future__ import annotations

import math

import torch

from bayesgrasp_core.models.ratio import VIEW_INPUTS, RatioConfig

__all__ = ["widen_state"]


def widen_state(state: dict[str, torch.Tensor], model: RatioConfig) -> dict[str, torch.Tensor]:
    """A member's state dict without the view's inputs or the grid's extra channels, for a member ``model`` with
    them: the new inputs get zero weights (the member computes what it did until training moves them). The view's
    three inputs widen the head's first layer; the grid channels (``occupancy_inputs``, then ``depth_inputs``: one
    value each after the C features of each of the P gripper-grid points, flattened point-major) widen the crop
    embedding's first layer, (H, P * C') -> (H, P * C'') with the missing channels appended last (a state with one
    extra channel of the two is read as having the occupancy's, the older). A state that already fits is returned
    as it is; raises ValueError for any other mismatch."""
    return _widen_crop(_widen_head(state, model), model)


def _widen_head(state: dict[str, torch.Tensor], model: RatioConfig) -> dict[str, torch.Tensor]:
    key = "head.0.weight"
    weight = state[key]
    missing = model.hidden_dim + model.point_inputs() - weight.shape[1]  # the head's first layer: [embedding, point]
    if missing == 0:
        return state
    if not model.view_inputs or missing != VIEW_INPUTS:
        raise ValueError(f"{key}: {weight.shape[1]} inputs, the member needs {weight.shape[1] + missing}")
    return {**state, key: torch.cat([weight, weight.new_zeros(weight.shape[0], missing)], dim=1)}


def _widen_crop(state: dict[str, torch.Tensor], model: RatioConfig) -> dict[str, torch.Tensor]:
    key = "crop_net.1.weight"
    weight = state[key]
    needed = model.crop_inputs()
    if weight.shape[1] == needed:
        return state
    points = math.prod(model.gripper_cells) if model.crop_kind == "gripper" else 0
    has = weight.shape[1] // points if points else 0
    fits = points and weight.shape[1] == points * has and model.feature_dim <= has < model.grid_channels()
    if not fits or (has > model.feature_dim and not model.occupancy_inputs):
        raise ValueError(f"{key}: {weight.shape[1]} inputs, the member needs {needed}")
    per_point = weight.reshape(weight.shape[0], points, has)
    widened = torch.cat([per_point, per_point.new_zeros(weight.shape[0], points, model.grid_channels() - has)], dim=2)
    return {**state, key: widened.reshape(weight.shape[0], needed)}
