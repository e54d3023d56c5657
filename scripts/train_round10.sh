#!/usr/bin/env bash
# Round 10: the view candidate on piles (session 16; CPU only; resumable: every step skips or resumes what exists).
# No training set before this round held a pile scene, yet the report's pile rows are half of the bar. This recipe
#   1. takes the data of scripts/train_round8.sh (DATA_ONLY=1: rounds 8-9, the replay, the test split) and generates
#      round10_pile_top: 600 pile scenes of 1-5 objects seen from near the benchmark camera's polar angle, 60 % of each
#      scene's trials $START's own top-ranked candidates (its MAP first: the model's own mistakes on piles);
#   2. fine-tunes $START's occupancy network (with the viewing ray) $OCC_STEPS steps of 8 scenes at $OCC_LR on the
#      rounds, the replay and the piles (drawn uniformly over the scenes);
#   3. fine-tunes $START's six members over it, $STEPS steps at $LR, shares $SHARES;
#   4. exports both with $START's segmenter to $WEIGHTS, this script in the card.
#   scripts/train_round10.sh   # writes runs/train_round10/weights
# Environment overrides: DATA, RUNS, START, SHIPPED, WEIGHTS, WORKERS, OCC_STEPS, OCC_LR, STEPS, LR, SHARES;
# DATA_ONLY=1 stops after step 1.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
DATA="${DATA:-data}"
RUNS="${RUNS:-runs/train_round10}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
START="${START:-weights/candidates/view_s15}"
WORKERS="${WORKERS:-$(nproc)}"
OCC_STEPS="${OCC_STEPS:-1000}"
OCC_LR="${OCC_LR:-1e-4}"
STEPS="${STEPS:-1000}"
LR="${LR:-3e-4}"
SHARES="${SHARES:-0.3 0.2 0.2 0.3}"  # round8_sparse_top round9_packed_top replay_v2 round10_pile_top
# 1. the data
DATA="$DATA" SHIPPED="${SHIPPED:-runs/weights/shipped_1217}" WORKERS="$WORKERS" DATA_ONLY=1 \
  bash "$(dirname "${BASH_SOURCE[0]}")/train_round8.sh"
python -m sim_bridge.sim.datagen --out "$DATA/round10_pile_top" --scenes 600 --objects train+procedural \
  --scene-type pile --num-objects 5 --min-objects 1 --seed 1500000 --workers "$WORKERS" --polar-range 0.85 1.0472 \
  --mix posterior=0.6,informed=0.25,near_surface=0.1,uniform=0.05 --posterior-weights "$START" --posterior-pick top
[[ "${DATA_ONLY:-0}" == 1 ]] && exit 0
TRAIN=("$DATA/round8_sparse_top" "$DATA/round9_packed_top" "$DATA/replay_v2" "$DATA/round10_pile_top")
# 2. the occupancy network
[[ -f "$RUNS/occupancy_metrics.json" ]] || python -m bayesgrasp_core.train.occupancy --train "${TRAIN[@]}" \
  --test "$DATA/test_v2" --out "$RUNS" --init-from "$START" --resolution 64 --learning-rate "$OCC_LR" \
  --batch-size 8 --steps "$OCC_STEPS" --view-inputs
# 3. the members
# shellcheck disable=SC2086
python -m bayesgrasp_core.train.ratio --train "${TRAIN[@]}" --train-shares $SHARES --test "$DATA/test_v2" \
  --out "$RUNS" --occupancy "$RUNS/occupancy.pt" --init-from "$START" --members 6 --steps "$STEPS" \
  --learning-rate "$LR"
# 4. the weights
[[ -f "$WEIGHTS/configs.json" ]] || python -m bayesgrasp_core.train.export --runs "$RUNS" --to "$WEIGHTS" \
  --members 6 --segmenter-from "$START" --train-data "${TRAIN[@]}" --test-data "$DATA/test_v2" --recipe "$0"
echo "wrote $WEIGHTS"
