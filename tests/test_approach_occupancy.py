"""The approach check over the occupancy network (bayesgrasp_core.approach_occupancy): the swept-volume grid in the
TCP frame, its mapping to S (R_ST = Rz(theta) Rx(pi)), and the maximum occupancy read through a stand-in network
whose occupancy is a known box, so that the verdicts can be checked by hand."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from helpers.sim_frames import protocol_observation

from bayesgrasp_core.approach import HandGeometry
from bayesgrasp_core.approach_occupancy import (OccupancyCheckConfig, approach_occupancy, candidate_occupancies,
                                               closing_occupancy, closing_points_T, swept_points_T)

TABLE_Z_S_M = 0.05


class BoxOccupancy(torch.nn.Module):
    """p(o = 1 | x) = sigmoid(+20) inside an axis-aligned box in S, sigmoid(-20) outside."""

    def __init__(self, lo: tuple[float, float, float], hi: tuple[float, float, float]) -> None:
        super().__init__()
        self.lo, self.hi = torch.tensor(lo, dtype=torch.float64), torch.tensor(hi, dtype=torch.float64)
        self.scale = torch.nn.Parameter(torch.ones((), dtype=torch.float64))
        self.config = SimpleNamespace(workspace_size_m=0.3)

    def decode(self, planes: object, x_S: torch.Tensor) -> torch.Tensor:
        inside = ((x_S >= self.lo) & (x_S <= self.hi)).all(dim=-1)
        return self.scale * torch.where(inside, 20.0, -20.0).to(torch.float64)


def test_the_grid_fills_the_three_boxes_of_the_swept_volume() -> None:
    g, cfg = HandGeometry(), OccupancyCheckConfig()
    p_T = swept_points_T(g, cfg)
    assert p_T.shape == (2 * math.prod(cfg.finger_points) + math.prod(cfg.palm_points), 3)
    fingers = p_T[: 2 * math.prod(cfg.finger_points)]
    assert np.all(np.abs(fingers[:, 1]) >= g.opening_m / 2) and np.all(np.abs(fingers[:, 0]) <= g.finger_width_m / 2)
    assert fingers[:, 2].min() == pytest.approx(-(g.finger_length_m + g.pregrasp_offset_m))
    assert fingers[:, 2].max() == pytest.approx(g.tip_margin_m)
    palm = p_T[2 * math.prod(cfg.finger_points):]
    assert palm[:, 2].max() == pytest.approx(-g.finger_length_m)
    with pytest.raises(ValueError, match="threshold"):
        OccupancyCheckConfig(threshold=1.0)


def test_a_box_under_one_finger_blocks_the_grasp_until_it_is_turned_away() -> None:
    g = HandGeometry()
    x = np.array([[0.15, 0.15, 0.08]])
    # yaw 0: the fingers close along TCP y = -y_S, so the fingers sit at y_S = 0.15 -+ (o/2 .. o/2 + t)
    y_in, y_out = 0.15 + g.opening_m / 2, 0.15 + g.opening_m / 2 + g.finger_thickness_m
    net = BoxOccupancy((0.145, y_in - 0.002, 0.06), (0.155, y_out + 0.002, 0.10))  # below the palm's sweep
    assert approach_occupancy(net, None, x, np.array([0.0]), TABLE_Z_S_M, g)[0] > 0.99
    # turned by 90 degrees the fingers close along x_S: the box lies beside the hand, outside every box
    assert approach_occupancy(net, None, x, np.array([math.pi / 2]), TABLE_Z_S_M, g)[0] < 0.01
    # between the fingers (where the object goes) nothing is read
    between = BoxOccupancy((0.14, 0.14, 0.06), (0.16, 0.16, 0.10))
    assert approach_occupancy(between, None, x, np.array([0.0]), TABLE_Z_S_M, g)[0] < 0.01


def test_the_closing_region_reads_the_object_between_the_fingers_and_not_air() -> None:
    g, cfg = HandGeometry(), OccupancyCheckConfig()
    p_T = closing_points_T(g, cfg)
    assert p_T.shape == (math.prod(cfg.closing_points), 3)
    assert np.abs(p_T[:, 1]).max() == pytest.approx(cfg.closing_fraction * g.opening_m / 2)
    assert np.abs(p_T[:, 1]).max() < g.opening_m / 2  # off the fingers
    assert p_T[:, 2].min() == pytest.approx(-g.finger_length_m) and p_T[:, 2].max() == pytest.approx(0.0)
    x = np.array([[0.15, 0.15, 0.08], [0.25, 0.25, 0.08]])
    object_box = BoxOccupancy((0.14, 0.14, 0.06), (0.16, 0.16, 0.10))  # under the first grasp only
    closing = closing_occupancy(object_box, None, x, np.array([0.0, 0.0]), TABLE_Z_S_M, g)
    assert closing[0] > 0.99 and closing[1] < 0.01
    h = np.array([[0.15, 0.15, 0.08, 1.0, 0.0], [0.25, 0.25, 0.08, 1.0, 0.0]])
    swept, between = candidate_occupancies(object_box, None, h, TABLE_Z_S_M, cfg, approach=True, closing=True)
    np.testing.assert_allclose(between, closing)
    assert np.all(swept < 0.01)  # the object sits between the fingers, not under them
    swept, between = candidate_occupancies(object_box, None, h, TABLE_Z_S_M, cfg, approach=False, closing=False)
    assert not swept.any() and not between.any()
    with pytest.raises(ValueError, match="closing_fraction"):
        OccupancyCheckConfig(closing_fraction=0.0)


def test_points_below_the_table_or_outside_the_workspace_are_not_read() -> None:
    everywhere = BoxOccupancy((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0))
    low = np.array([[0.15, 0.15, TABLE_Z_S_M - 0.2]])  # the whole swept volume under the table
    assert approach_occupancy(everywhere, None, low, np.array([0.3]), TABLE_Z_S_M)[0] == 0.0
    several = np.array([[0.15, 0.15, 0.08], [0.15, 0.15, TABLE_Z_S_M - 0.2]])
    occ = approach_occupancy(everywhere, None, several, np.array([0.0, 1.0]), TABLE_Z_S_M)
    assert occ.shape == (2,) and occ[0] > 0.99 and occ[1] == 0.0


def test_full_occupancy_executes_the_candidate_of_best_penalised_score(world) -> None:  # noqa: ANN001
    """On a seeded packed scene with the shipped weights: the executed grasp is one of plan()'s candidates (the MAP
    or a gHMC sample), the one of highest log posterior minus approach_weight x swept occupancy, the occupancy plan()
    reports being the swept volume's on its own planes; with the weight at 0 it is the MAP."""
    from dataclasses import replace

    from bayesgrasp_core.perception import depth_to_cloud_S
    from bayesgrasp_core.posterior import GraspModels, GraspPosterior, camera_centre_S, plan
    from sim_bridge.sim import methods

    obs = protocol_observation(world, 3000)
    T_WC = obs.T_WC
    models = GraspModels.load()
    policy = methods.make_policy("full_occupancy", models, seed=0)
    assert policy.config.approach_weight > 0.0
    result = plan(obs.depth_m, obs.K, obs.T_WC, obs.workspace.T_WS, models, policy.config)
    candidates = np.vstack([result.h_map[None], result.samples])
    log_post = np.concatenate([[result.log_posterior_map], result.sample_log_posterior])
    points_S, _ = depth_to_cloud_S(obs.depth_m, models.segmenter.mask(obs.depth_m), obs.K, T_WC,
                                   obs.workspace.T_WS, policy.config.cloud)
    occupancy = approach_occupancy(models.occupancy, GraspPosterior(models, points_S, policy.config,
                                                                  camera_centre_S(T_WC, obs.workspace.T_WS)).planes,
                                   candidates[:, :3], np.arctan2(candidates[:, 4], candidates[:, 3]),
                                   obs.workspace.table_height_S_m)
    assert occupancy.shape == (len(candidates),) and np.all((occupancy >= 0.0) & (occupancy <= 1.0))
    reported = np.concatenate([[result.approach_occupancy_map], result.sample_approach_occupancy])
    np.testing.assert_allclose(reported, occupancy, atol=1e-6)
    for weight in (policy.config.approach_weight, 0.0):
        policy.config = replace(policy.config, approach_weight=weight)
        grasp = policy(obs)
        k = int(np.argmin(np.linalg.norm(candidates[:, :3] - grasp.x_S, axis=1)))
        assert np.allclose(candidates[k, :3], grasp.x_S)
        if weight > 0.0:
            score = log_post - weight * occupancy
            assert score[k] == pytest.approx(score.max())
        else:
            assert k == 0  # the MAP


def test_full_gated_executes_the_first_ranked_candidate_whose_swept_volume_is_free(world) -> None:  # noqa: ANN001
    """On a seeded packed scene with the shipped weights: with a gate (and no weight) plan() still reads every
    candidate's swept-volume occupancy, and full_gated executes the first of the first GATE_CANDIDATES ranked
    candidates (log posterior order) whose occupancy is at most the gate, the first of them when none is."""
    from bayesgrasp_core.candidates import ranked_rows
    from bayesgrasp_core.posterior import GraspModels, plan
    from sim_bridge.sim import methods

    obs = protocol_observation(world, 3001)
    policy = methods.make_policy("full_gated", GraspModels.load(), seed=0)
    gate = policy.config.approach_gate
    assert gate is not None and policy.config.approach_weight == 0.0
    result = plan(obs.depth_m, obs.K, obs.T_WC, obs.workspace.T_WS, policy.models, policy.config)
    assert result.approach_gate == gate and np.any(result.sample_approach_occupancy > 0.0)
    _, rows = ranked_rows(result, methods.GATE_CANDIDATES)
    by_log_posterior = sorted(rows, key=lambda r: r.log_posterior, reverse=True)
    free = [r for r in by_log_posterior if r.approach_occupancy <= gate]
    expected = free[0] if free else by_log_posterior[0]
    grasp = policy(obs)
    assert np.allclose(grasp.x_S, expected.h[:3]) and grasp.yaw_rad == pytest.approx(expected.yaw)


def test_full_hidden_modes_executes_the_first_free_end_point_of_the_map_ascent(world) -> None:  # noqa: ANN001
    """On a seeded packed scene with the shipped weights: plan() keeps every start's end point of the MAP ascent, best
    first (the first is the MAP, their log posteriors descending); with the unseen-side check (what full_hidden_modes
    and infer_node's hidden_side_m serve) the candidates free of the object cloud continued behind itself come first,
    the flags are the geometric check's, and the executed grasp is the free candidate of highest log posterior."""
    from bayesgrasp_core.approach import approach_blocked, continue_behind
    from bayesgrasp_core.candidates import DEFAULT_MAX_CANDIDATES, ranked_rows
    from bayesgrasp_core.posterior import GraspModels, camera_centre_S, plan
    from sim_bridge.sim import methods

    obs = protocol_observation(world, 3005)  # a scene whose MAP the unseen side blocks
    policy = methods.make_policy("full_hidden_modes", GraspModels.load(), seed=0)
    assert policy.config.posterior_chains == 0 and policy.config.hidden_side is not None
    result = plan(obs.depth_m, obs.K, obs.T_WC, obs.workspace.T_WS, policy.models, policy.config)
    modes = result.map_modes
    assert modes.shape == (policy.config.map_starts, 5) and len(result.samples) == 0
    np.testing.assert_allclose(modes[0], result.h_map)
    assert result.map_mode_log_posterior[0] == pytest.approx(result.log_posterior_map)
    assert np.all(np.diff(result.map_mode_log_posterior) <= 0.0)
    table_z = obs.workspace.table_height_S_m
    points_S = continue_behind(policy._object_cloud_S(obs), camera_centre_S(obs.T_WC, obs.workspace.T_WS), table_z,
                               policy.config.hidden_side, policy.config.hand)
    best, rows = ranked_rows(result, DEFAULT_MAX_CANDIDATES)
    h_rows = np.array([r.h for r in rows])
    blocked = approach_blocked(points_S, h_rows[:, :3], np.arctan2(h_rows[:, 4], h_rows[:, 3]), table_z,
                               policy.config.hand)
    assert [r.hidden_blocked for r in rows] == blocked.tolist()
    assert blocked.tolist() == sorted(blocked.tolist()), "a blocked candidate ranks above a free one"
    mode_blocked = approach_blocked(points_S, modes[:, :3], np.arctan2(modes[:, 4], modes[:, 3]), table_z,
                                    policy.config.hand)
    assert mode_blocked[0] and not mode_blocked.all(), "the scene should exercise the check"
    assert best is rows[0] and not best.hidden_blocked
    assert best.log_posterior >= result.map_mode_log_posterior[~mode_blocked].max() - 1e-9
    grasp = policy(obs)
    assert np.allclose(grasp.x_S, best.h[:3]) and grasp.yaw_rad == pytest.approx(best.yaw)
