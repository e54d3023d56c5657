#!/usr/bin/env bash
# Packed rounds 13, 14, ...: the data engine's rounds on the clouds the cell serves (session 23; CPU only; resumable:
# every step skips or resumes what exists). Session 22 found that the members learn best from the U-Net's clouds of
# their own frames (weights/candidates/round12_unet: docs/training.md, "The occupancy gate, and what the segmentation
# costs"); this chain makes every round after round 12 so. Round R
#   1. takes round R-1's weights (R = 13: the committed weights/candidates/round12_unet, else
#      scripts/train_unet_clouds.sh remakes them; a later round: this script for R-1) and generates round
#      ${R}_packed_top from their posterior, as the packed rounds do (START=... DATA_ONLY=1
#      scripts/train_packed_round.sh R: 600 packed scenes, 60 % of the trials that posterior's top candidates, scene
#      seeds 1,600,000 + 100,000 (R - 11) onwards); rounds 8-12, the replay and the test set where they are missing;
#   2. re-makes every scene's object cloud under round R-1's U-Net (train.recloud, into DIR_unet beside each data
#      directory: the occupancy labels and the grasp trials stay);
#   3. fine-tunes round R-1's six members $STEPS steps at $LR on those clouds: round R draws 0.3 of the scenes, each
#      earlier packed round 0.15, rounds 8, 9, the replay and round 10's piles 0.2 0.2 0.15 0.15 (relative shares);
#   4. exports them with round R-1's occupancy network and U-Net to $WEIGHTS, this script in the card.
#   scripts/train_unet_round.sh [R]      # R = 13 by default; writes runs/train_unet_round${R}/weights
# Environment overrides: DATA, RUNS, WEIGHTS, WORKERS, SCENES, STEPS, LR, START (round 13's starting weights, e.g. the
# shipped round12_unet_occ); DATA_ONLY=1 stops after step 2.
set -euo pipefail
ROUND="${1:-13}"
[[ "$ROUND" =~ ^[0-9]+$ && "$ROUND" -ge 13 ]] || { echo "round must be an integer >= 13, got '$ROUND'" >&2; exit 2; }
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
DATA="${DATA:-data}"
RUNS="${RUNS:-runs/train_unet_round$ROUND}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
WORKERS="${WORKERS:-$(nproc)}"
SCENES="${SCENES:-600}"
STEPS="${STEPS:-1000}"
LR="${LR:-3e-4}"
HERE="$(dirname "${BASH_SOURCE[0]}")"
# 1. round R-1's weights, and the data
if [[ "$ROUND" == 13 ]]; then
  START="${START:-weights/candidates/round12_unet}"
  if [[ ! -f "$START/configs.json" ]]; then
    START=runs/train_unet_clouds/weights
    [[ -f "$START/configs.json" ]] || DATA="$DATA" WORKERS="$WORKERS" bash "$HERE/train_unet_clouds.sh"
  fi
else
  START="runs/train_unet_round$((ROUND - 1))/weights"
  [[ -f "$START/configs.json" ]] || DATA="$DATA" WORKERS="$WORKERS" bash "$HERE/train_unet_round.sh" "$((ROUND - 1))"
fi
SOURCES=(round8_sparse_top round9_packed_top replay_v2 round10_pile_top round11_packed_top round12_packed_top)
SHARES=(0.2 0.2 0.15 0.15 0.15 0.15)
for d in "${SOURCES[@]}" test_v2; do  # round 12's chain remakes these
  [[ -f "$DATA/$d/manifest.json" ]] || { DATA="$DATA" WORKERS="$WORKERS" DATA_ONLY=1 \
    bash "$HERE/train_packed_round.sh" 12; break; }
done
for ((r = 13; r < ROUND; r++)); do  # this chain's earlier rounds, each from its own round's weights
  SOURCES+=("round${r}_packed_top"); SHARES+=(0.15)
  [[ -f "$DATA/round${r}_packed_top/manifest.json" ]] || DATA="$DATA" WORKERS="$WORKERS" DATA_ONLY=1 \
    bash "$HERE/train_unet_round.sh" "$r"
done
SOURCES+=("round${ROUND}_packed_top"); SHARES+=(0.3)
START="$START" DATA="$DATA" WORKERS="$WORKERS" SCENES="$SCENES" DATA_ONLY=1 \
  bash "$HERE/train_packed_round.sh" "$ROUND"
# 2. the U-Net's clouds
TRAIN=()
for d in "${SOURCES[@]}" test_v2; do
  python -m bayesgrasp_core.train.recloud --data "$DATA/$d" --weights "$START" --out "$DATA/${d}_unet"
  [[ "$d" == test_v2 ]] || TRAIN+=("$DATA/${d}_unet")
done
[[ "${DATA_ONLY:-0}" == 1 ]] && exit 0
# 3. the members
python -m bayesgrasp_core.train.ratio --train "${TRAIN[@]}" --train-shares "${SHARES[@]}" --test "$DATA/test_v2_unet" \
  --out "$RUNS" --init-from "$START" --members 6 --steps "$STEPS" --learning-rate "$LR"
# 4. the weights
[[ -f "$WEIGHTS/configs.json" ]] || python -m bayesgrasp_core.train.export --runs "$RUNS" --to "$WEIGHTS" \
  --members 6 --segmenter-from "$START" --occupancy-from "$START" --train-data "${TRAIN[@]}" \
  --test-data "$DATA/test_v2_unet" --recipe "$0" \
  --note "packed round $ROUND on the U-Net's clouds (scripts/train_unet_round.sh $ROUND)"
echo "wrote $WEIGHTS"
