"""The depth frame as a ratio input (RatioConfig.depth_inputs, bayesgrasp_core.models.depth_view): the signed
distance behind the observed surface on a known frame, its gradient, the subsampled view and the training cache,
the zero-weight widening of a member trained without it, and the errors without a frame."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from bayesgrasp_core.models.convonet import ConvONet, ConvONetConfig
from bayesgrasp_core.models.depth_view import DepthView, behind_surface, depth_view_of
from bayesgrasp_core.models.ratio import RatioConfig, RatioEnsemble, RatioNet
from bayesgrasp_core.posterior import GraspModels, GraspPosterior, PlanConfig, Segmenter
from bayesgrasp_core.train.ratio import scene_depth_views, widen_state

GRIPPER = dict(crop_kind="gripper", gripper_cells=(3, 1, 2))
K = np.array([[100.0, 0.0, 40.0], [0.0, 100.0, 30.0], [0.0, 0.0, 1.0]])


def _down_camera(height_m: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """T_WC of a camera height_m above the origin looking straight down (optical z = -z of W), and T_WS = I."""
    T_WC = np.eye(4)
    T_WC[:3, :3] = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]
    T_WC[:3, 3] = [0.0, 0.0, height_m]
    return T_WC, np.eye(4)


def _flat_frame(depth_m: float = 0.5) -> np.ndarray:
    """An 80 x 60 frame of a plane depth_m from the camera, with a hole (no reading) in its top-left corner."""
    frame = np.full((60, 80), depth_m)
    frame[:10, :10] = 0.0
    frame[10, 10] = np.nan
    return frame


def test_the_signed_distance_is_minus_one_in_seen_space_zero_on_the_surface_and_one_behind_or_unseen() -> None:
    T_WC, T_WS = _down_camera()
    view = depth_view_of(_flat_frame(), K, T_WC, T_WS, stride=1)
    heights = torch.tensor([0.2, 0.0, -0.01, -0.2])  # W z: the plane (depth 0.5) is at z = 0
    points = torch.stack([torch.full_like(heights, 0.01), torch.full_like(heights, -0.01), heights], dim=-1)[None]
    b = behind_surface(view, points, truncation_m=0.03)
    torch.testing.assert_close(b[0], torch.tensor([-1.0, 0.0, 1.0 / 3.0, 1.0]), atol=1e-5, rtol=0)
    # where the camera has no reading (the hole) or never looked (outside the image) nothing was seen: +1
    u_hole = (5.0 - 40.0) / 100.0 * 0.3  # pixel (5, 5) at depth 0.3 (z = 0.2 in W)
    v_hole = (5.0 - 30.0) / 100.0 * 0.3
    outside = torch.tensor([[[u_hole, -v_hole, 0.2], [2.0, 0.0, 0.2]]])
    torch.testing.assert_close(behind_surface(view, outside)[0], torch.tensor([1.0, 1.0]))


def test_the_signed_distance_has_a_gradient_inside_the_band() -> None:
    T_WC, T_WS = _down_camera()
    view = depth_view_of(_flat_frame(), K, T_WC, T_WS, stride=1)
    x = torch.tensor([[[0.02, 0.03, -0.01]]], requires_grad=True)
    behind_surface(view, x, truncation_m=0.03).sum().backward()
    assert torch.isfinite(x.grad).all()
    assert x.grad[0, 0, 2] == pytest.approx(-1.0 / 0.03, rel=1e-3)  # lower in W = deeper from the camera


def test_the_view_is_subsampled_with_its_intrinsics_and_the_training_cache_matches_it() -> None:
    T_WC, T_WS = _down_camera()
    frame = _flat_frame()
    view = depth_view_of(frame, K, T_WC, T_WS, stride=4)
    assert view.depth_m.shape == (1, 1, 15, 20)
    np.testing.assert_allclose(view.K[0].numpy(), [[25.0, 0.0, 10.0], [0.0, 25.0, 7.5], [0.0, 0.0, 1.0]])
    assert float(view.depth_m[0, 0, 0, 0]) == 0.0 and float(view.depth_m[0, 0, -1, -1]) == pytest.approx(0.5)
    assert torch.isfinite(depth_view_of(frame, K, T_WC, T_WS, stride=1).depth_m).all()  # NaN -> no reading
    scenes = {"depth_mm": np.stack([np.nan_to_num(frame) * 1000.0, np.nan_to_num(frame) * 800.0]).astype(np.uint16),
              "K": np.stack([K, K]), "T_WC": np.stack([T_WC, T_WC]), "T_WS": np.stack([T_WS, T_WS])}
    cached = scene_depth_views(scenes, stride=4, chunk=1)
    torch.testing.assert_close(cached.select(torch.tensor([0])).depth_m, view.depth_m)
    torch.testing.assert_close(cached.K[1], view.K[0])
    torch.testing.assert_close(cached.T_CS, torch.as_tensor(np.stack([np.linalg.inv(T_WC)] * 2), dtype=torch.float32))
    with pytest.raises(ValueError, match="stride"):
        depth_view_of(frame, K, T_WC, T_WS, stride=0)


def _scene() -> tuple[ConvONet, torch.Tensor, DepthView]:
    """An occupancy network, a cloud (1, 256, 3) on a box at the workspace centre, and a frame seen from above."""
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(0)
    cloud = torch.tensor([0.12, 0.12, 0.05]) + torch.rand(1, 256, 3, generator=g) * torch.tensor([0.06, 0.06, 0.05])
    T_WC, T_WS = _down_camera(0.6)
    T_WC[:3, 3] = [0.15, 0.15, 0.6]
    return ConvONet(ConvONetConfig(resolution=16)), cloud, depth_view_of(_flat_frame(0.55), K, T_WC, T_WS, stride=1)


def test_a_member_widened_for_the_depth_starts_as_it_was_and_then_reads_the_frame() -> None:
    occ, cloud, view = _scene()
    narrow = RatioNet(RatioConfig(**GRIPPER, occupancy_inputs=True))
    cfg = RatioConfig(**GRIPPER, occupancy_inputs=True, depth_inputs=True)
    wide = RatioNet(cfg)
    wide.load_state_dict(widen_state(narrow.state_dict(), cfg))
    for m in (narrow, wide):
        m.bind_occupancy(occ)
    h = torch.tensor([[[0.15, 0.15, 0.07, 1.0, 0.0], [0.13, 0.16, 0.08, math.cos(2.0), math.sin(2.0)]]])
    planes = occ.encode(cloud).detach()
    psi = occ.point_features(planes, h[..., :3])
    torch.testing.assert_close(wide(planes.with_depth(view), psi, h), narrow(planes, psi, h))
    c = cfg.grid_channels()
    with torch.no_grad():
        wide.crop_net[1].weight.reshape(cfg.hidden_dim, -1, c)[..., c - 1] = 1.0
    assert not torch.allclose(wide(planes.with_depth(view), psi, h), narrow(planes, psi, h))
    with pytest.raises(ValueError, match="depth"):
        wide(planes, psi, h)
    plain = RatioNet(RatioConfig(**GRIPPER))  # both channels added to a member that had neither
    assert RatioNet(cfg).load_state_dict(widen_state(plain.state_dict(), cfg)) is not None
    with pytest.raises(ValueError, match="crop_net.1.weight"):  # more channels than the member reads
        widen_state(wide.state_dict(), RatioConfig(**GRIPPER, depth_inputs=True))
    with pytest.raises(ValueError, match="gripper"):
        RatioConfig(depth_inputs=True)


def test_the_posterior_asks_for_the_frame_and_carries_it_into_the_ratio() -> None:
    occ, cloud, view = _scene()
    cfg = RatioConfig(**GRIPPER, depth_inputs=True)
    members = [RatioNet(cfg) for _ in range(2)]
    for m in members:
        with torch.no_grad():
            m.crop_net[1].weight.normal_()
    models = GraspModels(Segmenter(), occ, RatioEnsemble(members))
    assert models.reads_depth and not models.reads_view
    with pytest.raises(ValueError, match="depth frame"):
        GraspPosterior(models, cloud[0].numpy(), PlanConfig())
    post = GraspPosterior(models, cloud[0].numpy(), PlanConfig(), depth=view)
    h = torch.tensor([[0.15, 0.15, 0.07, 1.0, 0.0]])
    far = DepthView(torch.full_like(view.depth_m, 5.0), view.K, view.T_CS)  # the same camera seeing nothing near
    other = GraspPosterior(models, cloud[0].numpy(), PlanConfig(), depth=far)
    assert torch.isfinite(post.log_ratio(h)).all()
    assert not torch.allclose(post.log_ratio(h), other.log_ratio(h))
    assert post.planes.select(torch.tensor([0])).depth is not None
