"""The hand-written gradient of the grasp posterior (bayesgrasp_core.density_grad) against autograd's: the same values,
the same gradients to float rounding, the same plan to rounding; autograd kept where the weights fall outside it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from bayesgrasp_core.density_grad import PosteriorGradient
from bayesgrasp_core.grasp_models import GraspModels
from bayesgrasp_core.models.convonet import ConvONet, ConvONetConfig
from bayesgrasp_core.models.ratio import RatioConfig, RatioEnsemble, RatioNet
from bayesgrasp_core.posterior import GraspPosterior, PlanConfig, plan
from bayesgrasp_core.samplers import DensityWithGradient, value_and_grad
from helpers.fixture_scene import DEPTH, FIXTURE, VIEWPOINT_S, cloud, models  # noqa: F401 (fixtures)


def _grasps(post: GraspPosterior, n: int, seed: int) -> torch.Tensor:
    """Prior samples with their yaw spread over the circle (the prior's own draws are uniform already)."""
    return post.sample_prior(n, torch.Generator().manual_seed(seed))


def _assert_same_gradient(analytic: tuple[torch.Tensor, torch.Tensor], reference: tuple[torch.Tensor, torch.Tensor]):
    value, grad = analytic
    ref_value, ref_grad = reference
    assert torch.equal(value, ref_value)  # the forward pass is the networks' own
    scale = ref_grad.abs().max()
    torch.testing.assert_close(grad, ref_grad, rtol=0.0, atol=1e-5 * float(scale))


@pytest.mark.parametrize("seed", [0, 1])
def test_the_shipped_posterior_has_autograds_gradient(models: GraspModels, cloud: np.ndarray, seed: int) -> None:
    post = GraspPosterior(models, cloud, viewpoint_S=VIEWPOINT_S)
    assert post.gradient is not None and post.gradient.covers_posterior
    h = _grasps(post, 24, seed)
    _assert_same_gradient(post.gradient.log_posterior(h), value_and_grad(post.log_posterior, h))
    _assert_same_gradient(post.gradient.log_prior(h[:, :3]), value_and_grad(post.log_prior, h[:, :3]))


def test_the_scaled_density_applies_the_chain_rule(models: GraspModels, cloud: np.ndarray) -> None:
    post = GraspPosterior(models, cloud, viewpoint_S=VIEWPOINT_S)
    density = post.scaled_posterior_density()
    assert isinstance(density, DensityWithGradient)
    h_scaled = post.to_scaled(_grasps(post, 8, 3))
    _assert_same_gradient(value_and_grad(density, h_scaled), value_and_grad(density.log_density, h_scaled))


def test_plan_with_either_gradient_finds_the_same_map(models: GraspModels) -> None:
    geometry = (FIXTURE["K"], FIXTURE["T_WC"], FIXTURE["T_WS"])
    fast = plan(DEPTH, *geometry, models, PlanConfig(seed=0, posterior_chains=4), mask=FIXTURE["mask"])
    reference = plan(DEPTH, *geometry, models, PlanConfig(seed=0, posterior_chains=4, analytic_gradients=False),
                     mask=FIXTURE["mask"])
    np.testing.assert_array_equal(fast.prior_samples[:, 3:], reference.prior_samples[:, 3:])  # the yaw draws
    # Rounding-level differences in the kicks may tip an HMC chain at a wall or an acceptance test now and then;
    # nearly every chain ends at the same point, and none far away.
    apart_m = np.abs(fast.prior_samples[:, :3] - reference.prior_samples[:, :3]).max(axis=1)
    assert np.mean(apart_m < 1e-4) >= 0.9 and apart_m.max() < 5e-3
    np.testing.assert_allclose(fast.h_map, reference.h_map, atol=1e-4)
    assert fast.log_posterior_map == pytest.approx(reference.log_posterior_map, abs=1e-4)


def test_members_outside_it_keep_autograd(models: GraspModels, cloud: np.ndarray) -> None:
    torch.manual_seed(0)
    for config in (RatioConfig(crop_kind="xy"), RatioConfig(crop_kind="gripper", occupancy_inputs=True)):
        other = GraspModels(models.segmenter, models.occupancy, RatioEnsemble([RatioNet(config) for _ in range(2)]))
        post = GraspPosterior(other, cloud, viewpoint_S=VIEWPOINT_S)
        assert post.gradient is not None and not post.gradient.covers_posterior
        assert not isinstance(post.scaled_posterior_density(), DensityWithGradient)
        assert isinstance(post.prior_density(), DensityWithGradient)  # the prior is the occupancy's alone
        with pytest.raises(RuntimeError, match="outside the hand-written gradient"):
            post.gradient.log_posterior(_grasps(post, 2, 0))


def test_planes_of_several_shapes_keep_autograd(models: GraspModels, cloud: np.ndarray) -> None:
    post = GraspPosterior(models, cloud, viewpoint_S=VIEWPOINT_S)
    planes = post.planes
    uneven = type(planes)(planes.xy, planes.xz[..., :32, :32], planes.yz, planes.viewpoint_S)
    assert PosteriorGradient.of(models, uneven) is None


def test_the_ablations_and_the_reference_switch_use_autograd(models: GraspModels, cloud: np.ndarray) -> None:
    for config in (PlanConfig(analytic_gradients=False), PlanConfig(prior="uniform"), PlanConfig(use_ratio=False)):
        post = GraspPosterior(models, cloud, config, viewpoint_S=VIEWPOINT_S)
        assert not isinstance(post.scaled_posterior_density(), DensityWithGradient)
    assert not isinstance(GraspPosterior(models, cloud, PlanConfig(prior="uniform"),
                                         viewpoint_S=VIEWPOINT_S).prior_density(), DensityWithGradient)


def test_a_random_occupancy_network_of_another_size(cloud: np.ndarray) -> None:
    torch.manual_seed(2)
    occupancy = ConvONet(ConvONetConfig(resolution=16, feature_dim=8, hidden_dim=16, decoder_blocks=2))
    ratio = RatioEnsemble([RatioNet(RatioConfig(feature_dim=8, crop_kind="gripper", hidden_dim=16))
                           for _ in range(3)])
    models = GraspModels(GraspModels.load().segmenter, occupancy, ratio)
    post = GraspPosterior(models, cloud)
    assert post.gradient is not None and post.gradient.covers_posterior
    h = _grasps(post, 8, 4)
    _assert_same_gradient(post.gradient.log_posterior(h), value_and_grad(post.log_posterior, h))
    _assert_same_gradient(post.gradient.log_prior(h[:, :3]), value_and_grad(post.log_prior, h[:, :3]))


def test_a_density_with_the_wrong_shape_is_refused() -> None:
    bad = DensityWithGradient(lambda h: h.sum(), lambda h: (h.sum(), h))
    with pytest.raises(ValueError, match="must map"):
        value_and_grad(bad, torch.zeros(4, 3))
    with pytest.raises(ValueError, match="must map"):
        value_and_grad(lambda h: h.sum(), torch.zeros(4, 3))


def test_plan_latency_measures_autograd_beside_the_hand_written_gradient(tmp_path: Path) -> None:
    from bayesgrasp_core.benchmarks import plan_latency

    out = tmp_path / "plan_latency.json"
    assert plan_latency.main(["--repeats", "1", "--map-only", "--baseline-autograd", "--threads", "1",
                              "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["analytic_gradients"] is True
    assert "autograd" in result["comparison"]["baseline"]
    assert result["comparison"]["frame_to_map_p50_ratio"] > 0.0
    assert set(result["comparison"]["baseline_summary"]["stages_ms"]) == set(result["stages_ms"])
    with pytest.raises(SystemExit):
        plan_latency.main(["--baseline-autograd", "--baseline", str(tmp_path), "--out", str(out)])
