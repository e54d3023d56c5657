"""scripts/train_unet_round.sh refuses a round it does not make before it sets anything up or runs anything."""

import subprocess
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "train_unet_round.sh"


@pytest.mark.parametrize("round_arg", ["12", "x", "-1", "13.5"])
def test_refuses_a_round_before_13(tmp_path: Path, round_arg: str) -> None:
    result = subprocess.run(["bash", str(SCRIPT), round_arg], capture_output=True, text=True, timeout=60,
                            cwd=tmp_path)
    assert result.returncode == 2
    assert "round must be an integer >= 13" in result.stderr
    assert not any(tmp_path.iterdir())  # nothing made
