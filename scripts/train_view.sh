#!/usr/bin/env bash
# The shipped weights given the view (session 15; CPU only; resumable: every step skips or resumes what exists).
# A single side view leaves each object's far side unseen, and a cloud alone does not say which side that is: this
# recipe gives every point of the occupancy encoder the viewing ray from the camera (ConvONetConfig.view_inputs; the
# new weights start at zero, so the fine-tune starts from the shipped network's exact function):
#   1. the data of scripts/train_round8.sh (rounds 8-9 from the shipped weights' posterior, the replay, the test
#      split; DATA_ONLY=1: generated or resumed there, nothing trained);
#   2. fine-tunes the shipped occupancy network (R = 64) with the viewing ray, $OCC_STEPS steps at $OCC_LR, 8 scenes a
#      step, on the rounds and the replay;
#   3. fine-tunes the six members from the shipped ones over it ($STEPS steps at $LR, shares $SHARES; RATIO_FLAGS
#      adds options, e.g. --view-inputs for the members' own view inputs, measured level in docs/training.md);
#   4. exports both with the shipped segmenter to $WEIGHTS, this script in the card.
#   scripts/train_view.sh   # writes runs/train_view/weights
# Environment overrides: DATA, RUNS, SHIPPED, WEIGHTS, WORKERS, OCC_STEPS, OCC_LR, STEPS, LR, SHARES, RATIO_FLAGS.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
DATA="${DATA:-data}"
RUNS="${RUNS:-runs/train_view}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
SHIPPED="${SHIPPED:-runs/weights/shipped_1217}"
OCC_STEPS="${OCC_STEPS:-2000}"
OCC_LR="${OCC_LR:-3e-4}"
STEPS="${STEPS:-1000}"
LR="${LR:-3e-4}"
SHARES="${SHARES:-0.4 0.3 0.3}"  # round8_sparse_top round9_packed_top replay_v2
# 1. the data (and the shipped weights out of git)
DATA="$DATA" SHIPPED="$SHIPPED" WORKERS="${WORKERS:-$(nproc)}" DATA_ONLY=1 \
  bash "$(dirname "${BASH_SOURCE[0]}")/train_round8.sh"
TRAIN=("$DATA/round8_sparse_top" "$DATA/round9_packed_top" "$DATA/replay_v2")
# 2. the occupancy network
[[ -f "$RUNS/occupancy_metrics.json" ]] || python -m bayesgrasp_core.train.occupancy --train "${TRAIN[@]}" \
  --test "$DATA/test_v2" --out "$RUNS" --init-from "$SHIPPED" --resolution 64 --learning-rate "$OCC_LR" \
  --batch-size 8 --steps "$OCC_STEPS" --view-inputs
# 3. the members
# shellcheck disable=SC2086
python -m bayesgrasp_core.train.ratio --train "${TRAIN[@]}" --train-shares $SHARES --test "$DATA/test_v2" \
  --out "$RUNS" --occupancy "$RUNS/occupancy.pt" --init-from "$SHIPPED" --members 6 --steps "$STEPS" \
  --learning-rate "$LR" ${RATIO_FLAGS:-}
# 4. the weights
[[ -f "$WEIGHTS/configs.json" ]] || python -m bayesgrasp_core.train.export --runs "$RUNS" --to "$WEIGHTS" \
  --members 6 --segmenter-from "$SHIPPED" --train-data "${TRAIN[@]}" --test-data "$DATA/test_v2" --recipe "$0"
echo "wrote $WEIGHTS"
