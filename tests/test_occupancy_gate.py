"""sim_bridge.sim.occupancy_gate: the first candidate under the gate against the MAP, on labelled candidates."""

from __future__ import annotations

import numpy as np
import pytest

from sim_bridge.sim.occupancy_gate import main, summarize


def test_the_gate_replaces_an_occupied_map_and_the_union_adds_the_continued_cloud() -> None:
    # 3 scenes x 3 candidates (the MAP first)
    success = np.array([[False, True, False], [True, False, True], [False, False, True]])
    occupancy = np.array([[0.6, 0.05, 0.0], [0.3, 0.3, 0.3], [0.2, 0.0, 0.0]])
    hidden = np.zeros((3, 3), dtype=bool)
    hidden[2, 1] = True  # scene 2: the continued cloud blocks the second candidate (a failure)
    along = np.zeros((3, 3), dtype=bool)
    along[:, 0] = True
    result = summarize(occupancy, hidden, success, along, (0.1, 0.5))
    assert result["scenes"] == 3 and result["map_success_rate"] == pytest.approx(1 / 3)
    tight, loose = result["gates"]
    # tau 0.1: scene 0 the second (success), scene 1 none free: the MAP (success), scene 2 the second (failure)
    assert tight["first_free_success_rate"] == pytest.approx(2 / 3) and (tight["only_it"], tight["only_map"]) == (1, 0)
    assert loose["first_free_success_rate"] == pytest.approx(2 / 3)  # tau 0.5: only scene 0's MAP is blocked
    union = result["gates_with_hidden"][0]  # tau 0.1 or hidden: scene 2 goes on to its third (a success)
    assert union["first_free_success_rate"] == pytest.approx(1.0) and (union["only_it"], union["only_map"]) == (2, 0)
    assert 0.0 <= result["auc_free_occupancy"] <= 1.0
    assert "gates_with_hidden" not in summarize(occupancy, None, success, along, (0.1,))


@pytest.mark.parametrize("extra", [["--gates", "1.0"], ["--top", "1"], ["--hidden-depth", "-0.01"]])
def test_bad_arguments_are_refused(tmp_path, extra: list[str]) -> None:  # noqa: ANN001
    with pytest.raises(SystemExit):
        main(["--data", str(tmp_path), "--weights", str(tmp_path), *extra])


def test_weights_that_do_not_exist_are_refused_with_the_reason(tmp_path, capsys) -> None:  # noqa: ANN001
    with pytest.raises(SystemExit):
        main(["--data", str(tmp_path), "--weights", str(tmp_path / "none")])
    assert "configs.json" in capsys.readouterr().err
