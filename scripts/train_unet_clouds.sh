#!/usr/bin/env bash
# Round 12's members fine-tuned on the clouds they serve (session 22; CPU only; resumable: the re-clouding skips the
# shards it wrote, the training resumes its checkpoints, the export is skipped when the weights exist). Issue 11:
# every model learned from clouds of the simulator's object mask and serves clouds of the U-Net's; `full` on the
# simulator's mask scores 11 points above `full` (docs/training.md, "The occupancy gate, and what the segmentation
# costs"). This
#   1. regenerates the data of rounds 8-12 and the replay where they are missing (DATA_ONLY=1
#      scripts/train_packed_round.sh 12: about 3.5 hours on a fresh machine);
#   2. re-makes every scene's object cloud under $BASE's U-Net from the frame the shard keeps (train.recloud: the
#      occupancy labels and the grasp trials stay), into DIR_unet beside each data directory;
#   3. fine-tunes $BASE's six members $STEPS steps at $LR on those clouds (round 12's recipe and shares);
#   4. exports them with $BASE's occupancy network and U-Net to $WEIGHTS, this script in the card.
#   scripts/train_unet_clouds.sh            # writes runs/train_unet_clouds/weights
# Environment overrides: DATA, RUNS, WEIGHTS, BASE, STEPS, LR, WORKERS; DATA_ONLY=1 stops after step 2.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
DATA="${DATA:-data}"
RUNS="${RUNS:-runs/train_unet_clouds}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
BASE="${BASE:-weights/candidates/round12}"  # committed: its U-Net makes the clouds, its members are fine-tuned
STEPS="${STEPS:-1000}"
LR="${LR:-3e-4}"
WORKERS="${WORKERS:-$(nproc)}"
HERE="$(dirname "${BASH_SOURCE[0]}")"
SOURCES=(round8_sparse_top round9_packed_top replay_v2 round10_pile_top round11_packed_top round12_packed_top)
SHARES=(0.2 0.2 0.15 0.15 0.15 0.3)
# 1. the data
for d in "${SOURCES[@]}" test_v2; do
  if [[ ! -f "$DATA/$d/manifest.json" ]]; then
    DATA="$DATA" WORKERS="$WORKERS" DATA_ONLY=1 bash "$HERE/train_packed_round.sh" 12
    break
  fi
done
# 2. the U-Net's clouds
TRAIN=()
for d in "${SOURCES[@]}" test_v2; do
  python -m bayesgrasp_core.train.recloud --data "$DATA/$d" --weights "$BASE" --out "$DATA/${d}_unet"
  [[ "$d" == test_v2 ]] || TRAIN+=("$DATA/${d}_unet")
done
[[ "${DATA_ONLY:-0}" == 1 ]] && exit 0
# 3. the members
python -m bayesgrasp_core.train.ratio --train "${TRAIN[@]}" --train-shares "${SHARES[@]}" --test "$DATA/test_v2_unet" \
  --out "$RUNS" --init-from "$BASE" --members 6 --steps "$STEPS" --learning-rate "$LR"
# 4. the weights
[[ -f "$WEIGHTS/configs.json" ]] || python -m bayesgrasp_core.train.export --runs "$RUNS" --to "$WEIGHTS" \
  --members 6 --segmenter-from "$BASE" --occupancy-from "$BASE" --train-data "${TRAIN[@]}" \
  --test-data "$DATA/test_v2_unet" --recipe "$0" \
  --note "round 12's members fine-tuned on the U-Net's clouds of rounds 8-12 and the replay (scripts/train_unet_clouds.sh)"
echo "wrote $WEIGHTS"
