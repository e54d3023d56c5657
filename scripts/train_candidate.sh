#!/usr/bin/env bash
# The weights shipped since 2026-12-17 (weights/default; session 11's candidate, promoted in session 12; CPU only;
# resumable: every step skips or resumes what exists). It
# builds on scripts/train_scaled.sh's outputs: data/train_v2, train_v3, test_v2 and round1, the session-5 ensemble
# ($SCALED/final/weights, the posterior of rounds 2-3) and the shipped occupancy network's checkpoint
# ($SCALED/occupancy_ft2/occupancy.pt); rounds 4, 5 and 7 draw from the weights shipped from 2026-12-16 to 2026-12-17 ($SHIPPED;
# taken out of commit 3ab4cce when it does not exist).
#   1. rounds 2-7 of the data engine (sequential rounds and the sets of sessions 6-11, docs/training.md):
#      round2 (120 scenes) and round3 (1,000): half their trials from the session-5 posterior; round4 (800): a quarter
#      the shipped MAP's own top-ranked grasps; round5_sparse (1,000 scenes of 1-3 objects, half from the shipped
#      posterior); round6_side (1,000 scenes seen from polar 0.85-1.047 rad, the benchmark camera's pi/3 at the edge);
#      round7_sparse_top (600 sparse scenes from that side, half the shipped MAP's own top grasps);
#   2. the occupancy network at plane resolution R = 64, warm-started from the shipped R = 32 network (its weights do
#      not depend on R), 9,000 steps on train_v2 + train_v3 + rounds 1-4 (session 10), then 6,000 more on train_v2 +
#      train_v3 + round6_side (session 11);
#   3. six gripper-grid ratio members over it on train_v2 + train_v3 + round1 + round5_sparse + round7_sparse_top
#      (shares 0.25 0.35 0.05 0.15 0.20 of the drawn scenes), exported to $WEIGHTS with this script in its card.
# One ratio process at a time: over R = 64 planes each holds ~9 GB of cached planes (two OOM on 24 GB).
#   WEIGHTS=runs/train_candidate/weights scripts/train_candidate.sh   # the default $WEIGHTS
# Environment overrides: DATA, RUNS, SCALED, SHIPPED, WEIGHTS, WORKERS.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
DATA="${DATA:-data}"
RUNS="${RUNS:-runs/train_candidate}"
SCALED="${SCALED:-runs/train_scaled}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
WORKERS="${WORKERS:-$(nproc)}"
SHIPPED="${SHIPPED:-runs/weights/shipped_1216}"
SHIPPED_COMMIT=3ab4cce  # the last commit whose weights/default are the weights shipped from 2026-12-16
if [[ ! -f "$SHIPPED/configs.json" ]]; then
  mkdir -p "$SHIPPED"
  git archive "$SHIPPED_COMMIT" bayesgrasp_core/src/bayesgrasp_core/weights/default \
    | tar -x -C "$SHIPPED" --strip-components=5
fi
SESSION5="$SCALED/final/weights"
for need in "$DATA/train_v2" "$DATA/train_v3" "$DATA/test_v2" "$DATA/round1" "$SESSION5/configs.json" \
            "$SCALED/occupancy_ft2/occupancy.pt"; do
  [[ -e "$need" ]] || { echo "missing $need: run scripts/train_scaled.sh first" >&2; exit 1; }
done
HALF=posterior=0.5,informed=0.3,near_surface=0.1,uniform=0.1
gen() {  # a data set: gen NAME SCENES SEED [datagen options]
  local name="$1" scenes="$2" seed="$3"; shift 3
  python -m sim_bridge.sim.datagen --out "$DATA/$name" --scenes "$scenes" --objects train+procedural --seed "$seed" \
    --workers "$WORKERS" "$@"
}
# 1. the rounds
gen round2 120 500000 --mix "$HALF" --posterior-weights "$SESSION5"
gen round3 1000 600000 --mix "$HALF" --posterior-weights "$SESSION5"
gen round4 800 700000 --mix posterior=0.25,informed=0.5,near_surface=0.15,uniform=0.1 --posterior-weights "$SHIPPED" \
  --posterior-pick top
gen round5_sparse 1000 800000 --num-objects 3 --min-objects 1 --mix "$HALF" --posterior-weights "$SHIPPED"
gen round6_side 1000 1100000 --polar-range 0.85 1.0472
gen round7_sparse_top 600 1200000 --num-objects 3 --min-objects 1 --polar-range 0.85 1.0472 --mix "$HALF" \
  --posterior-weights "$SHIPPED" --posterior-pick top
# 2. the occupancy network at R = 64
occ() {  # occ OUT INIT STEPS TRAIN...
  local out="$1" init="$2" steps="$3"; shift 3
  [[ -f "$out/occupancy_metrics.json" ]] || python -m bayesgrasp_core.train.occupancy --train "$@" \
    --test "$DATA/test_v2" --out "$out" --init-from "$init" --resolution 64 --learning-rate 3e-4 --batch-size 8 \
    --steps "$steps"
}
occ "$RUNS/occ_r64" "$SCALED/occupancy_ft2/occupancy.pt" 9000 "$DATA/train_v2" "$DATA/train_v3" "$DATA/round1" \
  "$DATA/round2" "$DATA/round3" "$DATA/round4"
final="$RUNS/final"
occ "$final" "$RUNS/occ_r64/occupancy.pt" 6000 "$DATA/train_v2" "$DATA/train_v3" "$DATA/round6_side"
# 3. the ensemble
TRAIN=("$DATA/train_v2" "$DATA/train_v3" "$DATA/round1" "$DATA/round5_sparse" "$DATA/round7_sparse_top")
python -m bayesgrasp_core.train.ratio --train "${TRAIN[@]}" --train-shares 0.25 0.35 0.05 0.15 0.20 \
  --test "$DATA/test_v2" --out "$final" --occupancy "$final/occupancy.pt" --members 6 --steps 2000 --hidden-dim 64 \
  --crop-kind gripper
[[ -f "$WEIGHTS/configs.json" ]] || python -m bayesgrasp_core.train.export --runs "$final" --to "$WEIGHTS" --members 6 \
  --segmenter-from "$SHIPPED" --train-data "${TRAIN[@]}" --test-data "$DATA/test_v2" --recipe "$0"
echo "wrote $WEIGHTS"
