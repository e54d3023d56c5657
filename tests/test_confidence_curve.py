"""sim_bridge.sim.confidence_curve: a run's rounds cut where a threshold on the posterior's score would refuse."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sim_bridge.sim.confidence_curve import calibration, curve, cut_round, load_rounds, main, score_aucs


def _attempt(success: bool, p: float | None) -> dict:
    attempt = {"x_S": [0.1, 0.1, 0.07], "yaw_rad": 0.0, "success": success,
               "outcome": "success" if success else "collision_on_approach"}
    if p is not None:
        attempt["info"] = {"map_p_success": p}
    return attempt


def _round(seed: int, attempts: list[tuple[bool, float | None]], placed: int = 3) -> dict:
    rows = [_attempt(s, p) for s, p in attempts]
    return {"round_index": seed, "seed": seed, "objects_placed": placed, "attempts": rows,
            "objects_cleared": sum(s for s, _ in attempts), "objects_fell_out": 0, "end_reason": "x", "wall_s": 1.0}


def test_a_round_is_cut_before_its_first_grasp_below_the_threshold() -> None:
    record = _round(0, [(True, 0.9), (False, 0.6), (True, 0.95), (True, 0.8)])
    whole = cut_round(record, "map_p_success", 0.5)
    assert len(whole.attempts) == 4 and whole.objects_cleared == 3 and whole.end_reason == "x"
    cut = cut_round(record, "map_p_success", 0.7)
    assert len(cut.attempts) == 1 and cut.objects_cleared == 1 and cut.end_reason == "no grasp"
    # a grasp without the score is refused: the threshold cannot vouch for it
    assert len(cut_round(_round(1, [(True, 0.9), (True, None)]), "map_p_success", 0.0).attempts) == 1


def test_the_curve_trades_clearance_for_success() -> None:
    records = [_round(0, [(True, 0.9), (False, 0.4), (False, 0.3)]),
               _round(1, [(True, 0.95), (True, 0.85), (True, 0.7)])]
    rows = {r["threshold"]: r for r in curve(records, "map_p_success", [0.0, 0.5, 0.8])}
    assert rows[0.0]["success_rate"] == pytest.approx(4 / 6) and rows[0.0]["percent_cleared"] == pytest.approx(400 / 6)
    assert rows[0.0]["rounds_ended_by_threshold"] == 0
    assert rows[0.5]["success_rate"] == pytest.approx(1.0) and rows[0.5]["grasps"] == 4
    assert rows[0.8]["grasps"] == 3 and rows[0.8]["percent_cleared"] == pytest.approx(300 / 6)
    assert rows[0.8]["rounds_ended_by_threshold"] == 2


def test_calibration_bins_the_executed_grasps() -> None:
    records = [_round(0, [(True, 0.92), (False, 0.55), (True, 1.0), (False, 0.93)])]
    bins = {tuple(r["bin"]): r for r in calibration(records, "map_p_success", (0.0, 0.5, 0.9, 1.0))}
    assert bins[(0.0, 0.5)]["grasps"] == 0 and bins[(0.0, 0.5)]["success_rate"] is None
    assert bins[(0.5, 0.9)]["grasps"] == 1 and bins[(0.5, 0.9)]["success_rate"] == 0.0
    assert bins[(0.9, 1.0)]["grasps"] == 3 and bins[(0.9, 1.0)]["success_rate"] == pytest.approx(2 / 3)  # 1.0 is in


def _run(path: Path, records: list[dict], method: str = "full") -> Path:
    path.mkdir(parents=True)
    (path / "run_config.json").write_text(json.dumps({"method": method, "weights_fingerprint": "w",
                                                      "harness": {"scene": {"scene_type": "packed"}}}))
    (path / "rounds.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    return path


def test_main_joins_directories_and_refuses_mixed_methods(tmp_path: Path, capsys) -> None:
    a = _run(tmp_path / "a", [_round(0, [(True, 0.9)])])
    b = _run(tmp_path / "b", [_round(5, [(False, 0.2)])])
    records, _ = load_rounds([a, b])
    assert [r["seed"] for r in records] == [0, 5]
    out = tmp_path / "curve.json"
    assert main(["--run", "full", str(a), str(b), "--thresholds", "0", "0.5", "--out", str(out),
                 "--plot", str(tmp_path / "curve.png")]) == 0
    data = json.loads(out.read_text())
    assert data["runs"]["full"]["scene_seeds"] == [0, 5] and (tmp_path / "curve.png").stat().st_size > 0
    assert [r["grasps"] for r in data["runs"]["full"]["curve"]] == [2, 1]
    other = _run(tmp_path / "c", [_round(9, [(True, 0.9)])], method="full_checked")
    assert main(["--run", "mixed", str(a), str(other), "--out", str(out)]) == 2
    assert "another method" in capsys.readouterr().err
    with pytest.raises(ValueError, match="two of its directories"):
        load_rounds([a, _run(tmp_path / "d", [_round(0, [(True, 0.5)])])])


def test_aucs_of_the_scores_the_attempts_carry() -> None:
    records = [_round(0, [(True, 0.9), (False, 0.4), (True, 0.8), (False, 0.85)])]
    aucs = score_aucs(records, ("map_p_success", "absent"))
    assert aucs == {"map_p_success": {"auc": pytest.approx(3 / 4), "grasps": 4}}  # 3 of the 4 pairs ordered
    assert score_aucs([_round(1, [(True, 0.9)])], ("map_p_success",)) == {}  # one class only: no AUC
