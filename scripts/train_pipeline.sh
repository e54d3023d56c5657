#!/usr/bin/env bash
# The whole learning pipeline, resumable step by step: data (train + test), segmentation, occupancy, ratio
# ensemble, export to the shipped weights directory. Each step skips or resumes what is already done.
#   scripts/train_pipeline.sh                   # the configuration of the shipped weights (see the model card)
# Environment overrides: TRAIN_SCENES, TEST_SCENES, SEG_STEPS, OCC_STEPS, RATIO_STEPS, WORKERS, RUNS, WEIGHTS.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
TRAIN_SCENES="${TRAIN_SCENES:-320}"
TEST_SCENES="${TEST_SCENES:-40}"
SEG_STEPS="${SEG_STEPS:-1500}"
OCC_STEPS="${OCC_STEPS:-6000}"
RATIO_STEPS="${RATIO_STEPS:-3000}"
WORKERS="${WORKERS:-$(nproc)}"
RUNS="${RUNS:-runs/train}"
WEIGHTS="${WEIGHTS:-bayesgrasp_core/src/bayesgrasp_core/weights/default}"
python -m sim_bridge.sim.datagen --out data/train --scenes "$TRAIN_SCENES" --workers "$WORKERS" --seed 100000 --objects train
python -m sim_bridge.sim.datagen --out data/test --scenes "$TEST_SCENES" --workers "$WORKERS" --seed 0 --objects test
python -m bayesgrasp_core.train.segmentation --train data/train --test data/test --out "$RUNS" --steps "$SEG_STEPS"
python -m bayesgrasp_core.train.occupancy --train data/train --test data/test --out "$RUNS" --steps "$OCC_STEPS"
python -m bayesgrasp_core.train.ratio --train data/train --test data/test --out "$RUNS" --occupancy "$RUNS/occupancy.pt" \
  --members 6 --steps "$RATIO_STEPS"
python -m bayesgrasp_core.train.export --runs "$RUNS" --to "$WEIGHTS" --members 6
