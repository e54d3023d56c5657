#!/usr/bin/env bash
# The scaled-up recipe of issue 11 (CPU only; resumable: every step skips or resumes what exists):
#   1. data: the data engine's training set, 5,000 packed scenes x 128 trials (train_v2: 1,600 scenes, seed 100000;
#      train_v3: 3,400 scenes, seed 200000) of the training objects plus procedural shapes; the test set (test_v2:
#      100 scenes of the test objects, seed 0);
#   2. round 0: six ratio members with the gripper-frame grid (--crop-kind gripper) on train_v2 and the occupancy
#      network of OCC_FROM, exported;
#   3. round 1 (sequential, beyond the paper): fresh training scenes (seed 400000) whose trials are half drawn from
#      the round-0 model's posterior (the data engine's posterior proposal);
#   4. the occupancy network retrained on train_v2 (12,000 steps, the same architecture: R = 32, C = 16);
#   5. the ensemble of session 5: six members on train_v2 + train_v3 + round 1 over that occupancy network;
#   6. (session 8) that occupancy network fine-tuned on train_v2 + train_v3 (3,000 steps at batch 8 and learning rate
#      3e-4, then 9,000 more from there with a fresh optimiser), and the same six members over it: the final
#      ensemble, exported to $WEIGHTS with this script embedded in its model card: weights/default, shipped since
#      2026-12-16 (session 9). OCC_FINETUNE=0 stops at step 5 and exports that ensemble (shipped in sessions 5-8).
# The segmenter is SEG_FROM's and round 0's occupancy network OCC_FROM's: the session-2 weights, which
# scripts/train_pipeline.sh writes to runs/train/weights (the shipped segmenter is byte-identical to them, so SEG_FROM
# defaults to the shipped directory; the shipped occupancy network is step 6's, so OCC_FROM does not).
# OCC_RETRAIN=0 keeps OCC_FROM's network for the final ensemble too.
#   scripts/train_pipeline.sh                        # first, unless OCC_FROM names the session-2 weights elsewhere
#   scripts/train_scaled.sh                          # writes $WEIGHTS (default: runs/train_scaled/weights)
#   WEIGHTS=bayesgrasp_core/src/bayesgrasp_core/weights/default scripts/train_scaled.sh   # what ships
# Environment overrides: DATA, RUNS, WEIGHTS, WORKERS, RATIO_STEPS, ROUND_SCENES, SEG_FROM, OCC_FROM, OCC_RETRAIN,
# OCC_STEPS, OCC_FINETUNE.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
DATA="${DATA:-data}"
RUNS="${RUNS:-runs/train_scaled}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
SHIPPED=bayesgrasp_core/src/bayesgrasp_core/weights/default
WORKERS="${WORKERS:-$(nproc)}"
RATIO_STEPS="${RATIO_STEPS:-2000}"
OCC_STEPS="${OCC_STEPS:-12000}"
OCC_RETRAIN="${OCC_RETRAIN:-1}"
OCC_FINETUNE="${OCC_FINETUNE:-1}"
ROUND_SCENES="${ROUND_SCENES:-120}"
SEG_FROM="${SEG_FROM:-$SHIPPED}"
OCC_FROM="${OCC_FROM:-runs/train/weights}"
if [[ ! -f "$RUNS/round0/occupancy.pt" && ! -f "$OCC_FROM/occupancy.safetensors" ]]; then
  echo "train_scaled.sh: round 0 needs the session-2 occupancy network in OCC_FROM=$OCC_FROM" \
    "(run scripts/train_pipeline.sh first, or set OCC_FROM)" >&2
  exit 2
fi
TRAIN=("$DATA/train_v2" "$DATA/train_v3" "$DATA/round1")

# 1. data
python -m sim_bridge.sim.datagen --out "$DATA/train_v2" --scenes 1600 --objects train+procedural --seed 100000 \
  --workers "$WORKERS"
python -m sim_bridge.sim.datagen --out "$DATA/train_v3" --scenes 3400 --objects train+procedural --seed 200000 \
  --workers "$WORKERS"
python -m sim_bridge.sim.datagen --out "$DATA/test_v2" --scenes 100 --objects test --seed 0 --workers "$WORKERS"

# the occupancy checkpoint $2 (a training run's occupancy.pt) into $1, or OCC_FROM's network when $2 is empty
occupancy_into() {
  mkdir -p "$1"
  [[ -f "$1/occupancy.pt" ]] && return
  if [[ -n "$2" ]]; then
    cp "$2" "$1/occupancy.pt" && cp "${2%.pt}.config.json" "$1/occupancy.config.json"
    cp "$(dirname "$2")/occupancy_metrics.json" "$1/"
  else
    python -c "
import sys; from pathlib import Path
from sim_bridge.sim.scaling import occupancy_checkpoint
occupancy_checkpoint(Path(sys.argv[1]), Path(sys.argv[2]))" "$OCC_FROM" "$1"
  fi
}
# six gripper-grid members into $1 over occupancy $2 (see occupancy_into) on the data that follows, exported to
# $1/weights
ensemble() {
  local out="$1" occ="$2"; shift 2
  occupancy_into "$out" "$occ"
  python -m bayesgrasp_core.train.ratio --train "$@" --test "$DATA/test_v2" --out "$out" \
    --occupancy "$out/occupancy.pt" --members 6 --steps "$RATIO_STEPS" --hidden-dim 64 --crop-kind gripper
  [[ -f "$out/weights/configs.json" ]] || python -m bayesgrasp_core.train.export --runs "$out" --to "$out/weights" \
    --members 6 --segmenter-from "$SEG_FROM" --train-data "$@" --test-data "$DATA/test_v2" --recipe "$0"
}

# 2. round 0
ensemble "$RUNS/round0" "" "$DATA/train_v2"
# 3. round 1: the round-0 model's own proposals on fresh scenes
python -m sim_bridge.sim.datagen --out "$DATA/round1" --scenes "$ROUND_SCENES" --objects train+procedural \
  --seed 400000 --workers "$WORKERS" --mix posterior=0.5,informed=0.3,near_surface=0.1,uniform=0.1 \
  --posterior-weights "$RUNS/round0/weights"
# 4. the occupancy network on the data engine's scenes (OCC_RETRAIN=1), 5. the final ensemble
final_occ=""
if [[ "$OCC_RETRAIN" == 1 ]]; then
  python -m bayesgrasp_core.train.occupancy --train "$DATA/train_v2" --test "$DATA/test_v2" --out "$RUNS/occupancy" \
    --steps "$OCC_STEPS"
  final_occ="$RUNS/occupancy/occupancy.pt"
fi
ensemble "$RUNS/final" "$final_occ" "${TRAIN[@]}"
final="$RUNS/final"
# 6. the occupancy network fine-tuned on all the data engine's training scenes, and the ensemble over it
if [[ "$OCC_FINETUNE" == 1 ]]; then
  ft_from="${final_occ:-$RUNS/final/occupancy.pt}"
  python -m bayesgrasp_core.train.occupancy --train "$DATA/train_v2" "$DATA/train_v3" --test "$DATA/test_v2" \
    --out "$RUNS/occupancy_ft1" --init-from "$ft_from" --learning-rate 3e-4 --batch-size 8 --steps 3000
  python -m bayesgrasp_core.train.occupancy --train "$DATA/train_v2" "$DATA/train_v3" --test "$DATA/test_v2" \
    --out "$RUNS/occupancy_ft2" --init-from "$RUNS/occupancy_ft1/occupancy.pt" --learning-rate 3e-4 --batch-size 8 \
    --steps 9000
  ensemble "$RUNS/final_ft" "$RUNS/occupancy_ft2/occupancy.pt" "${TRAIN[@]}"
  final="$RUNS/final_ft"
fi
rm -rf "$WEIGHTS" && mkdir -p "$(dirname "$WEIGHTS")" && cp -r "$final/weights/." "$WEIGHTS/"
echo "wrote $WEIGHTS"
