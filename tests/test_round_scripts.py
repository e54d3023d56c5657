"""scripts/train_unet_round.sh and train_onpolicy_round.sh refuse a round they do not make before they set anything up
or run anything."""

import subprocess
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


@pytest.mark.parametrize("script", ["train_unet_round.sh", "train_onpolicy_round.sh"])
@pytest.mark.parametrize("round_arg", ["12", "x", "-1", "13.5"])
def test_refuses_a_round_before_13(tmp_path: Path, round_arg: str, script: str) -> None:
    result = subprocess.run(["bash", str(SCRIPTS / script), round_arg], capture_output=True, text=True, timeout=60,
                            cwd=tmp_path)
    assert result.returncode == 2
    assert "round must be an integer >= 13" in result.stderr
    assert not any(tmp_path.iterdir())  # nothing made
