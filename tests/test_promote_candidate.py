"""scripts/promote_candidate.sh refuses what it cannot promote before it makes anything, and PLAN_ONLY=1 prints every
step's command without running one or changing the tree."""

import hashlib
import json
import subprocess
from pathlib import Path

import pytest

from bayesgrasp_core.posterior import DEFAULT_WEIGHTS_DIR, GraspModels
from sim_bridge.sim.methods import MODEL_FREE_METHODS
from sim_bridge.sim.run_records import WEIGHTS_KEY

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "promote_candidate.sh"
CANDIDATE = ROOT / "weights" / "candidates" / "round12_unet"
STEPS = ("check", "weights", "approach_ranking", "report", "heldout", "report_docs", "cell", "scaling", "plan_latency",
         "latency", "doc_tables")


def _run(*args: str, cwd: Path, **env: str) -> subprocess.CompletedProcess:
    import os

    return subprocess.run(["bash", str(SCRIPT), *args], capture_output=True, text=True, timeout=300, cwd=cwd,
                          env={**os.environ, **env})


def _tree_state() -> tuple[dict[str, str], str]:
    """weights/default's files by content, and git's view of the tree."""
    files = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(DEFAULT_WEIGHTS_DIR.iterdir())}
    status = subprocess.run(["git", "status", "--porcelain"], cwd=ROOT, capture_output=True, text=True, check=True)
    return files, status.stdout


def _fake_report_sim(sim: Path, fingerprint: str, unfinished: str | None = None) -> None:
    """Run records of every method of the committed report, on its scenes and with the fingerprint given; the run
    of ``unfinished`` ("scene_type/method") has no summary (still running)."""
    report = json.loads((ROOT / "docs" / "report" / "report.json").read_text())
    seed, rounds = report["meta"]["seed"], {"packed": report["meta"]["rounds"], "pile": report["meta"]["pile_rounds"]}
    for scene_type, methods in report["simulation"]["clutter"].items():
        for method, figures in methods.items():
            directory = sim / scene_type / method
            directory.mkdir(parents=True)
            config = {"harness": {"seed": seed, "scene": {"scene_type": scene_type}}, "method": method,
                      **({} if method in MODEL_FREE_METHODS else {WEIGHTS_KEY: fingerprint})}
            (directory / "run_config.json").write_text(json.dumps(config))
            if f"{scene_type}/{method}" != unfinished:
                (directory / "summary.json").write_text(json.dumps({**figures, "rounds": rounds[scene_type]}))


@pytest.fixture(scope="module")
def candidate_fingerprint() -> str:
    return GraspModels.load(CANDIDATE).fingerprint()


def test_usage_without_arguments(tmp_path: Path) -> None:
    result = _run(cwd=tmp_path)
    assert result.returncode == 2
    assert "usage" in result.stderr


def test_refuses_a_directory_without_weights(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    (tmp_path / "out" / "sim").mkdir(parents=True)
    result = _run(str(tmp_path / "empty"), str(tmp_path / "out"), cwd=tmp_path)
    assert result.returncode == 2
    assert "no configs.json" in result.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["sim"]  # nothing made


def test_refuses_an_unknown_step_to_skip(tmp_path: Path) -> None:
    result = _run(str(CANDIDATE), str(tmp_path), cwd=tmp_path, SKIP="report,nonsense")
    assert result.returncode == 2
    assert "nonsense" in result.stderr


def test_refuses_an_out_without_the_candidate_report(tmp_path: Path) -> None:
    result = _run(str(CANDIDATE), str(tmp_path / "out"), cwd=tmp_path)
    assert result.returncode == 2
    assert "report_candidate.sh" in result.stderr
    assert not (tmp_path / "out").exists()


def test_refuses_unfinished_or_other_weights_records(tmp_path: Path, candidate_fingerprint: str) -> None:
    before = _tree_state()
    _fake_report_sim(tmp_path / "running" / "sim", candidate_fingerprint, unfinished="pile/full_robust")
    result = _run(str(CANDIDATE), str(tmp_path / "running"), cwd=tmp_path)
    assert result.returncode == 2
    assert "has not finished" in result.stderr and "pile full_robust" in result.stderr
    _fake_report_sim(tmp_path / "other" / "sim", "0" * 64)
    result = _run(str(CANDIDATE), str(tmp_path / "other"), cwd=tmp_path)
    assert result.returncode == 2
    assert candidate_fingerprint in result.stderr and "not" in result.stderr
    for out in ("running", "other"):
        assert not (tmp_path / out / "promote").exists()
    assert _tree_state() == before


def test_refuses_the_served_weights_themselves(tmp_path: Path) -> None:
    (tmp_path / "out" / "sim").mkdir(parents=True)
    result = _run(str(DEFAULT_WEIGHTS_DIR), str(tmp_path / "out"), cwd=tmp_path)
    assert result.returncode == 2
    assert "byte for byte" in result.stderr


def test_plan_only_prints_every_step_and_changes_nothing(tmp_path: Path, candidate_fingerprint: str) -> None:
    before = _tree_state()
    replaced = sorted((ROOT / "runs" / "weights").glob("replaced_*")) if (ROOT / "runs" / "weights").is_dir() else []
    _fake_report_sim(tmp_path / "out" / "sim", candidate_fingerprint)
    result = _run(str(CANDIDATE), str(tmp_path / "out"), cwd=tmp_path, PLAN_ONLY="1", WORKERS="2",
                  TODAY="2027-01-02", REPLACED_SINCE="2026-12-17")
    assert result.returncode == 0, result.stderr
    for number, name in enumerate(STEPS, start=1):
        assert f"[promote] step {number}: {name}:" in result.stdout
    for command in ("cp -a", "sim_bridge.sim.approach_ranking", "ros2 run sim_bridge report --out",
                    "--reliability docs/benchmarks/reliability.json", "--render-only --out docs/report",
                    "--heldout docs/benchmarks/heldout.json", "sim_bridge.sim.heldout_table", "scripts/run_main.sh",
                    "sim_bridge.sim.cell_comparison", "sim_bridge.sim.scaling_rows", "--baseline",
                    "bayesgrasp_ros.bench_latency", "sim_bridge.doc_tables"):
        assert command in result.stdout, command
    assert "--workers 2" in result.stdout
    assert "full\\,\\ weights\\ shipped\\ 2026-12-17\\ to\\ 2027-01-02" in result.stdout  # the replaced `full` row
    assert _tree_state() == before
    assert not (tmp_path / "out" / "promote").exists()
    now = sorted((ROOT / "runs" / "weights").glob("replaced_*")) if (ROOT / "runs" / "weights").is_dir() else []
    assert now == replaced
