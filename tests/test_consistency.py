"""The ratio heads' consistency penalty (bayesgrasp_core.train.consistency): zero exactly where the heads obey the NRE
identity, the ascent climbs the member's own log posterior, the penalty trains, and checkpoints written before the
option existed still resume."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from bayesgrasp_core.models.convonet import ConvONet, ConvONetConfig
from bayesgrasp_core.models.ratio import RatioConfig, RatioNet
from bayesgrasp_core.train.common import Checkpoint
from bayesgrasp_core.train.consistency import (ConsistencyConfig, ascended_points, consistency_penalty,
                                               head_consistency, scene_base_rates)
from bayesgrasp_core.train.ratio import RatioTrainConfig


def _models(seed: int = 0) -> tuple[ConvONet, RatioNet]:
    torch.manual_seed(seed)
    occupancy = ConvONet(ConvONetConfig(resolution=16)).eval()
    member = RatioNet(RatioConfig(feature_dim=occupancy.config.feature_dim, crop_kind="gripper",
                                  gripper_cells=(3, 2, 2), occupancy_inputs=True))
    member.bind_occupancy(occupancy)
    return occupancy, member


def _scene(seed: int = 0, trials: int = 12) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    cloud = torch.tensor([0.1, 0.12, 0.05]) + torch.rand(1, 256, 3, generator=g) * torch.tensor([0.08, 0.06, 0.06])
    t = torch.rand(1, trials, generator=g) * 2 * math.pi
    x = torch.tensor([0.1, 0.1, 0.05]) + torch.rand(1, trials, 3, generator=g) * 0.1
    return cloud, torch.cat([x, torch.cos(t)[..., None], torch.sin(t)[..., None]], dim=-1)


def test_the_residual_vanishes_exactly_on_logits_of_a_true_ratio() -> None:
    base = torch.tensor([0.3, 0.8])
    q = torch.tensor([[0.05, 0.5, 0.99], [0.2, 0.9, 0.6]])  # p(S = 1 | h, P) of three grasps per scene
    b = base[:, None]
    exact = torch.stack([torch.log((1 - q) / (1 - b)), torch.log(q / b)], dim=-1)
    assert head_consistency(exact, base).item() == pytest.approx(0.0, abs=1e-10)
    overrated = exact.clone()
    overrated[0, 2, 1] += 0.5  # f_1 overrates one grasp
    assert head_consistency(overrated, base).item() > 1e-3


def test_base_rates_are_laplace_smoothed_shares() -> None:
    success = torch.tensor([[1, 1, 0, 0], [0, 0, 0, 0]])
    torch.testing.assert_close(scene_base_rates(success), torch.tensor([3 / 6, 1 / 6]))


def test_the_ascent_climbs_the_members_log_posterior() -> None:
    occupancy, member = _models()
    cloud, h = _scene()
    with torch.no_grad():
        planes = occupancy.encode(cloud)
    cfg = ConsistencyConfig(weight=1.0, ascent_steps=4, step_m=0.002, step_rad=0.02)

    def objective(hh: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            psi = occupancy.point_features(planes, hh[..., :3])
            return member(planes, psi, hh)[..., 1] + torch.nn.functional.logsigmoid(
                occupancy.decode(planes, hh[..., :3], psi))

    moved = ascended_points(member, occupancy, planes, h, cfg)
    assert moved.shape == h.shape and not moved.requires_grad
    torch.testing.assert_close(moved[..., 3:].norm(dim=-1), torch.ones(h.shape[:2]))  # q stays on S^1
    steps_m = (moved[..., :3] - h[..., :3]).norm(dim=-1)
    assert float(steps_m.max()) <= 4 * 0.002 + 1e-6
    assert float(objective(moved).mean()) > float(objective(h).mean())
    assert all(p.grad is None for p in member.parameters())  # the ascent leaves the member's gradients alone


def test_the_penalty_through_both_heads_trains_them_toward_the_identity() -> None:
    occupancy, member = _models(1)
    cloud, h = _scene(1)
    with torch.no_grad():
        planes = occupancy.encode(cloud)
    success = torch.tensor([[1, 0, 0, 1, 0, 0, 0, 1, 0, 0, 1, 0]])
    cfg = ConsistencyConfig(weight=1.0, ascent_points=4, ascent_steps=1, teacher_f0=False)
    opt = torch.optim.Adam(member.parameters(), lr=3e-3)
    rng = np.random.default_rng(0)
    penalties = []
    for _ in range(60):
        with torch.no_grad():
            psi = occupancy.point_features(planes, h[..., :3])
        penalty = consistency_penalty(member, occupancy, planes, h, member(planes, psi, h), success, cfg, rng)
        opt.zero_grad()
        penalty.backward()
        opt.step()
        penalties.append(penalty.item())
    assert penalties[-1] < 0.2 * penalties[0]
    assert consistency_penalty(member, occupancy, planes, h, member(planes, psi, h), success,
                               ConsistencyConfig(weight=0.0), rng).item() == 0.0


@pytest.mark.parametrize("teacher", [True, False])
def test_with_f0_as_teacher_only_f1_learns_from_the_penalty(teacher: bool) -> None:
    occupancy, member = _models(2)
    cloud, h = _scene(2)
    with torch.no_grad():
        planes = occupancy.encode(cloud)
        psi = occupancy.point_features(planes, h[..., :3])
    success = torch.tensor([[1, 0] * 6])
    cfg = ConsistencyConfig(weight=1.0, ascent_points=3, ascent_steps=1, teacher_f0=teacher)
    consistency_penalty(member, occupancy, planes, h, member(planes, psi, h), success, cfg,
                        np.random.default_rng(0)).backward()
    last = member.head[-1]  # Linear(hidden, 2): row 0 gives f_0, row 1 f_1
    assert float(last.weight.grad[1].abs().sum()) > 0.0
    assert (float(last.weight.grad[0].abs().sum()) == 0.0) == teacher


@pytest.mark.parametrize("bad", [dict(weight=-1.0), dict(weight=float("nan")), dict(ascent_steps=-1),
                                 dict(step_m=-0.001)])
def test_bad_settings_are_refused(bad: dict) -> None:
    with pytest.raises(ValueError):
        ConsistencyConfig(**bad)


def test_a_checkpoint_written_before_the_option_resumes_only_at_its_default(tmp_path) -> None:
    path = tmp_path / "ratio_seed0.pt"
    Checkpoint(path, RatioTrainConfig(steps=7))
    saved = json.loads(path.with_suffix(".config.json").read_text())
    saved.pop("consistency")  # as a run of an earlier version wrote it
    path.with_suffix(".config.json").write_text(json.dumps(saved))
    Checkpoint(path, RatioTrainConfig(steps=7))  # the default: the same training
    path.with_suffix(".config.json").write_text(json.dumps(saved))
    with pytest.raises(ValueError, match="another config"):
        Checkpoint(path, RatioTrainConfig(steps=7, consistency=ConsistencyConfig(weight=2.0)))
    with pytest.raises(ValueError, match="another config"):
        Checkpoint(path, RatioTrainConfig(steps=8))
