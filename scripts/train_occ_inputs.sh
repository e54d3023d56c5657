#!/usr/bin/env bash
# The joint candidate's members given the occupancy network's probability at each gripper-grid point as well
# (session 17; CPU only; resumable: every step skips or resumes what exists). The failed grasps are mostly the hand
# colliding on its approach, which is the occupancy of the hand's swept volume; the members read the planes' features
# at the gripper grid, and here also what the occupancy decoder makes of them there (RatioConfig.occupancy_inputs):
#   1. the data and the joint candidate of scripts/train_joint.sh ($START; made there when it does not exist);
#   2. the six members of $START widened by the occupancy channel (its weights start at zero, so each starts as the
#      member it came from: train.ratio.widen_state) and fine-tuned over $START's frozen planes: $STEPS steps at $LR,
#      shares $SHARES;
#   3. exports them with $START's occupancy network and segmenter to $WEIGHTS, this script in the card.
#   scripts/train_occ_inputs.sh   # writes runs/train_occ_inputs/weights
# Environment overrides: DATA, RUNS, JOINT_RUNS (train_joint.sh's), START, WEIGHTS, STEPS, LR, SHARES.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
DATA="${DATA:-data}"
RUNS="${RUNS:-runs/train_occ_inputs}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
JOINT_RUNS="${JOINT_RUNS:-runs/train_joint}"
START="${START:-$JOINT_RUNS/weights}"
STEPS="${STEPS:-1000}"
LR="${LR:-3e-4}"
SHARES="${SHARES:-0.4 0.3 0.3}"  # round8_sparse_top round9_packed_top replay_v2
# 1. the data and the joint candidate
# (this script's own overrides stay out of train_joint.sh's)
[[ -f "$START/configs.json" ]] || env -u STEPS -u LR -u SHARES DATA="$DATA" RUNS="$JOINT_RUNS" WEIGHTS="$START" \
  bash "$(dirname "${BASH_SOURCE[0]}")/train_joint.sh"
TRAIN=("$DATA/round8_sparse_top" "$DATA/round9_packed_top" "$DATA/replay_v2")
# 2. the members, with the occupancy channel
# shellcheck disable=SC2086
python -m bayesgrasp_core.train.ratio --train "${TRAIN[@]}" --train-shares $SHARES --test "$DATA/test_v2" \
  --out "$RUNS" --init-from "$START" --occupancy-inputs --members 6 --steps "$STEPS" --learning-rate "$LR"
# 3. the weights
[[ -f "$WEIGHTS/configs.json" ]] || python -m bayesgrasp_core.train.export --runs "$RUNS" --to "$WEIGHTS" \
  --members 6 --segmenter-from "$START" --occupancy-from "$START" --train-data "${TRAIN[@]}" \
  --test-data "$DATA/test_v2" --recipe "$0"
echo "wrote $WEIGHTS"
