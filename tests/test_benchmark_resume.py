"""Resuming benchmark runs: kept rounds are reused, an incomplete last line (a killed run) is dropped, and a
directory made with other settings is refused."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import pytest

from sim_bridge.sim.run_records import WEIGHTS_KEY, check_run_config, weights_record
from sim_bridge.sim.harness import HarnessConfig, RoundLog, run_benchmark


def _never() -> None:
    raise AssertionError("no round should run: all are on disk")


def test_resume_reuses_rounds_and_drops_an_incomplete_line(tmp_path: Path) -> None:
    logs = [RoundLog(round_index=r, seed=r, objects_placed=5, objects_cleared=r,
                     attempts=[{"success": True, "outcome": "success"}] * r) for r in range(2)]
    path = tmp_path / "rounds.jsonl"
    path.write_text("".join(json.dumps(asdict(log)) + "\n" for log in logs) + '{"round_index": 2, "se')
    summary = run_benchmark(_never, HarnessConfig(), rounds=2, out=tmp_path, show_progress=False, resume=True)
    assert summary["rounds"] == 2 and summary["grasps"] == 1 and summary["objects_cleared"] == 1
    assert len(path.read_text().splitlines()) == 2  # the incomplete line is gone


def test_a_directory_made_with_other_settings_is_refused(tmp_path: Path) -> None:
    check_run_config(tmp_path, {"rounds": 1, "objects": "test"})
    check_run_config(tmp_path, {"rounds": 1, "objects": "test"})  # the same: fine
    with pytest.raises(ValueError, match="other settings"):
        check_run_config(tmp_path, {"rounds": 1, "objects": "train"})


def test_a_directory_made_with_other_weights_is_refused_and_an_old_record_upgraded(tmp_path: Path) -> None:
    old = {"rounds": 1, "objects": "test"}
    check_run_config(tmp_path, old)  # a record from before the fingerprint existed ...
    check_run_config(tmp_path, {**old, WEIGHTS_KEY: "a"})  # ... is accepted and upgraded
    assert json.loads((tmp_path / "run_config.json").read_text())[WEIGHTS_KEY] == "a"
    check_run_config(tmp_path, {**old, WEIGHTS_KEY: "a"})
    with pytest.raises(ValueError, match="other weights"):
        check_run_config(tmp_path, {**old, WEIGHTS_KEY: "b"})
    with pytest.raises(ValueError, match="other settings"):
        check_run_config(tmp_path, {"rounds": 2, "objects": "test", WEIGHTS_KEY: "a"})


def test_the_fingerprint_follows_the_weights_not_their_place(tmp_path: Path) -> None:
    import torch

    from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels

    models = GraspModels.load(DEFAULT_WEIGHTS_DIR)
    models.save(tmp_path / "copy")
    assert GraspModels.load(tmp_path / "copy").fingerprint() == models.fingerprint()
    assert weights_record("heuristic", models) == {} and weights_record("full", models) == {
        WEIGHTS_KEY: models.fingerprint()}
    with torch.no_grad():
        models.ratio.members[0].head[-1].bias[1] += 1e-3
    assert GraspModels.load(tmp_path / "copy").fingerprint() != models.fingerprint()


def test_the_methods_that_record_no_fingerprint_are_those_made_without_the_models() -> None:
    from sim_bridge.sim.methods import METHODS, MODEL_FREE_METHODS, make_policy

    for method in MODEL_FREE_METHODS:
        assert make_policy(method, None, seed=0) is not None  # never reads the models
    for method in set(METHODS) - set(MODEL_FREE_METHODS):
        with pytest.raises(ValueError, match="needs the learned models"):
            make_policy(method, None)
    with pytest.raises(ValueError, match="unknown method"):
        make_policy("no_such_method", None)


def _without_scores(lines: list[str]) -> list[tuple[dict, dict]]:
    """Each round of a rounds.jsonl without its wall time and its attempts' ``info`` (the posterior's scores), and
    those scores, flattened per round (attempt index, name) -> value."""
    out = []
    for line in lines:
        record = {k: v for k, v in json.loads(line).items() if k != "wall_s"}
        scores = {(i, name): v for i, a in enumerate(record["attempts"]) for name, v in a.pop("info", {}).items()}
        out.append((record, scores))
    return out


@pytest.mark.slow
def test_methods_in_parallel_processes_give_the_sequential_results(tmp_path: Path) -> None:
    """--workers 2 runs each method in its own process exactly as it runs alone (the report's fan-out)."""
    from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels
    from sim_bridge.sim.benchmark import run_clutter_removal
    from sim_bridge.sim.world import SceneConfig

    cfg = HarnessConfig(scene=SceneConfig(object_set="test", num_objects=2), seed=7, max_attempts_per_round=1)
    methods = ["heuristic", "full", "oracle"]
    models = GraspModels.load(DEFAULT_WEIGHTS_DIR)
    alone = run_clutter_removal(models, methods, cfg, 2, tmp_path / "seq", show_progress=False)
    parallel = run_clutter_removal(models, methods, cfg, 2, tmp_path / "par", show_progress=False, workers=2,
                                   weights=DEFAULT_WEIGHTS_DIR)
    assert list(parallel) == methods
    for m in methods:
        seq_rounds = (tmp_path / "seq" / m / "rounds.jsonl").read_text().splitlines()
        par_rounds = (tmp_path / "par" / m / "rounds.jsonl").read_text().splitlines()
        seq, par = _without_scores(seq_rounds), _without_scores(par_rounds)
        assert [r for r, _ in seq] == [r for r, _ in par], m  # the same grasps and outcomes, exactly
        for (_, a), (_, b) in zip(seq, par):  # the posterior's scores of them: float reductions in another order
            assert a.keys() == b.keys() and all(a[k] == pytest.approx(b[k], abs=1e-3) for k in a), m
        assert alone[m]["successes"] == parallel[m]["successes"]
