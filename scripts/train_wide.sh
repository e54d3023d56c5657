#!/usr/bin/env bash
# Capacity by a warm start (session 18; CPU only; resumable: every step skips or resumes what exists). Every
# occupancy fine-tune since session 15 has sat near IoU 0.53 however long it ran, and the network scores the same on
# its training scenes as on the test split (no gap to close). This recipe
#   1. takes round 10's data (scripts/train_round10.sh with DATA_ONLY=1: rounds 8-10, the replay, the test split) and
#      $OCC_SCENES occupancy-only scenes (one grasp trial each; the first shards of session 17's data/occ_scenes_v1
#      command, which seeds each scene by its index);
#   2. widens $START's planes $FACTOR-fold (python -m bayesgrasp_core.train.widen: the occupancy network's C channels
#      and its plane U-Net, and the members' inputs; the same function at step 0);
#   3. fine-tunes the wide occupancy network $OCC_STEPS steps of 8 scenes at $OCC_LR on all of it (round 10's
#      recipe, longer);
#   4. fine-tunes the six wide members over it, $STEPS steps at $LR, shares $SHARES (round 10's);
#   5. exports both with $START's segmenter to $WEIGHTS, this script in the card.
#   scripts/train_wide.sh   # writes runs/train_wide/weights
# Environment overrides: DATA, RUNS, START, SHIPPED, WEIGHTS, WORKERS, FACTOR, OCC_SCENES, OCC_STEPS, OCC_LR, STEPS,
# LR, SHARES.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
DATA="${DATA:-data}"
RUNS="${RUNS:-runs/train_wide}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
START="${START:-weights/candidates/view_s15}"
WORKERS="${WORKERS:-$(nproc)}"
FACTOR="${FACTOR:-2}"
OCC_SCENES="${OCC_SCENES:-2024}"
OCC_STEPS="${OCC_STEPS:-4000}"
OCC_LR="${OCC_LR:-1e-4}"
STEPS="${STEPS:-1000}"
LR="${LR:-3e-4}"
SHARES="${SHARES:-0.3 0.2 0.2 0.3}"  # round8_sparse_top round9_packed_top replay_v2 round10_pile_top
# 1. the data
DATA="$DATA" SHIPPED="${SHIPPED:-runs/weights/shipped_1217}" WORKERS="$WORKERS" START="$START" DATA_ONLY=1 \
  bash "$(dirname "${BASH_SOURCE[0]}")/train_round10.sh"
OCC="$DATA/occ_scenes_$OCC_SCENES"
python -m sim_bridge.sim.datagen --out "$OCC" --scenes "$OCC_SCENES" --grasps-per-scene 1 --objects train+procedural \
  --num-objects 5 --min-objects 1 --seed 9000000 --polar-range 0.7 1.0472 --workers "$WORKERS"
RATIO_TRAIN=("$DATA/round8_sparse_top" "$DATA/round9_packed_top" "$DATA/replay_v2" "$DATA/round10_pile_top")
# 2. the widened start
[[ -f "$RUNS/start/configs.json" ]] || python -m bayesgrasp_core.train.widen --from "$START" --to "$RUNS/start" \
  --factor "$FACTOR"
# 3. the occupancy network (at the widened start's C)
WIDE_C="$(python -c "import json, sys; print(json.load(open(sys.argv[1]))['occupancy']['feature_dim'])" \
  "$RUNS/start/configs.json")"
[[ -f "$RUNS/occupancy_metrics.json" ]] || python -m bayesgrasp_core.train.occupancy --train "${RATIO_TRAIN[@]}" \
  "$OCC" --test "$DATA/test_v2" --out "$RUNS" --init-from "$RUNS/start" --resolution 64 --feature-dim "$WIDE_C" \
  --learning-rate "$OCC_LR" --batch-size 8 --steps "$OCC_STEPS" --view-inputs
# 4. the members
# shellcheck disable=SC2086
python -m bayesgrasp_core.train.ratio --train "${RATIO_TRAIN[@]}" --train-shares $SHARES --test "$DATA/test_v2" \
  --out "$RUNS" --occupancy "$RUNS/occupancy.pt" --init-from "$RUNS/start" --members 6 --steps "$STEPS" \
  --learning-rate "$LR"
# 5. the weights
[[ -f "$WEIGHTS/configs.json" ]] || python -m bayesgrasp_core.train.export --runs "$RUNS" --to "$WEIGHTS" \
  --members 6 --segmenter-from "$START" --train-data "${RATIO_TRAIN[@]}" "$OCC" --test-data "$DATA/test_v2" \
  --recipe "$0"
echo "wrote $WEIGHTS"
