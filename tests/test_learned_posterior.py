"""The learned posterior's parts: shapes and gradients of every model, the rotated crop's equivariance, the cloud
extraction and its typed errors, the posterior's gradient against finite differences, weights I/O and its errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from bayesgrasp_core.models.convonet import ConvONet, ConvONetConfig
from bayesgrasp_core.models.convonet import Planes
from bayesgrasp_core.models.ratio import (
    RatioConfig,
    RatioEnsemble,
    RatioNet,
    gripper_grid_crop,
    gripper_grid_offsets,
    gripper_grid_points,
    nre_loss_within_scene,
    rotated_crop,
)
from bayesgrasp_core.perception import (
    CloudConfig,
    EmptyMaskError,
    InsufficientPointsError,
    InvalidFrameError,
    depth_to_cloud_S,
)
from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels, GraspPosterior, PlanConfig, Segmenter, WeightsError
from bayesgrasp_core.plan_types import OCCUPANCY_RANKING_WEIGHT


def _models(seed: int = 0, members: int = 2) -> GraspModels:
    torch.manual_seed(seed)
    return GraspModels(Segmenter(), ConvONet(), RatioEnsemble([RatioNet() for _ in range(members)]))


def _cloud(n: int = 512, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.tensor([0.1, 0.12, 0.05]) + torch.rand(n, 3, generator=g) * torch.tensor([0.06, 0.05, 0.06])


def _grads_reach_every_parameter(model: torch.nn.Module, loss: torch.Tensor) -> None:
    loss.backward()
    missing = [name for name, p in model.named_parameters() if p.grad is None or not torch.isfinite(p.grad).all()
               or p.grad.abs().sum() == 0]
    assert not missing, missing


def test_segmenter_shapes_and_gradients() -> None:
    torch.manual_seed(0)
    seg = Segmenter()
    depth = 0.5 + torch.rand(2, 96, 128)
    depth[:, :4] = 0.0
    logits = seg(depth)
    assert logits.shape == (2, 96, 128)
    _grads_reach_every_parameter(seg, (logits**2).mean())


def test_convonet_shapes_and_gradients() -> None:
    torch.manual_seed(0)
    net = ConvONet(ConvONetConfig(resolution=16))
    pts, q = _cloud()[None].repeat(2, 1, 1), torch.rand(2, 100, 3) * 0.3
    planes = net.encode(pts)
    assert planes.xy.shape == (2, net.config.feature_dim, 16, 16)
    logits = net.decode(planes, q)
    assert logits.shape == (2, 100)
    _grads_reach_every_parameter(net, (logits**2).mean())


def test_ratio_shapes_gradients_and_loss() -> None:
    torch.manual_seed(0)
    occ, ratio = ConvONet(), RatioNet()
    planes = occ.encode(_cloud()[None]).detach()
    theta = torch.rand(1, 32) * 6.28
    h = torch.cat([torch.rand(1, 32, 3) * 0.3, torch.cos(theta)[..., None], torch.sin(theta)[..., None]], -1)
    psi = occ.point_features(planes, h[..., :3])
    logits = ratio(planes, psi, h)
    assert logits.shape == (1, 32, 2)
    loss = nre_loss_within_scene(logits, torch.rand(1, 32) < 0.3)
    assert torch.isfinite(loss)
    _grads_reach_every_parameter(ratio, loss)


def test_rotated_crop_is_equivariant_to_scene_rotation() -> None:
    """Rotating the scene about the workspace centre and q together gives the same crop (up to interpolation)."""
    torch.manual_seed(0)
    size = 0.30
    res = 64
    # a smooth random plane: features as a function of position in S
    yy, xx = torch.meshgrid(torch.linspace(0, size, res), torch.linspace(0, size, res), indexing="ij")

    def plane_of(rotation_rad: float) -> torch.Tensor:
        # the feature at p is f(R^T (p - c) + c): the scene rotated by R about the centre c
        c, s = math.cos(rotation_rad), math.sin(rotation_rad)
        px, py = xx - size / 2, yy - size / 2
        ux, uy = c * px + s * py + size / 2, -s * px + c * py + size / 2
        feats = [torch.sin(7 * ux + 3 * uy), torch.cos(5 * uy - 2 * ux), torch.sin(4 * ux * uy * 10)]
        return torch.stack(feats)[None]

    x = torch.tensor([[[0.17, 0.12, 0.1]]])
    theta = 0.4
    crop0 = rotated_crop(plane_of(0.0), x, torch.tensor([[[math.cos(theta), math.sin(theta)]]]), 0.1, 8, size)
    worst = 0.0
    for rot in (0.7, math.pi / 2, 2.5):
        c, s = math.cos(rot), math.sin(rot)
        d = x[0, 0, :2] - size / 2
        x_rot = torch.tensor([[[c * d[0] - s * d[1] + size / 2, s * d[0] + c * d[1] + size / 2, 0.1]]])
        q_rot = torch.tensor([[[math.cos(theta + rot), math.sin(theta + rot)]]])
        crop = rotated_crop(plane_of(rot), x_rot, q_rot, 0.1, 8, size)
        error = float((crop - crop0).abs().max())
        assert error < 0.05, rot  # bilinear interpolation error on a 64-cell plane
        worst = max(worst, error)
    # and a rotation of q alone changes it far more than interpolation does
    other = rotated_crop(plane_of(0.0), x, torch.tensor([[[math.cos(theta + 1.0), math.sin(theta + 1.0)]]]), 0.1, 8, size)
    assert float((other - crop0).abs().max()) > 4 * worst


def test_gripper_grid_reads_the_planes_at_points_fixed_in_the_gripper_frame() -> None:
    """With planes whose features are the normalised coordinates (c_xy = (u_x, u_y, 0), c_xz = (0, 0, u_z)), psi on
    the grid returns each grid point's position: the grid sits on the closing axis (sin t, -cos t), across it and
    above the TCP as configured, for any yaw."""
    size, res = 0.30, 32
    centres = (torch.arange(res) + 0.5) / res
    vv, uu = torch.meshgrid(centres, centres, indexing="ij")  # rows: the plane's second axis
    zero = torch.zeros_like(uu)
    planes = Planes(torch.stack([uu, vv, zero])[None], torch.stack([zero, zero, vv])[None],
                    torch.zeros(1, 3, res, res))
    cfg = RatioConfig(feature_dim=3, crop_kind="gripper", gripper_cells=(5, 3, 4))
    offsets = gripper_grid_offsets(cfg)
    assert offsets.shape == (60, 3)
    x = torch.tensor([0.15, 0.14, 0.10])
    for theta in (0.0, 0.6, 2.2):
        c, s = math.cos(theta), math.sin(theta)
        h = torch.tensor([[[*x.tolist(), c, s]]])
        got_S = gripper_grid_crop(planes, h, offsets, size)[0] * size  # (P, 3) positions in S
        closing, across = torch.tensor([s, -c, 0.0]), torch.tensor([c, s, 0.0])
        want_S = x + offsets[:, :1] * closing + offsets[:, 1:2] * across + offsets[:, 2:3] * torch.tensor([0, 0, 1.0])
        assert torch.allclose(got_S, want_S, atol=1e-5), theta


def test_gripper_grid_member_shapes_gradients_and_config_round_trip() -> None:
    torch.manual_seed(0)
    occ = ConvONet()
    cfg = RatioConfig(crop_kind="gripper")
    ratio = RatioNet(RatioConfig(**json.loads(json.dumps(cfg.to_dict()))))  # lists from JSON become tuples again
    assert ratio.config == cfg
    planes = occ.encode(_cloud()[None]).detach()
    theta = torch.rand(1, 16) * 6.28
    h = torch.cat([torch.rand(1, 16, 3) * 0.3, torch.cos(theta)[..., None], torch.sin(theta)[..., None]], -1)
    h.requires_grad_(True)
    logits = ratio(planes, occ.point_features(planes, h[..., :3]), h)
    assert logits.shape == (1, 16, 2)
    loss = nre_loss_within_scene(logits, torch.rand(1, 16) < 0.3)
    _grads_reach_every_parameter(ratio, loss)
    assert torch.isfinite(h.grad).all() and float(h.grad[..., 3:].abs().sum()) > 0  # the grid turns with q
    with pytest.raises(ValueError, match="crop_kind"):
        RatioConfig(crop_kind="volume")


def test_occupancy_inputs_read_the_bound_decoder_on_the_grid(tmp_path: Path) -> None:
    """occupancy_inputs: one more channel per grid point, the decoder's probability there; unbound it refuses; it
    survives save/load (GraspModels binds it) and is not part of the member's state."""
    torch.manual_seed(0)
    occ = ConvONet()
    cfg = RatioConfig(crop_kind="gripper", occupancy_inputs=True, gripper_cells=(5, 3, 4))
    ratio = RatioNet(cfg)
    assert cfg.crop_inputs() == (cfg.feature_dim + 1) * 60
    planes = occ.encode(_cloud()[None]).detach()
    theta = torch.rand(1, 8) * 6.28
    h = torch.cat([torch.rand(1, 8, 3) * 0.3, torch.cos(theta)[..., None], torch.sin(theta)[..., None]], -1)
    psi = occ.point_features(planes, h[..., :3])
    with pytest.raises(RuntimeError, match="bind"):
        ratio(planes, psi, h)
    ratio.bind_occupancy(occ)
    crop, _ = ratio.features(planes, psi, h)
    points_S = gripper_grid_points(h, gripper_grid_offsets(cfg))
    want = torch.sigmoid(occ.decode(planes, points_S)).reshape(8, 60)
    torch.testing.assert_close(crop[..., -1], want)
    assert not any(k.startswith("_occupancy") or "dec_" in k for k in ratio.state_dict())
    h.requires_grad_(True)
    loss = nre_loss_within_scene(ratio(planes, occ.point_features(planes, h[..., :3]), h), torch.rand(1, 8) < 0.3)
    _grads_reach_every_parameter(ratio, loss)
    assert torch.isfinite(h.grad).all()
    models = GraspModels(Segmenter(), occ, RatioEnsemble([RatioNet(cfg) for _ in range(2)]))
    models.save(tmp_path)
    loaded = GraspModels.load(tmp_path)
    assert loaded.ratio.members[0].config.occupancy_inputs
    torch.testing.assert_close(loaded.ratio(loaded.occupancy.encode(_cloud()[None]), psi.detach(), h.detach()),
                               models.ratio(planes, psi.detach(), h.detach()))
    with pytest.raises(ValueError, match="gripper"):
        RatioConfig(crop_kind="xy", occupancy_inputs=True)


def test_posterior_gradient_matches_finite_differences() -> None:
    models = _models()
    for m in (models.occupancy, models.ratio):
        m.double()
    post = GraspPosterior(models, _cloud().double().numpy(), PlanConfig())
    h = torch.tensor([[0.13, 0.14, 0.09, math.cos(0.3), math.sin(0.3)]], dtype=torch.float64, requires_grad=True)
    (g,) = torch.autograd.grad(post.log_posterior(h).sum(), h)
    rgrad = post.manifold.egrad2rgrad(h.detach(), g)
    xi = post.manifold.proj(h.detach(), torch.tensor([[0.3, -0.2, 0.5, 0.7, -0.1]], dtype=torch.float64))
    eps = 1e-6
    with torch.no_grad():
        fd = (post.log_posterior(post.manifold.exp(h, eps * xi)) - post.log_posterior(post.manifold.exp(h, -eps * xi))) / (2 * eps)
    assert float((rgrad * xi).sum()) == pytest.approx(float(fd[0]), rel=1e-4, abs=1e-6)


def _frame() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A synthetic top-down frame of a 4 cm block on the table: depth, mask, K, T_WC, T_WS (identity)."""
    K = np.array([[300.0, 0, 80], [0, 300.0, 60], [0, 0, 1]])
    T_WS = np.eye(4)
    T_WC = np.eye(4)
    T_WC[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking down
    T_WC[:3, 3] = [0.15, 0.15, 0.6]
    depth = np.full((120, 160), 0.55)
    mask = np.zeros((120, 160), bool)
    mask[40:80, 60:100] = True
    depth[mask] = 0.51
    return depth, mask, K, T_WC, T_WS


def test_cloud_has_2048_points_in_the_workspace_and_typed_errors() -> None:
    depth, mask, K, T_WC, T_WS = _frame()
    pts, n = depth_to_cloud_S(depth, mask, K, T_WC, T_WS)
    assert pts.shape == (2048, 3) and pts.dtype == np.float32 and n == 1600
    assert np.allclose(pts[:, 2], 0.09, atol=1e-6)  # 0.6 - 0.51 above the S origin
    assert np.array_equal(pts, depth_to_cloud_S(depth, mask, K, T_WC, T_WS)[0])  # seeded
    with pytest.raises(EmptyMaskError):
        depth_to_cloud_S(depth, np.zeros_like(mask), K, T_WC, T_WS)
    sparse = depth.copy()
    sparse[mask] = np.nan
    sparse[40, 60:70] = 0.51
    with pytest.raises(InsufficientPointsError, match="10 valid object points"):
        depth_to_cloud_S(sparse, mask, K, T_WC, T_WS, CloudConfig(min_points=100))
    with pytest.raises(InvalidFrameError):
        depth_to_cloud_S(depth, mask[:10], K, T_WC, T_WS)
    with pytest.raises(InvalidFrameError):
        depth_to_cloud_S(depth, mask, np.zeros((3, 3)), T_WC, T_WS)
    # the floor: every point of this flat object lies 9 cm up, so a floor below keeps them and one above drops them
    assert np.array_equal(pts, depth_to_cloud_S(depth, mask, K, T_WC, T_WS, CloudConfig(floor_z_S_m=0.085))[0])
    with pytest.raises(InsufficientPointsError, match="0 valid object points"):
        depth_to_cloud_S(depth, mask, K, T_WC, T_WS, CloudConfig(floor_z_S_m=0.095))


def test_weights_round_trip_and_clear_errors(tmp_path: Path) -> None:
    models = _models(members=3)
    models.save(tmp_path / "w")
    loaded = GraspModels.load(tmp_path / "w")
    assert len(loaded.ratio.members) == 3
    for a, b in zip(models.occupancy.state_dict().values(), loaded.occupancy.state_dict().values()):
        assert torch.equal(a, b)
    with pytest.raises(WeightsError, match="not a bayesgrasp weights directory"):
        GraspModels.load(tmp_path / "nothing")
    (tmp_path / "w" / "ratio_1.safetensors").unlink()
    with pytest.raises(WeightsError, match="missing weight file .*ratio_1"):
        GraspModels.load(tmp_path / "w")
    models.save(tmp_path / "c")
    (tmp_path / "c" / "occupancy.safetensors").write_bytes(b"\x00garbage")
    with pytest.raises(WeightsError, match="cannot read"):
        GraspModels.load(tmp_path / "c")


def test_shipped_weights_load() -> None:
    models = GraspModels.load(DEFAULT_WEIGHTS_DIR)
    assert len(models.ratio.members) == 6
    assert not any(p.requires_grad for p in models.occupancy.parameters())


@pytest.mark.slow
def test_plan_on_a_fixture_scene_returns_a_grasp_on_an_object() -> None:
    from bayesgrasp_core.posterior import plan

    frame = np.load(Path(__file__).parent / "fixtures" / "scene_test_seed0.npz")
    depth = frame["depth_mm"].astype(np.float32) / 1000.0
    models = GraspModels.load(DEFAULT_WEIGHTS_DIR)
    ranked = PlanConfig(seed=3, approach_weight=OCCUPANCY_RANKING_WEIGHT)  # the occupancy ranking (full_occupancy)
    result = plan(depth, frame["K"], frame["T_WC"], frame["T_WS"], models, ranked)
    assert result.h_map.shape == (5,) and abs(np.linalg.norm(result.h_map[3:]) - 1.0) < 1e-5
    assert result.samples.shape[1] == 5 and np.all(np.diff(result.sample_log_posterior) <= 1e-6)
    assert result.log_posterior_map >= result.prior_log_posterior.max() - 1e-4  # the ascent only climbs from its starts
    truth, _ = depth_to_cloud_S(depth, frame["mask"], frame["K"], frame["T_WC"], frame["T_WS"])
    xy_gap = np.linalg.norm(truth[:, :2] - result.h_map[:2], axis=1).min()
    assert xy_gap < 0.015, xy_gap  # above an object, by the true mask
    assert 0.05 < result.h_map[2] < truth[:, 2].max() + 0.02
    again = plan(depth, frame["K"], frame["T_WC"], frame["T_WS"], models, ranked)
    assert np.allclose(again.h_map, result.h_map)  # seeded
    assert set(result.timings_ms) == {"segmentation", "cloud", "encoding", "prior_sampling", "map", "frame_to_map",
                                      "posterior_sampling", "approach_check"}
    # the approach check: an occupancy in [0, 1] for the MAP, every sample and every prior sample
    assert result.approach_weight == OCCUPANCY_RANKING_WEIGHT > 0.0
    assert result.sample_approach_occupancy.shape == (len(result.samples),)
    assert result.prior_approach_occupancy.shape == (len(result.prior_samples),)
    occupancies = np.concatenate([[result.approach_occupancy_map], result.sample_approach_occupancy,
                                  result.prior_approach_occupancy])
    assert np.all((occupancies >= 0.0) & (occupancies <= 1.0)) and occupancies.max() > 0.0
    paper = plan(depth, frame["K"], frame["T_WC"], frame["T_WS"], models, PlanConfig(seed=3))  # served: the paper's
    assert PlanConfig().approach_weight == 0.0
    assert np.allclose(paper.h_map, result.h_map)  # the weight ranks the candidates, it does not move the MAP
    assert paper.approach_weight == 0.0 and not paper.sample_approach_occupancy.any()


def test_plan_records_both_heads_of_every_member_at_the_ascents_end_points() -> None:
    from bayesgrasp_core.plan_types import absolute_success_probability
    from bayesgrasp_core.posterior import plan

    frame = np.load(Path(__file__).parent / "fixtures" / "scene_test_seed0.npz")
    depth = frame["depth_mm"].astype(np.float32) / 1000.0
    models = GraspModels.load(DEFAULT_WEIGHTS_DIR)
    result = plan(depth, frame["K"], frame["T_WC"], frame["T_WS"], models, PlanConfig(seed=3, posterior_chains=0))
    members, modes = len(models.ratio.members), len(result.map_modes)
    assert result.map_mode_member_logits.shape == (members, modes, 2)
    # the success head is what the posterior scored: its members' mean is the MAP's log ratio
    assert result.member_logits_map[:, 1].mean() == pytest.approx(result.log_ratio_map, abs=1e-4)
    margins = result.map_mode_success_margins()
    assert margins.shape == (modes,) and margins[0] == pytest.approx(
        float(np.mean(result.member_logits_map[:, 1] - result.member_logits_map[:, 0])))
    assert 0.0 < result.success_probability_map < 1.0 and 0.0 <= result.absolute_success_probability_map <= 1.0
    # both heads at the NRE optimum of a scene with base rate b and success probability a give a back
    a, b = 0.9, 0.3
    exact = np.array([[math.log((1 - a) / (1 - b)), math.log(a / b)], [0.0, 0.0]])
    assert absolute_success_probability(exact) == pytest.approx([a, 0.5])
    ablation = plan(depth, frame["K"], frame["T_WC"], frame["T_WS"], models,
                    PlanConfig(seed=3, posterior_chains=0, use_ratio=False))
    assert ablation.map_mode_member_logits.shape[0] == 0 and math.isnan(ablation.success_probability_map)
    assert len(result.sampled_success_margins) == 0  # the sampled candidates' heads only for the choice reading them


def test_choosing_among_the_samples_by_success_odds_scores_every_sampled_candidate() -> None:
    from bayesgrasp_core.candidates import ranked_rows
    from bayesgrasp_core.posterior import plan

    frame = np.load(Path(__file__).parent / "fixtures" / "scene_test_seed0.npz")
    depth = frame["depth_mm"].astype(np.float32) / 1000.0
    models = GraspModels.load(DEFAULT_WEIGHTS_DIR)
    for chains in (0, 4):  # the prior samples without posterior sampling, else the gHMC samples
        cfg = PlanConfig(seed=3, posterior_chains=chains, choose_by="success_odds_sampled")
        result = plan(depth, frame["K"], frame["T_WC"], frame["T_WS"], models, cfg)
        sampled = result.samples if chains else result.prior_samples
        assert len(sampled) > 0 and result.sampled_success_margins.shape == (len(sampled),)
        best, rows = ranked_rows(result, 1000)
        odds = np.concatenate([result.map_mode_success_margins(), result.sampled_success_margins])
        assert best.success_probability == pytest.approx(1.0 / (1.0 + math.exp(-odds.max())), abs=1e-9)
        assert [r.success_probability for r in rows] == sorted((r.success_probability for r in rows), reverse=True)
        # the same plan's MAP and end points as the paper's choice: only the choice differs
        paper = plan(depth, frame["K"], frame["T_WC"], frame["T_WS"], models, PlanConfig(seed=3, posterior_chains=chains))
        assert np.allclose(paper.map_modes, result.map_modes)


def test_plan_on_an_empty_workspace_says_so() -> None:
    from bayesgrasp_core.posterior import plan

    frame = np.load(Path(__file__).parent / "fixtures" / "scene_test_seed0.npz")
    models = _models()
    depth = frame["depth_mm"].astype(np.float32) / 1000.0
    with pytest.raises(EmptyMaskError):
        plan(depth, frame["K"], frame["T_WC"], frame["T_WS"], models, mask=np.zeros(depth.shape, bool))
