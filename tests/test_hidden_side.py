"""sim_bridge.sim.hidden_side: the first free candidate per depth against the MAP, on labelled candidates."""

from __future__ import annotations

import numpy as np
import pytest

from sim_bridge.sim.hidden_side import main, summarize


def test_the_first_free_candidate_replaces_a_blocked_map_and_none_free_keeps_it() -> None:
    # 3 scenes x 3 candidates (the MAP first); depths 0 and 0.03
    success = np.array([[False, True, False], [True, False, True], [False, False, True]])
    blocked = np.zeros((3, 2, 3), dtype=bool)
    blocked[0, 1, 0] = True  # scene 0 at 3 cm: the MAP blocked, the next (a success) chosen
    blocked[1, 1, :] = True  # scene 1 at 3 cm: all blocked, the MAP kept
    blocked[2, 1, :2] = True  # scene 2 at 3 cm: the third chosen (a success)
    along = np.array([[True, False, False]] * 3)
    result = summarize(blocked, success, along, (0.0, 0.03))
    assert result["scenes"] == 3 and result["map_success_rate"] == pytest.approx(1 / 3)
    plain, deep = result["depths"]
    assert plain["first_free_success_rate"] == pytest.approx(1 / 3) and plain["only_it"] == plain["only_map"] == 0
    assert deep["first_free_success_rate"] == pytest.approx(1.0)
    assert (deep["only_it"], deep["only_map"]) == (2, 0)
    assert deep["blocked_share"] == pytest.approx(6 / 9) and deep["blocked_share_along_view"] == pytest.approx(1.0)


def test_bad_arguments_are_refused(tmp_path) -> None:  # noqa: ANN001
    with pytest.raises(SystemExit):
        main(["--data", str(tmp_path), "--depths", "-0.01"])
    with pytest.raises(SystemExit):
        main(["--data", str(tmp_path), "--top", "1"])
