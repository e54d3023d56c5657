#!/usr/bin/env bash
# A round on the states the posterior's own clutter removal leaves (session 35; CPU only; resumable: every step skips
# or resumes what exists). scripts/train_onpolicy_round.sh labels $START's top candidates on fresh scenes only; the
# report's rounds make most of their grasps on scenes their earlier grasps emptied and disturbed, where the paper's
# MAP is weakest (docs/training.md, "Rolled-out scenes"). This recipe
#   1. generates rollout${R}_packed ($SCENES packed scenes of 5 objects, scene seeds 4,000,000 + 200,000 (R - 1)
#      onwards; the first round's sets are named rollout_packed and rollout_pile) and rollout${R}_pile ($PILE_SCENES
#      piles of 5, seeds 4,100,000 + 200,000 (R - 1) onwards): each scene first played by k ~ U{0..4} grasps of $START's
#      MAP under the benchmark's rules (datagen --rollout-grasps 4, sim_bridge/sim/rollout.py), then labelled as
#      train_onpolicy_round.sh's rounds are (60 % of the trials $START's own top-ranked candidates, views near the
#      benchmark's), and the test set where it is missing;
#   2. re-makes their object clouds under $START's U-Net (train.recloud, into DIR_unet);
#   3. fine-tunes $INIT's six members ($START's by default) over $INIT's occupancy network, $STEPS steps at $LR, the
#      two sets drawing $SHARES of the scenes;
#   4. exports them with $INIT's occupancy network and U-Net to $WEIGHTS, this script in the card;
#   5. averages each with the $INIT member it was fine-tuned from (train.combine --how soup, weight $ALPHA on the
#      fine-tuned one) into $SOUP.
# Round 1 starts from weights/candidates/onpolicy13_soup, round R > 1 from round R-1's soup (which must exist).
# Session 35's round 2 (docs/training.md, "Rolled-out scenes"): round 1's soup made the data, its fine-tuned members
# were fine-tuned again:  INIT=weights/candidates/rollout1_tuned scripts/train_rollout_round.sh 2
# MIN_GRASPS=M (> 0) draws k in M..4 instead (datagen --rollout-min-grasps; the data leans to a round's last objects):
# its sets and runs carry "_min$M" in their names and their scene seeds start 50,000 further on (fresh scenes).
# Session 38's MIN_GRASPS=3 round 2 did worse than its start on every scene state (docs/training.md, "Rollout
# round 2 on a round's last states"): not a recipe to reuse as it is.
#   scripts/train_rollout_round.sh [R]    # R = 1 by default; writes runs/train_rollout_round{,R}/{weights,soup}
# Environment overrides: DATA, RUNS, WEIGHTS, SOUP, START, INIT, MIN_GRASPS, WORKERS, SCENES, PILE_SCENES, STEPS, LR, SHARES, ALPHA,
# THREADS; DATA_ONLY=1 stops after step 2.
set -euo pipefail
# shellcheck disable=SC1091
ROUND="${1:-1}"
[[ "$ROUND" =~ ^[0-9]+$ && "$ROUND" -ge 1 ]] || { echo "round must be an integer >= 1, got '$ROUND'" >&2; exit 2; }
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
suffix() { [[ "$1" == 1 ]] || echo "$1"; }  # round 1's names carry no number
MIN_GRASPS="${MIN_GRASPS:-0}"
[[ "$MIN_GRASPS" =~ ^[0-4]$ ]] || { echo "MIN_GRASPS must be in 0..4, got '$MIN_GRASPS'" >&2; exit 2; }
LEAN=""; SEED_SHIFT=0
[[ "$MIN_GRASPS" == 0 ]] || { LEAN="_min$MIN_GRASPS"; SEED_SHIFT=50000; }
NAME="rollout$(suffix "$ROUND")$LEAN"
DATA="${DATA:-data}"
RUNS="${RUNS:-runs/train_rollout_round$(suffix "$ROUND")$LEAN}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
SOUP="${SOUP:-$RUNS/soup}"
ALPHA="${ALPHA:-0.5}"
if [[ "$ROUND" == 1 ]]; then START="${START:-weights/candidates/onpolicy13_soup}"
else START="${START:-runs/train_rollout_round$(suffix $((ROUND - 1)))/soup}"; fi
INIT="${INIT:-$START}"
WORKERS="${WORKERS:-$(OMP_NUM_THREADS= nproc)}"  # nproc alone obeys OMP_NUM_THREADS
SCENES="${SCENES:-600}"
PILE_SCENES="${PILE_SCENES:-300}"
STEPS="${STEPS:-1000}"
LR="${LR:-3e-4}"
SHARES="${SHARES:-0.65 0.35}"  # ${NAME}_packed ${NAME}_pile
THREADS="${THREADS:-$(OMP_NUM_THREADS= nproc)}"
for w in "$START" "$INIT"; do
  [[ -f "$w/configs.json" ]] || { echo "no weights at '$w' (no configs.json; START or INIT)" >&2; exit 2; }
done
TOP=posterior=0.6,informed=0.25,near_surface=0.1,uniform=0.05
gen() {  # a data set: gen NAME SCENES SEED OBJECTS [datagen options]; datagen resumes or skips what exists
  local name="$1" scenes="$2" seed="$3" objects="$4"; shift 4
  python -m sim_bridge.sim.datagen --out "$DATA/$name" --scenes "$scenes" --objects "$objects" --seed "$seed" \
    --workers "$WORKERS" "$@"
}
ROLL=(--num-objects 5 --polar-range 0.85 1.0472 --mix "$TOP" --posterior-weights "$START" --posterior-pick top
      --rollout-grasps 4 --rollout-min-grasps "$MIN_GRASPS")
gen "${NAME}_packed" "$SCENES" $((4000000 + 200000 * (ROUND - 1) + SEED_SHIFT)) train+procedural --scene-type packed \
  "${ROLL[@]}"
gen "${NAME}_pile" "$PILE_SCENES" $((4100000 + 200000 * (ROUND - 1) + SEED_SHIFT)) train+procedural --scene-type pile \
  "${ROLL[@]}"
gen test_v2 100 0 test
SOURCES=("${NAME}_packed" "${NAME}_pile")
TRAIN=()
for d in "${SOURCES[@]}" test_v2; do
  [[ -f "$DATA/${d}_unet/manifest.json" ]] || \
    python -m bayesgrasp_core.train.recloud --data "$DATA/$d" --weights "$START" --out "$DATA/${d}_unet"
  [[ "$d" == test_v2 ]] || TRAIN+=("$DATA/${d}_unet")
done
[[ "${DATA_ONLY:-0}" == 1 ]] && exit 0
# shellcheck disable=SC2086
python -m bayesgrasp_core.train.ratio --train "${TRAIN[@]}" --train-shares $SHARES --test "$DATA/test_v2_unet" \
  --out "$RUNS" --init-from "$INIT" --members 6 --steps "$STEPS" --learning-rate "$LR" --threads "$THREADS"
[[ -f "$WEIGHTS/configs.json" ]] || python -m bayesgrasp_core.train.export --runs "$RUNS" --to "$WEIGHTS" \
  --members 6 --segmenter-from "$INIT" --occupancy-from "$INIT" --train-data "${TRAIN[@]}" \
  --test-data "$DATA/test_v2_unet" --recipe "$0" \
  --note "rollout round $ROUND: the states START's own clutter removal leaves (scripts/train_rollout_round.sh $ROUND; \
MIN_GRASPS=$MIN_GRASPS)" \
  --note "data made by START=$START; fine-tuned from INIT=$INIT"
[[ -f "$SOUP/configs.json" ]] || python -m bayesgrasp_core.train.combine --base "$INIT" --tuned "$WEIGHTS" \
  --to "$SOUP" --how soup --alpha "$ALPHA"
echo "wrote $WEIGHTS and $SOUP"
