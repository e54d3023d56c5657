"""What a results directory records of how it was made, so that resuming it is sound (every benchmark run).

A run directory's ``run_config.json`` holds the harness settings (:func:`run_record`), the method and, for methods
that use the learned models, the weights' fingerprint (:meth:`bayesgrasp_core.posterior.GraspModels.fingerprint`).
:func:`check_run_config` refuses to resume a directory made with other settings or other weights.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

from bayesgrasp_core.posterior import GraspModels
from sim_bridge.sim.harness import HarnessConfig
from sim_bridge.sim.methods import MODEL_FREE_METHODS

__all__ = ["LATER_HARNESS_FIELDS", "WEIGHTS_KEY", "run_record", "check_run_config",
           "weights_record"]

WEIGHTS_KEY = "weights_fingerprint"
"""The run record's entry for the models' fingerprint (:meth:`GraspModels.fingerprint`)."""

LATER_HARNESS_FIELDS = {"camera_pose_W": None, "depth_encoding": "32FC1", "extra_view_azimuths_rad": ()}
"""HarnessConfig fields added after results were first recorded: left out of the record at these defaults, so a
directory made before them resumes."""


def run_record(cfg: HarnessConfig) -> dict:
    """The harness settings a results directory records (asdict, less LATER_HARNESS_FIELDS at their defaults)."""
    record = asdict(cfg)
    for key, default in LATER_HARNESS_FIELDS.items():
        if record[key] == default:
            del record[key]
    return record


def check_run_config(directory: Path, config: dict) -> None:
    """Resuming is only sound with the same settings: record them, refuse a directory made with others.

    ``WEIGHTS_KEY`` (the models' fingerprint) is compared when both records have it; a record from before it
    existed is accepted when everything else matches, and upgraded."""
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "run_config.json"
    text = json.dumps(config, indent=2, sort_keys=True, default=str)
    new = json.loads(text)
    if path.exists():
        old = json.loads(path.read_text())
        if WEIGHTS_KEY in old and WEIGHTS_KEY in new and old[WEIGHTS_KEY] != new[WEIGHTS_KEY]:
            raise ValueError(f"{directory} holds results made with other weights ({path}); use another --out or "
                             f"delete it")
        if {k: v for k, v in old.items() if k != WEIGHTS_KEY} != {k: v for k, v in new.items() if k != WEIGHTS_KEY}:
            raise ValueError(f"{directory} holds results made with other settings ({path}); use another --out or "
                             f"delete it")
    path.write_text(text)


def weights_record(method: str, models: GraspModels) -> dict:
    """The fingerprint entry of a method's run record (none for the methods that do not use the weights)."""
    return {} if method in MODEL_FREE_METHODS else {WEIGHTS_KEY: models.fingerprint()}
