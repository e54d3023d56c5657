"""bayesgrasp_core.train.combine: fine-tuned members averaged with (soup) or set beside (members) those they were
fine-tuned from, over the same occupancy network and segmenter."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from bayesgrasp_core.models.convonet import ConvONet, ConvONetConfig
from bayesgrasp_core.models.ratio import RatioConfig, RatioEnsemble, RatioNet
from bayesgrasp_core.posterior import GraspModels, Segmenter
from bayesgrasp_core.train import combine

CONFIG = RatioConfig(crop_kind="gripper", gripper_cells=(3, 1, 2))


def _members(seed: int, count: int = 2) -> list[RatioNet]:
    torch.manual_seed(seed)
    return [RatioNet(CONFIG) for _ in range(count)]


def _models(members: list[RatioNet], occupancy_seed: int = 0) -> GraspModels:
    torch.manual_seed(occupancy_seed)
    return GraspModels(Segmenter(), ConvONet(ConvONetConfig(resolution=8)), RatioEnsemble(members))


def _tuned(base: GraspModels, seed: int = 5) -> GraspModels:
    """base's networks with every member's parameters moved (a stand-in for a fine-tune)."""
    torch.manual_seed(seed)
    members = []
    for m in base.ratio.members:
        n = RatioNet(CONFIG)
        n.load_state_dict({k: v + 0.1 * torch.randn_like(v) if v.is_floating_point() else v
                           for k, v in m.state_dict().items()})
        members.append(n)
    return GraspModels(base.segmenter, base.occupancy, RatioEnsemble(members))


def test_the_soup_interpolates_every_members_parameters_and_keeps_the_ensemble_size() -> None:
    base = _models(_members(0))
    tuned = _tuned(base)
    for alpha in (0.0, 0.25, 1.0):
        soup = combine.combine(base, tuned, "soup", alpha)
        assert len(soup.ratio.members) == 2 and soup.occupancy is base.occupancy
        for s, a, b in zip(soup.ratio.members, base.ratio.members, tuned.ratio.members):
            for name, value in s.state_dict().items():
                expected = (1 - alpha) * a.state_dict()[name] + alpha * b.state_dict()[name]
                torch.testing.assert_close(value, expected)


def test_members_sets_both_ensembles_side_by_side() -> None:
    base = _models(_members(0))
    tuned = _tuned(base)
    both = combine.combine(base, tuned, "members")
    assert list(both.ratio.members) == [*base.ratio.members, *tuned.ratio.members]


def test_ensembles_that_are_not_a_fine_tune_of_one_another_are_refused() -> None:
    base = _models(_members(0))
    with pytest.raises(ValueError, match="differ"):
        combine.combine(base, _models(_members(1, count=3)), "soup")
    other = _models(_members(0), occupancy_seed=1)
    with pytest.raises(ValueError, match="different occupancy"):  # the same members over another network
        combine.combine(base, GraspModels(base.segmenter, other.occupancy, other.ratio), "soup")
    with pytest.raises(ValueError, match="alpha"):
        combine.combine(base, _tuned(base), "soup", alpha=1.5)
    with pytest.raises(ValueError, match="how"):
        combine.combine(base, _tuned(base), "average")


def test_the_cli_writes_weights_that_load_with_a_card_naming_both_sources(tmp_path: Path) -> None:
    base = _models(_members(0))
    base.save(tmp_path / "a")
    (tmp_path / "a" / "occupancy_metrics.json").write_text('{"iou_all_queries": 0.5}')
    _tuned(base).save(tmp_path / "b")
    assert combine.main(["--base", str(tmp_path / "a"), "--tuned", str(tmp_path / "b"), "--to",
                         str(tmp_path / "soup"), "--alpha", "0.3"]) == 0
    soup = GraspModels.load(tmp_path / "soup")
    assert len(soup.ratio.members) == 2
    card = (tmp_path / "soup" / "MODEL_CARD.md").read_text()
    assert str(tmp_path / "a") in card and str(tmp_path / "b") in card and "--alpha 0.3" in card
    # the kept occupancy network's metrics travel with it; the base has no segmenter metrics to copy
    assert (tmp_path / "soup" / "occupancy_metrics.json").read_text() == '{"iou_all_queries": 0.5}'
    assert not (tmp_path / "soup" / "segmenter_metrics.json").exists()
    with pytest.raises(SystemExit):  # no weights there: refused with the loader's reason
        combine.main(["--base", str(tmp_path / "missing"), "--tuned", str(tmp_path / "b"), "--to", str(tmp_path / "x")])
