"""scripts/train_unet_round.sh and train_onpolicy_round.sh refuse a round they do not make, and train_two_view.sh and
train_table_scale.sh weights or scene counts they cannot use, before they set anything up or run anything."""

import os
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


@pytest.mark.parametrize("script", ["train_two_view.sh", "train_table_scale.sh"])
@pytest.mark.parametrize("env", [{"START": "no/such/weights"}, {"SCENES": "0"}, {"PILE_SCENES": "many"}])
def test_the_fine_tune_recipes_refuse_what_they_cannot_use(tmp_path: Path, env: dict[str, str], script: str) -> None:
    result = subprocess.run(["bash", str(SCRIPTS / script)], capture_output=True, text=True, timeout=60,
                            cwd=tmp_path, env={**os.environ, "START": str(SCRIPTS.parent / "weights/candidates/rollout1_tuned"), **env})
    assert result.returncode == 2
    assert ("no weights at" if "START" in env else "SCENES must be") in result.stderr
    assert not any(tmp_path.iterdir())  # nothing made


def test_the_table_scale_recipe_refuses_negative_occupancy_steps(tmp_path: Path) -> None:
    result = subprocess.run(["bash", str(SCRIPTS / "train_table_scale.sh")], capture_output=True, text=True, timeout=60,
                            cwd=tmp_path, env={**os.environ, "OCC_STEPS": "-1",
                                               "START": str(SCRIPTS.parent / "weights/candidates/rollout1_tuned")})
    assert result.returncode == 2 and "OCC_STEPS must be" in result.stderr
    assert not any(tmp_path.iterdir())
