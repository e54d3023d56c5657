"""scripts/report_candidate.sh refuses what it cannot measure before it sets anything up or runs anything."""

import subprocess
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "report_candidate.sh"


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(SCRIPT), *args], capture_output=True, text=True, timeout=60, cwd=cwd)


def test_usage_without_weights(tmp_path: Path) -> None:
    result = _run(cwd=tmp_path)
    assert result.returncode == 2
    assert "usage" in result.stderr


def test_refuses_a_directory_without_weights(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    result = _run(str(tmp_path / "empty"), cwd=tmp_path)
    assert result.returncode == 2
    assert "no configs.json" in result.stderr
    assert not (tmp_path / "runs").exists()  # nothing made


def test_refuses_extra_arguments(tmp_path: Path) -> None:
    result = _run("a", "b", "c", cwd=tmp_path)
    assert result.returncode == 2
