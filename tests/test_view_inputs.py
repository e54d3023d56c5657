"""The viewing ray as a ratio input (RatioConfig.view_inputs): its features, the zero-weight widening of a member
trained without it (and without the occupancy channel, RatioConfig.occupancy_inputs), the error without a
viewpoint, the posterior's plumbing, and the view-angle summary."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from bayesgrasp_core.models.convonet import ConvONet, ConvONetConfig, Planes
from bayesgrasp_core.models.ratio import RatioConfig, RatioEnsemble, RatioNet, view_features
from bayesgrasp_core.posterior import GraspModels, GraspPosterior, PlanConfig, Segmenter, camera_centre_S
from bayesgrasp_core.train.common import SOURCE_KEY
from bayesgrasp_core.train.occupancy import widen_occupancy_state
from bayesgrasp_core.train.ratio import encode_scenes, widen_state
from sim_bridge.sim.view_outcomes import closing_view_angle_deg, predicted_success, summarize

GRIPPER = dict(crop_kind="gripper", gripper_cells=(3, 1, 2))


def _h(x: float, y: float, z: float, t: float) -> torch.Tensor:
    return torch.tensor([[[x, y, z, math.cos(t), math.sin(t)]]])


def _cloud(seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.tensor([0.1, 0.12, 0.05]) + torch.rand(256, 3, generator=g) * torch.tensor([0.06, 0.05, 0.06])


def test_view_features_split_the_ray_along_and_across_the_jaw() -> None:
    camera = torch.tensor([[-0.45, 0.15, 0.35]])  # on the -x side, above
    along = view_features(camera, _h(0.15, 0.15, 0.05, math.pi / 2))  # closing axis (1, 0): along the view
    across = view_features(camera, _h(0.15, 0.15, 0.05, 0.0))  # closing axis (0, -1): across it
    d = torch.tensor([0.6, 0.0, -0.3]) / math.hypot(0.6, 0.3)
    torch.testing.assert_close(along[0, 0], torch.stack([d[0] ** 2, torch.tensor(0.0), d[2]]))
    torch.testing.assert_close(across[0, 0], torch.stack([torch.tensor(0.0), d[0] ** 2, d[2]]), atol=1e-7, rtol=0)
    # q and -q are one grasp of a symmetric jaw
    torch.testing.assert_close(view_features(camera, _h(0.1, 0.2, 0.05, 0.3)),
                               view_features(camera, _h(0.1, 0.2, 0.05, 0.3 + math.pi)))


def _widened(wide_cfg: RatioConfig) -> tuple[ConvONet, RatioNet, RatioNet, torch.Tensor, Planes, torch.Tensor]:
    """A member without the extra inputs, the same member widened for wide_cfg (bound to its occupancy network), two
    grasps h (1, 2, 5), the planes of a cloud and psi at the grasps."""
    torch.manual_seed(0)
    occ = ConvONet(ConvONetConfig(resolution=16))
    narrow = RatioNet(RatioConfig(**GRIPPER))
    wide = RatioNet(wide_cfg)
    wide.load_state_dict(widen_state(narrow.state_dict(), wide_cfg))
    wide.bind_occupancy(occ)
    h = torch.cat([_h(0.12, 0.14, 0.06, 0.4), _h(0.13, 0.12, 0.07, 2.0)], dim=1)
    planes = occ.encode(_cloud()[None]).detach()
    return occ, narrow, wide, h, planes, occ.point_features(planes, h[..., :3]).detach()


def test_a_widened_member_starts_as_the_member_it_came_from_and_then_reads_the_view() -> None:
    wide_cfg = RatioConfig(**GRIPPER, view_inputs=True)
    _, narrow, wide, h, planes, psi = _widened(wide_cfg)
    seen = planes.seen_from(torch.tensor([[-0.4, 0.1, 0.3]]))
    torch.testing.assert_close(wide(seen, psi, h), narrow(planes, psi, h))
    with torch.no_grad():
        wide.head[0].weight[:, -3:] = 1.0
    other = planes.seen_from(torch.tensor([[0.7, 0.1, 0.3]]))
    assert not torch.allclose(wide(seen, psi, h), wide(other, psi, h))
    assert widen_state(wide.state_dict(), wide_cfg) is not None  # a state that fits passes as it is
    with pytest.raises(ValueError, match="inputs"):
        widen_state(narrow.state_dict(), RatioConfig(**GRIPPER, hidden_dim=32))


def test_a_member_widened_for_the_occupancy_channel_starts_as_it_was_and_then_reads_the_occupancy() -> None:
    wide_cfg = RatioConfig(**GRIPPER, occupancy_inputs=True)
    _, narrow, wide, h, planes, psi = _widened(wide_cfg)
    torch.testing.assert_close(wide(planes, psi, h), narrow(planes, psi, h))
    c = wide_cfg.feature_dim
    torch.testing.assert_close(wide.crop_net[1].weight.reshape(wide_cfg.hidden_dim, -1, c + 1)[..., :c],
                               narrow.crop_net[1].weight.reshape(wide_cfg.hidden_dim, -1, c))  # point-major layout
    with torch.no_grad():
        wide.crop_net[1].weight.reshape(wide_cfg.hidden_dim, -1, c + 1)[..., c] = 1.0
    assert not torch.allclose(wide(planes, psi, h), narrow(planes, psi, h))
    both = RatioConfig(**GRIPPER, occupancy_inputs=True, view_inputs=True)
    assert RatioNet(both).load_state_dict(widen_state(narrow.state_dict(), both)) is not None  # both at once
    with pytest.raises(ValueError, match="crop_net.1.weight"):
        widen_state(narrow.state_dict(), RatioConfig(crop_kind="gripper", gripper_cells=(5, 1, 2),
                                                     occupancy_inputs=True))


def test_a_view_member_without_a_viewpoint_says_so() -> None:
    torch.manual_seed(0)
    occ = ConvONet(ConvONetConfig(resolution=16))
    member = RatioNet(RatioConfig(**GRIPPER, view_inputs=True))
    planes = occ.encode(_cloud()[None]).detach()
    h = _h(0.12, 0.14, 0.06, 0.4)
    with pytest.raises(ValueError, match="viewpoint_S"):
        member(planes, occ.point_features(planes, h[..., :3]), h)


def test_the_posterior_and_the_training_cache_carry_the_viewpoint() -> None:
    torch.manual_seed(0)
    models = GraspModels(Segmenter(), ConvONet(ConvONetConfig(resolution=16)),
                         RatioEnsemble([RatioNet(RatioConfig(**GRIPPER, view_inputs=True)) for _ in range(2)]))
    T_WS = np.eye(4)
    T_WS[:3, 3] = [0.3, -0.15, 0.0]
    T_WC = np.eye(4)
    T_WC[:3, 3] = [-0.2, 0.0, 0.5]
    np.testing.assert_allclose(camera_centre_S(T_WC, T_WS), [-0.5, 0.15, 0.5])
    T_WS_turned = T_WS.copy()
    T_WS_turned[:2, :2] = [[0.0, -1.0], [1.0, 0.0]]  # S turned a quarter about z: x_S = y_W - ..., y_S = -(x_W - ...)
    np.testing.assert_allclose(camera_centre_S(T_WC, T_WS_turned), [0.15, 0.5, 0.5], atol=1e-12)
    np.testing.assert_allclose(camera_centre_S(np.stack([T_WC, T_WC]), np.stack([T_WS, T_WS_turned])),
                               [[-0.5, 0.15, 0.5], [0.15, 0.5, 0.5]], atol=1e-12)  # a batch of scenes
    post = GraspPosterior(models, _cloud().numpy(), PlanConfig(), camera_centre_S(T_WC, T_WS))
    h = _h(0.12, 0.14, 0.06, 0.4)[0]
    assert torch.isfinite(post.log_ratio(h)).all()
    with pytest.raises(ValueError, match="viewpoint_S"):
        GraspPosterior(models, _cloud().numpy(), PlanConfig()).log_ratio(h)
    planes = encode_scenes(models.occupancy, np.stack([_cloud(0).numpy(), _cloud(1).numpy()]),
                           T_WC=np.stack([T_WC, T_WC]), T_WS=np.stack([T_WS, np.eye(4)]))
    np.testing.assert_allclose(planes.viewpoint_S.numpy(), [[-0.5, 0.15, 0.5], [-0.2, 0.0, 0.5]], atol=1e-6)
    np.testing.assert_allclose(planes.select(torch.tensor([1])).viewpoint_S.numpy(), [[-0.2, 0.0, 0.5]], atol=1e-6)


def test_the_view_angle_summary_bins_the_map_and_every_posterior_candidate() -> None:
    camera_S = np.array([[-0.5, 0.15, 0.5]])
    h = np.array([[0.15, 0.15, 0.05, math.cos(math.pi / 2), math.sin(math.pi / 2)],  # closing along the view
                  [0.15, 0.15, 0.05, 1.0, 0.0]])  # across it
    np.testing.assert_allclose(closing_view_angle_deg(h, camera_S), [0.0, 90.0], atol=1e-6)
    T_WC = np.tile(np.eye(4), (2, 1, 1))
    T_WC[:, :3, 3] = camera_S[0]
    scenes = {"grasp_h": np.stack([np.vstack([h, h]), np.vstack([h[::-1], h])]),
              "grasp_success": np.array([[0, 1, 1, 1], [1, 0, 0, 0]], dtype=bool),
              "grasp_outcome": np.array([[2, 0, 0, 0], [0, 2, 3, 2]], dtype=np.uint8),
              "grasp_proposal": np.array([[1, 2, 2, 2], [2, 2, 2, 1]], dtype=np.uint8),
              "T_WC": T_WC, "T_WS": np.tile(np.eye(4), (2, 1, 1)), SOURCE_KEY: np.zeros(2, dtype=np.int64)}
    out = summarize(scenes, np.array([2]), ["success", "collision_at_pregrasp", "collision_on_approach", "missed"])
    # the MAPs: scene 0's first posterior trial (index 1, across, success), scene 1's (index 0, across, success)
    assert [row["trials"] for row in out["map"]] == [0, 0, 0, 0, 0, 2]
    assert out["map"][-1]["success_rate"] == 1.0
    posterior = out["all_posterior"]
    assert posterior[0]["trials"] == 3 and posterior[-1]["trials"] == 3
    assert posterior[0]["success_rate"] == pytest.approx(1 / 3)
    assert posterior[0]["outcome_shares"]["collision_on_approach"] == pytest.approx(1 / 3)
    prefer = out["prefer_across"]  # both MAPs already close across the view: the choice keeps them
    assert (prefer["scenes"], prefer["success_rate"], prefer["only_it"], prefer["only_map"]) == (2, 1.0, 0, 0)
    scenes["grasp_proposal"][1] = [2, 2, 2, 2]
    scenes["grasp_h"][1] = np.vstack([h, h])  # scene 1's MAP closes along the view and fails; the next is across
    scenes["grasp_success"][1] = [False, True, False, False]
    prefer = summarize(scenes, np.array([2]), ["success"] * 4)["prefer_across"]
    assert (prefer["success_rate"], prefer["map_success_rate"], prefer["only_it"]) == (1.0, 0.5, 1)


def test_the_view_angle_summary_gives_the_members_prediction_as_the_served_posterior_scores() -> None:
    torch.manual_seed(1)
    models = GraspModels(Segmenter(), ConvONet(ConvONetConfig(resolution=16, view_inputs=True)),
                         RatioEnsemble([RatioNet(RatioConfig(**GRIPPER)) for _ in range(3)]))
    T_WC = np.tile(np.eye(4), (2, 1, 1))
    T_WC[:, :3, 3] = [-0.5, 0.15, 0.5]
    T_WS = np.tile(np.eye(4), (2, 1, 1))
    g = np.random.default_rng(0)
    t = g.uniform(0, 2 * np.pi, size=(2, 6))
    h = np.concatenate([g.uniform([0.1, 0.1, 0.05], [0.16, 0.17, 0.1], size=(2, 6, 3)),
                        np.cos(t)[..., None], np.sin(t)[..., None]], axis=-1).astype(np.float32)
    scenes = {"points_S": np.stack([_cloud(0).numpy(), _cloud(1).numpy()]), "T_WC": T_WC, "T_WS": T_WS,
              "grasp_h": h, "grasp_success": g.random((2, 6)) < 0.5,
              "grasp_outcome": np.zeros((2, 6), dtype=np.uint8), "grasp_proposal": np.full((2, 6), 2, dtype=np.uint8),
              SOURCE_KEY: np.zeros(2, dtype=np.int64)}
    prob, f1 = predicted_success(models, scenes)
    assert prob.shape == f1.shape == (2, 6) and ((prob > 0) & (prob < 1)).all()
    for s in range(2):  # the training cache's planes and the served posterior score the same
        post = GraspPosterior(models, scenes["points_S"][s], PlanConfig(), camera_centre_S(T_WC[s], T_WS[s]))
        with torch.no_grad():
            np.testing.assert_allclose(post.log_ratio(torch.from_numpy(h[s])).numpy(), f1[s], atol=1e-5)
    out = summarize(scenes, np.array([2]), ["success"] * 4, (prob, f1))
    rows = [r for r in out["all_posterior"] if r["trials"]]
    assert sum(r["trials"] for r in rows) == 12
    for r in rows:
        lo, hi = r["angle_deg"]
        angle = closing_view_angle_deg(h.astype(np.float64), camera_centre_S(T_WC, T_WS)[:, None])
        sel = (angle >= lo) & ((angle < hi) | (hi == 90.0))
        assert r["predicted_success"] == pytest.approx(float(prob[sel].mean()))


def test_an_occupancy_network_widened_for_the_view_starts_as_it_was_and_needs_the_viewpoint() -> None:
    torch.manual_seed(0)
    narrow = ConvONet(ConvONetConfig(resolution=16))
    wide_cfg = ConvONetConfig(resolution=16, view_inputs=True)
    wide = ConvONet(wide_cfg)
    wide.load_state_dict(widen_occupancy_state(narrow.state_dict(), wide_cfg))
    cloud, queries = _cloud()[None], torch.rand(1, 64, 3) * 0.3
    view = torch.tensor([[0.67, 0.15, 0.3]])
    torch.testing.assert_close(wide(cloud, queries, view), narrow(cloud, queries))
    assert wide.encode(cloud, view).viewpoint_S is view
    with pytest.raises(ValueError, match="viewpoint_S"):
        wide.encode(cloud)
    with torch.no_grad():
        wide.point_in.weight[:, 3:] = 0.5
    assert not torch.allclose(wide(cloud, queries, view), wide(cloud, queries, -view))
    models = GraspModels(Segmenter(), wide, RatioEnsemble([RatioNet()]))
    assert models.reads_view
    with pytest.raises(ValueError, match="viewpoint_S"):
        GraspPosterior(models, cloud[0].numpy(), PlanConfig())


def test_the_committed_view_candidate_plans_on_a_frame_and_asks_for_the_view_on_a_bare_cloud() -> None:
    from pathlib import Path

    from bayesgrasp_core.perception import depth_to_cloud_S
    from bayesgrasp_core.posterior import plan, plan_points

    root = Path(__file__).parents[1]
    fixture = np.load(root / "tests" / "fixtures" / "scene_test_seed0.npz")
    models = GraspModels.load(root / "weights" / "candidates" / "view_s15")
    assert models.reads_view and models.occupancy.config.view_inputs
    depth = fixture["depth_mm"].astype(np.float32) / 1000.0
    cfg = PlanConfig()
    cfg.set_num_samples(0)
    result = plan(depth, fixture["K"], fixture["T_WC"], fixture["T_WS"], models, cfg, mask=fixture["mask"])
    assert np.isfinite(result.log_posterior_map) and 0.0 <= result.h_map[2] <= 0.3
    cloud, _ = depth_to_cloud_S(depth, fixture["mask"], fixture["K"], fixture["T_WC"], fixture["T_WS"])
    with pytest.raises(ValueError, match="viewpoint_S"):
        plan_points(cloud, models, cfg)
    again = plan_points(cloud, models, cfg, viewpoint_S=camera_centre_S(fixture["T_WC"], fixture["T_WS"]))
    np.testing.assert_allclose(again.h_map, result.h_map, atol=1e-6)
