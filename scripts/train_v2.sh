#!/usr/bin/env bash
# The scale-up recipe of issue 11 (CPU only, resumable: every step skips or resumes what exists): the ratio ensemble
# on the data engine's 204,800 trials. Its weights ship only once they beat the shipped ones on the development
# seeds (docs/training.md, "Scaling study"); until then the shipped weights remain scripts/train_pipeline.sh's.
#   scripts/train_v2.sh                      # writes $WEIGHTS (default: runs/train_v2/weights)
# Data: the data engine's set (fast labels, the proposal mix, 128 trials per scene) on the training objects plus
# procedural shapes; the test set on the test objects. The segmenter and the occupancy network are those of the
# shipped weights (scripts/train_pipeline.sh reproduces them; SEG_FROM / OCC_FROM may point at another weights
# directory); this recipe trains the six ratio members on the new data.
# Environment overrides: DATA, RUNS, WEIGHTS, WORKERS, SCENES, TEST_SCENES, RATIO_STEPS, SEG_FROM, OCC_FROM.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
DATA="${DATA:-data}"
RUNS="${RUNS:-runs/train_v2}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
SHIPPED=bayesgrasp_core/src/bayesgrasp_core/weights/default
WORKERS="${WORKERS:-$(nproc)}"
SCENES="${SCENES:-1600}"
TEST_SCENES="${TEST_SCENES:-100}"
RATIO_STEPS="${RATIO_STEPS:-2000}"
SEG_FROM="${SEG_FROM:-$SHIPPED}"
OCC_FROM="${OCC_FROM:-$SHIPPED}"
python -m sim_bridge.sim.datagen --out "$DATA/train_v2" --scenes "$SCENES" --objects train+procedural --seed 100000 \
  --workers "$WORKERS"
python -m sim_bridge.sim.datagen --out "$DATA/test_v2" --scenes "$TEST_SCENES" --objects test --seed 0 --workers "$WORKERS"
mkdir -p "$RUNS"
# the occupancy network of OCC_FROM as a training checkpoint (the ratio trains on its frozen planes)
[[ -f "$RUNS/occupancy.pt" ]] || python -c "
import sys; from pathlib import Path
from sim_bridge.sim.scaling import occupancy_checkpoint
occupancy_checkpoint(Path(sys.argv[1]), Path(sys.argv[2]))" "$OCC_FROM" "$RUNS"
python -m bayesgrasp_core.train.ratio --train "$DATA/train_v2" --test "$DATA/test_v2" --out "$RUNS" \
  --occupancy "$RUNS/occupancy.pt" --members 6 --steps "$RATIO_STEPS" --hidden-dim 64
tmp="$(mktemp -d)"
python -m bayesgrasp_core.train.export --runs "$RUNS" --to "$tmp" --members 6 --segmenter-from "$SEG_FROM" \
  --train-data "$DATA/train_v2" --test-data "$DATA/test_v2" --recipe scripts/train_v2.sh
rm -rf "$WEIGHTS" && mkdir -p "$(dirname "$WEIGHTS")" && mv "$tmp" "$WEIGHTS"
echo "wrote $WEIGHTS"
