#!/usr/bin/env bash
# The occupancy network on the clouds it serves too (session 23; CPU only; resumable: every step skips or resumes
# what exists). weights/candidates/round12_unet's members learned from the U-Net's clouds, but the occupancy network
# whose planes they read still learned from clouds of the simulator's mask. This
#   1. makes the U-Net's clouds of rounds 8-12, the replay and the test set where they are missing
#      (DATA_ONLY=1 scripts/train_unet_round.sh 13 would also make round 13: this takes scripts/train_unet_clouds.sh's
#      step 2, the same directories);
#   2. fine-tunes $START's occupancy network (with the viewing ray) $OCC_STEPS steps of 8 scenes at $OCC_LR on them
#      (drawn uniformly over the scenes: round 10's recipe), the occupancy labels the simulator's;
#   3. fine-tunes $START's six members over it, $STEPS steps at $LR, round 12's shares;
#   4. exports both with $START's U-Net to $WEIGHTS, this script in the card.
#   scripts/train_unet_occupancy.sh          # writes runs/train_unet_occupancy/weights
# Session 36 (docs/training.md, "Rolled-out scenes"): both networks of the rollout candidate on the rolled-out states
#   START=weights/candidates/rollout1_tuned SOURCES="rollout_packed rollout_pile rollout2_packed rollout2_pile" \
#   SHARES="0.33 0.17 0.33 0.17" RUNS=runs/rollout_occupancy scripts/train_unet_occupancy.sh
# (SOURCES: data sets whose U-Net clouds DATA/NAME_unet exist; only the default ones are regenerated when missing).
# Environment overrides: DATA, RUNS, START, WEIGHTS, SOURCES, SHARES, OCC_STEPS, OCC_LR, STEPS, LR, THREADS.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
DATA="${DATA:-data}"
RUNS="${RUNS:-runs/train_unet_occupancy}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
START="${START:-weights/candidates/round12_unet}"
OCC_STEPS="${OCC_STEPS:-1000}"
OCC_LR="${OCC_LR:-1e-4}"
STEPS="${STEPS:-1000}"
LR="${LR:-3e-4}"
THREADS="${THREADS:-$(nproc)}"
HERE="$(dirname "${BASH_SOURCE[0]}")"
DEFAULT_SOURCES="round8_sparse_top round9_packed_top replay_v2 round10_pile_top round11_packed_top round12_packed_top"
read -r -a SOURCES <<<"${SOURCES:-$DEFAULT_SOURCES}"
read -r -a SHARES <<<"${SHARES:-0.2 0.2 0.15 0.15 0.15 0.3}"
[[ ${#SOURCES[@]} == "${#SHARES[@]}" ]] || { echo "SOURCES and SHARES differ in length" >&2; exit 2; }
# 1. the U-Net's clouds (train_unet_clouds.sh regenerates the rounds' data where they are missing)
for d in "${SOURCES[@]}" test_v2; do
  [[ -f "$DATA/${d}_unet/manifest.json" ]] && continue
  [[ "${SOURCES[*]}" == "$DEFAULT_SOURCES" ]] || { echo "no U-Net clouds at $DATA/${d}_unet" >&2; exit 2; }
  DATA="$DATA" DATA_ONLY=1 bash "$HERE/train_unet_clouds.sh"; break
done
TRAIN=()
for d in "${SOURCES[@]}"; do TRAIN+=("$DATA/${d}_unet"); done
# 2. the occupancy network
[[ -f "$RUNS/occupancy_metrics.json" ]] || python -m bayesgrasp_core.train.occupancy --train "${TRAIN[@]}" \
  --test "$DATA/test_v2_unet" --out "$RUNS" --init-from "$START" --resolution 64 --learning-rate "$OCC_LR" \
  --batch-size 8 --steps "$OCC_STEPS" --view-inputs --threads "$THREADS"
# 3. the members
python -m bayesgrasp_core.train.ratio --train "${TRAIN[@]}" --train-shares "${SHARES[@]}" --test "$DATA/test_v2_unet" \
  --out "$RUNS" --occupancy "$RUNS/occupancy.pt" --init-from "$START" --members 6 --steps "$STEPS" \
  --learning-rate "$LR" --threads "$THREADS"
# 4. the weights
[[ -f "$WEIGHTS/configs.json" ]] || python -m bayesgrasp_core.train.export --runs "$RUNS" --to "$WEIGHTS" \
  --members 6 --segmenter-from "$START" --train-data "${TRAIN[@]}" --test-data "$DATA/test_v2_unet" --recipe "$0" \
  --note "$START's networks, both fine-tuned on the U-Net's clouds of ${SOURCES[*]} (scripts/train_unet_occupancy.sh)"
echo "wrote $WEIGHTS"
