#!/usr/bin/env bash
# Sequential rounds 8 and 9 on the weights shipped since 2026-12-17 (session 14; CPU only; resumable: every step skips
# or resumes what exists). Unlike scripts/train_candidate.sh it needs no earlier data set: it starts from the shipped
# weights ($SHIPPED, taken out of commit 01abdac when it does not exist) and
#   1. generates the rounds from their posterior, on fresh training scenes seen from near the benchmark camera's polar
#      angle (0.85-1.047 rad), 60 % of each scene's trials the shipped weights' own top-ranked candidates (the MAP
#      first, then the distinct gHMC samples by log posterior): round8_sparse_top (1,000 scenes of 1-3 objects, where
#      clutter removal loses most: docs/benchmarks.md, "Where a round loses") and round9_packed_top (600 scenes of 5),
#      beside a replay of the base set, replay_v2 (train_v2's first 432 packed scenes: the same seeds and data engine
#      mix; a directory of its own so that train_v2's 1,600 never enter it), and the test split;
#   2. fine-tunes the six members from the shipped ones over the shipped occupancy network (frozen, as always;
#      `train.ratio --init-from`), $STEPS steps at learning rate $LR with the shares $SHARES of the drawn scenes;
#   3. exports them with the shipped segmenter and occupancy network to $WEIGHTS, this script in its card.
#   WEIGHTS=runs/train_round8/weights scripts/train_round8.sh   # the default $WEIGHTS
# Environment overrides: DATA, RUNS, SHIPPED, WEIGHTS, WORKERS, STEPS, LR, SHARES; DATA_ONLY=1 stops after step 1.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
DATA="${DATA:-data}"
RUNS="${RUNS:-runs/train_round8}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
WORKERS="${WORKERS:-$(nproc)}"
SHIPPED="${SHIPPED:-runs/weights/shipped_1217}"
STEPS="${STEPS:-1000}"
LR="${LR:-3e-4}"
SHARES="${SHARES:-0.4 0.3 0.3}"  # round8_sparse_top round9_packed_top replay_v2
SHIPPED_COMMIT=01abdac  # a commit whose weights/default are the weights shipped since 2026-12-17 (f4e0ddb05c6e...)
if [[ ! -f "$SHIPPED/configs.json" ]]; then
  mkdir -p "$SHIPPED"
  git archive "$SHIPPED_COMMIT" bayesgrasp_core/src/bayesgrasp_core/weights/default \
    | tar -x -C "$SHIPPED" --strip-components=5
fi
TOP=posterior=0.6,informed=0.25,near_surface=0.1,uniform=0.05
gen() {  # a data set: gen NAME SCENES SEED OBJECTS [datagen options]
  local name="$1" scenes="$2" seed="$3" objects="$4"; shift 4
  python -m sim_bridge.sim.datagen --out "$DATA/$name" --scenes "$scenes" --objects "$objects" --seed "$seed" \
    --workers "$WORKERS" "$@"
}
# 1. the data
gen round8_sparse_top 1000 1300000 train+procedural --num-objects 3 --min-objects 1 --polar-range 0.85 1.0472 \
  --mix "$TOP" --posterior-weights "$SHIPPED" --posterior-pick top
gen test_v2 100 0 test
gen round9_packed_top 600 1400000 train+procedural --polar-range 0.85 1.0472 --mix "$TOP" \
  --posterior-weights "$SHIPPED" --posterior-pick top
gen replay_v2 432 100000 train+procedural
[[ "${DATA_ONLY:-0}" == 1 ]] && exit 0
# 2. the fine-tune
TRAIN=("$DATA/round8_sparse_top" "$DATA/round9_packed_top" "$DATA/replay_v2")
# shellcheck disable=SC2086
python -m bayesgrasp_core.train.ratio --train "${TRAIN[@]}" --train-shares $SHARES --test "$DATA/test_v2" \
  --out "$RUNS/final" --init-from "$SHIPPED" --members 6 --steps "$STEPS" --learning-rate "$LR"
# 3. the weights
[[ -f "$WEIGHTS/configs.json" ]] || python -m bayesgrasp_core.train.export --runs "$RUNS/final" --to "$WEIGHTS" \
  --members 6 --segmenter-from "$SHIPPED" --occupancy-from "$SHIPPED" --train-data "${TRAIN[@]}" \
  --test-data "$DATA/test_v2" --recipe "$0"
echo "wrote $WEIGHTS"
