"""The cell's contact stop (``CellConfig.abort_on_contact``, sim_node's ``abort_on_contact``): the benchmark's abort
on contact for the arm. A joint motion that drives the hand down into an object of a seeded scene stops at the first
contact with the link and the body named; with the stop off the same motion runs to its end; a motion that starts in
contact (backing out) is not stopped by the body it already touches; a pending grasp (the lift) is never stopped;
sliced through sim_node's TrajectoryRunner, the stop ends the trajectory with its reason."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pybullet")

from sim_bridge.sim.arm import ContactStop  # noqa: E402
from sim_bridge.sim.cell import CellConfig, SimCell  # noqa: E402
from sim_bridge.trajectory_runner import TrajectoryLimits, TrajectoryRunner  # noqa: E402

SEED = 0
READY_Q = np.array([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])
INTO_SCENE_Q = READY_Q + np.array([0.0, 1.8, 0.0, 0.8, 0.0, 0.0, 0.0])
"""Shoulder and elbow forward: the hand comes down into scene 0's objects at about 2.65 s of 3 s."""
TIMES_S = np.array([0.0, 3.0])


def _cell(abort_on_contact: bool) -> SimCell:
    cell = SimCell(CellConfig(abort_on_contact=abort_on_contact), seed=SEED)
    cell.new_scene(seed=SEED)
    return cell


def test_a_new_contact_stops_the_motion_and_names_link_and_body() -> None:
    cell = _cell(True)
    try:
        with pytest.raises(ContactStop, match=r"contact stop: panda_\w+ touched object \w+ at \d+\.\d+ s") as err:
            cell.execute_arm(TIMES_S, np.stack([READY_Q, INTO_SCENE_Q]), None)
        assert isinstance(err.value, ValueError)  # every goal that aborts on a bad trajectory aborts on this
        assert cell.contact_stops == 1
        stopped_q = cell.arm.arm_positions()
        assert np.abs(stopped_q - INTO_SCENE_Q).max() > 0.1  # it did not reach the end
        cell.arm.step(120)  # held where it stopped
        assert np.abs(cell.arm.arm_positions() - stopped_q).max() < 5e-3
        # backing out of the contact: the body touched at the start is not a new contact
        report = cell.execute_arm(TIMES_S, np.stack([stopped_q, READY_Q]), None)
        assert report.reached and cell.contact_stops == 1
    finally:
        cell.close()


def test_without_the_stop_the_arm_pushes_through() -> None:
    cell = _cell(False)
    try:
        report = cell.execute_arm(TIMES_S, np.stack([READY_Q, INTO_SCENE_Q]), None)
        assert report.steps > 0 and cell.contact_stops == 0
    finally:
        cell.close()


def test_a_pending_grasp_is_never_stopped() -> None:
    cell = _cell(True)
    try:
        cell.command_gripper(0.0)  # a close counts a grasp: the next motion is its lift
        report = cell.execute_arm(TIMES_S, np.stack([READY_Q, INTO_SCENE_Q]), None)
        assert report.steps > 0 and cell.contact_stops == 0 and cell.grasps_attempted == 1
    finally:
        cell.close()


def test_the_sliced_trajectory_ends_at_the_stop() -> None:
    cell = _cell(True)
    logged: list[str] = []
    try:
        runner = TrajectoryRunner(cell, TrajectoryLimits(max_duration_s=10.0, chunk_s=0.2), logged.append)
        runner.start(TIMES_S, np.stack([READY_Q, INTO_SCENE_Q]), None)
        with pytest.raises(ContactStop):
            for _ in range(100):
                runner.step()
        assert not runner.active and cell.contact_stops == 1
        assert any("contact stop" in line for line in logged)
    finally:
        cell.close()
