#!/usr/bin/env bash
# The view candidate's occupancy network fine-tuned by the grasp outcomes as well (session 16; CPU only; resumable:
# every step skips or resumes what exists). The paper trains the occupancy network on occupancy alone and the ratio
# over its frozen planes; here (bayesgrasp_core.train.joint) the planes also learn from the trials' outcomes:
#   1. the data of scripts/train_round8.sh (rounds 8-9 from the shipped weights' posterior, the replay, the test
#      split; DATA_ONLY=1: generated or resumed there, nothing trained);
#   2. from $START (the session-15 view candidate, committed), its occupancy network and first $HEADS members trained
#      together, $JOINT_STEPS steps of 8 scenes: the occupancy BCE + $RATIO_WEIGHT x the heads' NRE loss, learning
#      rates $JOINT_LR (network) and $HEAD_LR (heads);
#   3. the six members of $START fine-tuned over the new planes (frozen, as always): $STEPS steps at $LR, shares $SHARES;
#   4. exports both with $START's segmenter to $WEIGHTS, this script in the card.
#   scripts/train_joint.sh   # writes runs/train_joint/weights
# Environment overrides: DATA, RUNS, START, SHIPPED, WEIGHTS, WORKERS, HEADS, JOINT_STEPS, JOINT_LR, HEAD_LR,
# RATIO_WEIGHT, STEPS, LR, SHARES.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
DATA="${DATA:-data}"
RUNS="${RUNS:-runs/train_joint}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
START="${START:-weights/candidates/view_s15}"
HEADS="${HEADS:-2}"
JOINT_STEPS="${JOINT_STEPS:-2000}"
JOINT_LR="${JOINT_LR:-1e-4}"
HEAD_LR="${HEAD_LR:-3e-4}"
RATIO_WEIGHT="${RATIO_WEIGHT:-1.0}"
STEPS="${STEPS:-1000}"
LR="${LR:-3e-4}"
SHARES="${SHARES:-0.4 0.3 0.3}"  # round8_sparse_top round9_packed_top replay_v2
# 1. the data (and the shipped weights out of git, which the rounds' posterior proposal reads)
DATA="$DATA" SHIPPED="${SHIPPED:-runs/weights/shipped_1217}" WORKERS="${WORKERS:-$(nproc)}" DATA_ONLY=1 \
  bash "$(dirname "${BASH_SOURCE[0]}")/train_round8.sh"
TRAIN=("$DATA/round8_sparse_top" "$DATA/round9_packed_top" "$DATA/replay_v2")
# 2. the occupancy network, by both losses
# shellcheck disable=SC2086
[[ -f "$RUNS/occupancy_metrics.json" ]] || python -m bayesgrasp_core.train.joint --train "${TRAIN[@]}" \
  --train-shares $SHARES --test "$DATA/test_v2" --out "$RUNS" --init-from "$START" --heads "$HEADS" \
  --steps "$JOINT_STEPS" --learning-rate "$JOINT_LR" --head-learning-rate "$HEAD_LR" --ratio-weight "$RATIO_WEIGHT"
# 3. the members
# shellcheck disable=SC2086
python -m bayesgrasp_core.train.ratio --train "${TRAIN[@]}" --train-shares $SHARES --test "$DATA/test_v2" \
  --out "$RUNS" --occupancy "$RUNS/occupancy.pt" --init-from "$START" --members 6 --steps "$STEPS" \
  --learning-rate "$LR"
# 4. the weights
[[ -f "$WEIGHTS/configs.json" ]] || python -m bayesgrasp_core.train.export --runs "$RUNS" --to "$WEIGHTS" \
  --members 6 --segmenter-from "$START" --train-data "${TRAIN[@]}" --test-data "$DATA/test_v2" --recipe "$0"
echo "wrote $WEIGHTS"
