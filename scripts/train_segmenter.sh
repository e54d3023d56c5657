#!/usr/bin/env bash
# The U-Net fine-tuned on the rounds' frames (session 22; CPU only; resumable: the training resumes its checkpoint,
# the export is skipped when the weights exist). Issue 11: the posterior's models are trained on clouds of the
# simulator's object mask, but serve clouds of the U-Net's; `full` on the simulator's mask (the diagnostic
# `full_true_mask`) scores 11 points above `full` on development first grasps (docs/training.md, "What the
# segmentation costs"). The shipped U-Net saw 320 scenes for 1,500 steps. This
#   1. regenerates the data of rounds 8-12 and the replay where they are missing (DATA_ONLY=1
#      scripts/train_packed_round.sh 12: about 3.5 hours on a fresh machine);
#   2. fine-tunes $BASE's U-Net (same architecture: same latency) $STEPS steps at $LR on the frames and true masks of
#      rounds 8-12 and the replay (3,832 scenes of training objects and procedural shapes, from many viewpoints),
#      tested on data/test_v2 (the test objects);
#   3. exports it with $BASE's occupancy network and members to $WEIGHTS, this script in the card.
#   scripts/train_segmenter.sh               # writes runs/train_segmenter/weights
# Environment overrides: DATA, RUNS, WEIGHTS, BASE, STEPS, LR, WORKERS.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
DATA="${DATA:-data}"
RUNS="${RUNS:-runs/train_segmenter}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
BASE="${BASE:-weights/candidates/round12}"  # committed: its occupancy network and members are kept
STEPS="${STEPS:-4000}"
LR="${LR:-1e-3}"
WORKERS="${WORKERS:-$(nproc)}"
HERE="$(dirname "${BASH_SOURCE[0]}")"
TRAIN=("$DATA/round8_sparse_top" "$DATA/round9_packed_top" "$DATA/round10_pile_top" "$DATA/round11_packed_top"
       "$DATA/round12_packed_top" "$DATA/replay_v2")
# 1. the data
for d in "${TRAIN[@]}" "$DATA/test_v2"; do
  if [[ ! -f "$d/manifest.json" ]]; then
    DATA="$DATA" WORKERS="$WORKERS" DATA_ONLY=1 bash "$HERE/train_packed_round.sh" 12
    break
  fi
done
# 2. the U-Net
python -m bayesgrasp_core.train.segmentation --train "${TRAIN[@]}" --test "$DATA/test_v2" --out "$RUNS" \
  --steps "$STEPS" --learning-rate "$LR" --init-from "$BASE"
# 3. the weights
[[ -f "$WEIGHTS/configs.json" ]] || python -m bayesgrasp_core.train.export --runs "$RUNS" --to "$WEIGHTS" \
  --occupancy-from "$BASE" --ratio-from "$BASE" --train-data "${TRAIN[@]}" --test-data "$DATA/test_v2" \
  --recipe "$0" --note "the U-Net fine-tuned on rounds 8-12 and the replay (scripts/train_segmenter.sh); occupancy and members: $BASE"
echo "wrote $WEIGHTS"
