"""Widening trained weights' planes (bayesgrasp_core.train.widen): the widened occupancy network and members compute
what they did, their copies can drift apart under training, an inexact widening is refused, and the CLI writes a
loadable weights directory."""

from __future__ import annotations

import math

import pytest
import torch

from bayesgrasp_core.models.convonet import ConvONet, ConvONetConfig
from bayesgrasp_core.models.ratio import RatioConfig, RatioEnsemble, RatioNet
from bayesgrasp_core.posterior import GraspModels, Segmenter
from bayesgrasp_core.train import widen

VIEW_S = torch.tensor([[0.15, -0.35, 0.5]])


def _cloud(seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return (torch.tensor([0.1, 0.12, 0.05]) + torch.rand(1, 512, 3, generator=g) * torch.tensor([0.08, 0.06, 0.06]))


def _grasps(n: int = 7, seed: int = 1) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    t = torch.rand(1, n, generator=g) * 2 * math.pi
    x = torch.tensor([0.1, 0.1, 0.05]) + torch.rand(1, n, 3, generator=g) * 0.1
    return torch.cat([x, torch.cos(t)[..., None], torch.sin(t)[..., None]], dim=-1)


def _occupancy(seed: int = 0, **kwargs) -> ConvONet:
    torch.manual_seed(seed)
    net = ConvONet(ConvONetConfig(resolution=16, view_inputs=True, **kwargs))
    with torch.no_grad():  # GroupNorm starts at weight 1, bias 0: give it values a trained network has
        for name, p in net.named_parameters():
            if ".1." in name or ".4." in name:
                p.add_(0.3 * torch.randn_like(p))
    return net.eval()


@pytest.mark.parametrize("factor", [2, 3])
def test_the_widened_occupancy_network_computes_the_same_occupancy(factor: int) -> None:
    narrow = _occupancy()
    wide = widen.widen_convonet(narrow, factor, noise=0.2).eval()
    assert wide.config.feature_dim == factor * narrow.config.feature_dim
    queries = _grasps(200)[..., :3]
    with torch.no_grad():
        torch.testing.assert_close(wide(_cloud(), queries, VIEW_S), narrow(_cloud(), queries, VIEW_S),
                                   atol=1e-4, rtol=1e-4)
        planes_n, planes_w = narrow.encode(_cloud(), VIEW_S), wide.encode(_cloud(), VIEW_S)
    for n, w in zip(planes_n.as_tuple(), planes_w.as_tuple()):  # each old channel's copies, side by side
        torch.testing.assert_close(w.reshape(1, -1, factor, 16, 16), n[:, :, None].expand(-1, -1, factor, -1, -1),
                                   atol=1e-4, rtol=1e-4)


@pytest.mark.parametrize("member", [dict(crop_kind="gripper", gripper_cells=(3, 2, 2), occupancy_inputs=True,
                                         view_inputs=True), dict(crop_kind="xy", crop_cells=4)])
def test_a_widened_member_reads_the_widened_planes_as_it_read_the_old(member: dict) -> None:
    occ_n = _occupancy()
    occ_w = widen.widen_convonet(occ_n, 2).eval()
    torch.manual_seed(3)
    narrow = RatioNet(RatioConfig(**member)).eval()
    wide = widen.widen_member(narrow, 2).eval()
    narrow.bind_occupancy(occ_n)
    wide.bind_occupancy(occ_w)
    h = _grasps()
    with torch.no_grad():
        planes_n, planes_w = occ_n.encode(_cloud(), VIEW_S), occ_w.encode(_cloud(), VIEW_S)
        out_n = narrow(planes_n, occ_n.point_features(planes_n, h[..., :3]), h)
        out_w = wide(planes_w, occ_w.point_features(planes_w, h[..., :3]), h)
    torch.testing.assert_close(out_w, out_n, atol=1e-4, rtol=1e-4)


def test_the_splits_sum_to_the_old_weight_and_differ_between_copies() -> None:
    g = torch.Generator().manual_seed(0)
    weight = torch.randn(5, 3, 3, 3, generator=g)
    in_map = torch.cat([widen.copies(2, 2), torch.tensor([2])])  # inputs 0 and 1 copied, input 2 kept once
    split = widen._split_inputs(weight, in_map, noise=0.1, generator=g)
    assert split.shape == (5, 5, 3, 3)
    torch.testing.assert_close(split[:, 0] + split[:, 1], weight[:, 0])
    torch.testing.assert_close(split[:, 2] + split[:, 3], weight[:, 1])
    torch.testing.assert_close(split[:, 4], weight[:, 2])  # a channel kept once keeps its weight exactly
    assert not torch.allclose(split[:, 0], split[:, 1])  # the symmetry broken: training tells the copies apart
    even = widen._split_inputs(weight, in_map, noise=0.0, generator=g)
    torch.testing.assert_close(even[:, 0], even[:, 1])


def test_the_copies_drift_apart_under_training() -> None:
    wide = widen.widen_convonet(_occupancy(), 2)
    opt = torch.optim.SGD(wide.parameters(), lr=0.05)
    queries = _grasps(64)[..., :3]
    labels = (torch.rand(1, 64, generator=torch.Generator().manual_seed(5)) > 0.5).float()
    for _ in range(3):
        opt.zero_grad()
        torch.nn.functional.binary_cross_entropy_with_logits(wide(_cloud(), queries, VIEW_S), labels).backward()
        opt.step()
    rows = wide.point_out.weight.detach()
    assert (rows[0::2] - rows[1::2]).abs().max() > 1e-6


def test_a_widening_that_changes_the_groupnorm_groups_is_refused() -> None:
    net = ConvONet(ConvONetConfig(resolution=8, feature_dim=4))  # widths 4, 8, 16: 4 groups of 1, then 8 groups
    with pytest.raises(ValueError, match="GroupNorm groups change"):
        widen.widen_convonet(net, 2)


def test_the_cli_writes_weights_that_load_and_compute_the_same(tmp_path) -> None:
    members = [RatioNet(RatioConfig(crop_kind="gripper", gripper_cells=(3, 1, 2))) for _ in range(2)]
    GraspModels(Segmenter(), _occupancy(), RatioEnsemble(members)).save(tmp_path / "narrow")
    assert widen.main(["--from", str(tmp_path / "narrow"), "--to", str(tmp_path / "wide")]) == 0
    narrow, wide = GraspModels.load(tmp_path / "narrow"), GraspModels.load(tmp_path / "wide")
    assert wide.occupancy.config.feature_dim == 32 and all(m.config.feature_dim == 32 for m in wide.ratio.members)
    h = _grasps()
    with torch.no_grad():
        outs = []
        for models in (narrow, wide):
            planes = models.occupancy.encode(_cloud(), VIEW_S)
            outs.append(models.ratio(planes, models.occupancy.point_features(planes, h[..., :3]), h))
    torch.testing.assert_close(outs[1], outs[0], atol=1e-4, rtol=1e-4)
    with pytest.raises(SystemExit):
        widen.main(["--from", str(tmp_path / "narrow"), "--to", str(tmp_path / "x"), "--factor", "1"])
    with pytest.raises(SystemExit):
        widen.main(["--from", str(tmp_path / "missing"), "--to", str(tmp_path / "x")])


def test_a_member_widened_in_its_hidden_width_computes_the_same_ratio() -> None:
    occ = _occupancy()
    torch.manual_seed(4)
    narrow = RatioNet(RatioConfig(crop_kind="gripper", gripper_cells=(3, 2, 2), view_inputs=True)).eval()
    wide = widen.widen_member_hidden(narrow, 4, noise=0.2).eval()
    assert wide.config.hidden_dim == 4 * narrow.config.hidden_dim
    h = _grasps()
    with torch.no_grad():
        planes = occ.encode(_cloud(), VIEW_S)
        psi = occ.point_features(planes, h[..., :3])
        torch.testing.assert_close(wide(planes, psi, h), narrow(planes, psi, h), atol=1e-4, rtol=1e-4)


def test_the_cli_widens_the_members_alone(tmp_path) -> None:
    GraspModels(Segmenter(), _occupancy(), RatioEnsemble([RatioNet(RatioConfig(crop_kind="gripper",
                gripper_cells=(3, 1, 2)))])).save(tmp_path / "narrow")
    assert widen.main(["--from", str(tmp_path / "narrow"), "--to", str(tmp_path / "wide"), "--factor", "4",
                       "--part", "members"]) == 0
    wide = GraspModels.load(tmp_path / "wide")
    assert wide.occupancy.config.feature_dim == 16 and wide.ratio.members[0].config.hidden_dim == 256


def test_new_member_units_keep_the_ratio_and_learn_at_once() -> None:
    occ = _occupancy()
    torch.manual_seed(6)
    narrow = RatioNet(RatioConfig(crop_kind="gripper", gripper_cells=(3, 2, 2), view_inputs=True))
    wide = widen.add_member_units(narrow, 4, seed=1)
    assert wide.config.hidden_dim == 256
    h = _grasps()
    planes = occ.encode(_cloud(), VIEW_S).detach()
    psi = occ.point_features(planes, h[..., :3]).detach()
    torch.testing.assert_close(wide(planes, psi, h), narrow(planes, psi, h).detach(), atol=1e-5, rtol=1e-5)
    wide(planes, psi, h)[..., 1].sum().backward()
    grad = wide.head[4].weight.grad
    assert grad[:, 64:].abs().max() > 0  # the zero weights out of the new units have gradients at once
    with pytest.raises(ValueError, match="new units"):
        widen.widen_models(GraspModels(Segmenter(), occ, RatioEnsemble([narrow])), 2, new_units=True)
