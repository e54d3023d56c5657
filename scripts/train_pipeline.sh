#!/usr/bin/env bash
# The whole learning pipeline, resumable step by step: data (train + test), segmentation, occupancy, ratio
# ensemble, export to the shipped weights directory. Each step skips or resumes what is already done.
#   scripts/train_pipeline.sh                   # session 2's weights, to runs/train/weights (scripts/train_scaled.sh
#                                               # starts from them; the shipped weights are train_scaled.sh's)
# Environment overrides: TRAIN_SCENES, TEST_SCENES, SEG_STEPS, OCC_STEPS, RATIO_STEPS, WORKERS, RUNS, WEIGHTS, DATA,
# TRAIN_OBJECTS, DATAGEN_ARGS. The default DATAGEN_ARGS reproduce the shipped weights' data (the original proposal,
# every trial a full dynamic trial, 64 per scene, no extra settling); the data engine's own defaults (fast labels,
# the proposal mix, 128 trials per scene) are what `DATAGEN_ARGS=" "` gives (docs/data_engine.md).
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
DATA="${DATA:-data}"
TRAIN_OBJECTS="${TRAIN_OBJECTS:-train}"
# shellcheck disable=SC2206
DATAGEN=(${DATAGEN_ARGS:---labels dynamic --mix near_surface=0.8,uniform=0.2 --grasps-per-scene 64 --settle-extra 0})
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
python -m sim_bridge.sim.datagen --out "$DATA/train" --scenes "$TRAIN_SCENES" --workers "$WORKERS" --seed 100000 \
  --objects "$TRAIN_OBJECTS" "${DATAGEN[@]}"
python -m sim_bridge.sim.datagen --out "$DATA/test" --scenes "$TEST_SCENES" --workers "$WORKERS" --seed 0 --objects test \
  "${DATAGEN[@]}"
python -m bayesgrasp_core.train.segmentation --train "$DATA/train" --test "$DATA/test" --out "$RUNS" --steps "$SEG_STEPS"
python -m bayesgrasp_core.train.occupancy --train "$DATA/train" --test "$DATA/test" --out "$RUNS" --steps "$OCC_STEPS"
python -m bayesgrasp_core.train.ratio --train "$DATA/train" --test "$DATA/test" --out "$RUNS" --occupancy "$RUNS/occupancy.pt" \
  --members 6 --steps "$RATIO_STEPS"
python -m bayesgrasp_core.train.export --runs "$RUNS" --to "$WEIGHTS" --members 6 --train-data "$DATA/train" \
  --test-data "$DATA/test"
