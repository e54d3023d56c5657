#!/usr/bin/env bash
# Packed rounds 11, 12, ...: the previous round's members on that round's own packed mistakes (session 19; CPU only;
# resumable: every step skips or resumes what exists). Issue 11's third lever: each new ratio's MAP moves to where
# that ratio is optimistic, so the next round's data are the new MAP's own candidates. Round R
#   1. regenerates round R-1's weights where they are missing (round 10: scripts/train_round10.sh, its data and
#      training; a later round: this script for R-1) and generates round${R}_packed_top: $SCENES packed scenes of 5
#      objects seen from near the benchmark camera's polar angle, 60 % of each scene's trials round R-1's own
#      top-ranked candidates (its MAP first), scene seeds 1,600,000 + 100,000 (R - 11) onwards;
#   2. fine-tunes round R-1's six members over round 10's occupancy network (kept: session 18 found no train/test
#      gap in it), $STEPS steps at $LR, on rounds 8-10, the replay and every packed round 11..R; the newest round
#      draws 0.3 of the scenes, each earlier packed round 0.15, the others 0.2 0.2 0.15 0.15 (relative shares);
#   3. exports them with round 10's occupancy network and segmenter to $WEIGHTS, this script in the card.
# With DEPTH=1 the members also read the depth frame (train.ratio --depth-inputs; RatioConfig.depth_inputs): round R's
# data are still the plain round R-1's candidates (made, or regenerated, as above), and the members start from the
# depth chain's round R-1 (round 10's plain members for R = 11, the new channel at zero weight).
#   scripts/train_packed_round.sh [R]          # R = 11 by default; writes runs/train_round${R}/weights
#   DEPTH=1 scripts/train_packed_round.sh 11   # writes runs/train_round11_depth/weights
# Environment overrides: DATA, RUNS, WEIGHTS, WORKERS, SCENES, STEPS, LR, DEPTH; DATA_ONLY=1 stops after step 1;
# START (whose posterior makes round R's data; must exist: scripts/train_unet_round.sh passes its own chain's).
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
ROUND="${1:-11}"
[[ "$ROUND" =~ ^[0-9]+$ && "$ROUND" -ge 11 ]] || { echo "round must be an integer >= 11, got '$ROUND'" >&2; exit 2; }
DEPTH="${DEPTH:-0}"
DATA="${DATA:-data}"
SUFFIX=""; [[ "$DEPTH" == 1 ]] && SUFFIX="_depth"
RUNS="${RUNS:-runs/train_round$ROUND$SUFFIX}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
START="${START:-runs/train_round$((ROUND - 1))/weights}"  # whose posterior makes round R's data
BASE="runs/train_round10/weights"  # the occupancy network and the segmenter of every packed round
WORKERS="${WORKERS:-$(nproc)}"
SCENES="${SCENES:-600}"
STEPS="${STEPS:-1000}"
LR="${LR:-3e-4}"
HERE="$(dirname "${BASH_SOURCE[0]}")"
# 1. the data
if [[ ! -f "$START/configs.json" && "$START" != "runs/train_round$((ROUND - 1))/weights" ]]; then
  echo "no weights at START='$START' (no configs.json): only the default chain regenerates itself" >&2; exit 2
elif [[ ! -f "$START/configs.json" ]]; then
  if [[ "$ROUND" == 11 ]]; then DATA="$DATA" WORKERS="$WORKERS" bash "$HERE/train_round10.sh"
  else DATA="$DATA" WORKERS="$WORKERS" bash "$HERE/train_packed_round.sh" "$((ROUND - 1))"; fi
fi
DATA="$DATA" WORKERS="$WORKERS" DATA_ONLY=1 bash "$HERE/train_round10.sh"
python -m sim_bridge.sim.datagen --out "$DATA/round${ROUND}_packed_top" --scenes "$SCENES" --objects train+procedural \
  --scene-type packed --num-objects 5 --seed $((1600000 + 100000 * (ROUND - 11))) --workers "$WORKERS" \
  --polar-range 0.85 1.0472 --mix posterior=0.6,informed=0.25,near_surface=0.1,uniform=0.05 \
  --posterior-weights "$START" --posterior-pick top
[[ "${DATA_ONLY:-0}" == 1 ]] && exit 0
MEMBERS_FROM="$START"; DEPTH_ARGS=()
if [[ "$DEPTH" == 1 ]]; then
  DEPTH_ARGS=(--depth-inputs)
  if [[ "$ROUND" -gt 11 ]]; then
    MEMBERS_FROM="runs/train_round$((ROUND - 1))_depth/weights"
    [[ -f "$MEMBERS_FROM/configs.json" ]] || DATA="$DATA" WORKERS="$WORKERS" DEPTH=1 \
      bash "$HERE/train_packed_round.sh" "$((ROUND - 1))"
  fi
fi
TRAIN=("$DATA/round8_sparse_top" "$DATA/round9_packed_top" "$DATA/replay_v2" "$DATA/round10_pile_top")
SHARES=(0.2 0.2 0.15 0.15)
for ((r = 11; r < ROUND; r++)); do TRAIN+=("$DATA/round${r}_packed_top"); SHARES+=(0.15); done
TRAIN+=("$DATA/round${ROUND}_packed_top"); SHARES+=(0.3)
# 2. the members
python -m bayesgrasp_core.train.ratio --train "${TRAIN[@]}" --train-shares "${SHARES[@]}" --test "$DATA/test_v2" \
  --out "$RUNS" --init-from "$MEMBERS_FROM" --members 6 --steps "$STEPS" --learning-rate "$LR" "${DEPTH_ARGS[@]}"
# 3. the weights
[[ -f "$WEIGHTS/configs.json" ]] || python -m bayesgrasp_core.train.export --runs "$RUNS" --to "$WEIGHTS" \
  --members 6 --segmenter-from "$BASE" --occupancy-from "$BASE" --train-data "${TRAIN[@]}" \
  --test-data "$DATA/test_v2" --recipe "$0" --note "packed round $ROUND (DEPTH=$DEPTH scripts/train_packed_round.sh $ROUND)"
echo "wrote $WEIGHTS"
