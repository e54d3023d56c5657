#!/usr/bin/env bash
# Round R on the posterior's own data only (session 27; CPU only; resumable: every step skips or resumes what exists).
# scripts/train_unet_round.sh trains round R on every earlier round's data, which a fresh machine must first
# regenerate (rounds 8-12: about 3.5 hours of the 2 cores). This recipe needs none of them: $START's members already
# learned from those rounds, so round R fine-tunes them on what $START's own posterior gets wrong, beside the general
# replay. Round 13 starts from weights/candidates/round12_unet_occ (shipped
# 2026-12-24), a later round from this script's round R-1 soup (made first where missing). It
#   1. generates round${R}_packed_top exactly as scripts/train_unet_round.sh does (600 packed scenes of 5 objects, 60 %
#      of each scene's trials $START's own top-ranked candidates, scene seeds 1,600,000 + 100,000 (R - 11) onwards;
#      the full chain reuses it), round${R}_pile_top ($PILE_SCENES pile scenes of 1-5 objects, the same mix, scene
#      seeds 2,500,000 + 100,000 (R - 13) onwards), and the replay and the test set where they are missing
#      (scripts/train_round8.sh's replay_v2 and test_v2: the same commands);
#   2. re-makes their object clouds under $START's U-Net (train.recloud, into DIR_unet);
#   3. fine-tunes $START's six members over $START's occupancy network, $STEPS steps at $LR, the packed round, the
#      piles and the replay drawing $SHARES of the scenes;
#   4. exports them with $START's occupancy network and U-Net to $WEIGHTS, this script in the card;
#   5. averages each of them with the $START member it was fine-tuned from (train.combine --how soup, weight $ALPHA
#      on the fine-tuned one) into $SOUP: the candidate session 27 measured (weights/candidates/onpolicy13_soup).
#   scripts/train_onpolicy_round.sh [R]   # R = 13 by default; writes runs/train_onpolicy_round${R}/{weights,soup}
# Environment overrides: DATA, RUNS, WEIGHTS, SOUP, START, WORKERS, SCENES, PILE_SCENES, STEPS, LR, SHARES, ALPHA,
# THREADS; DATA_ONLY=1 stops after step 2.
set -euo pipefail
ROUND="${1:-13}"
[[ "$ROUND" =~ ^[0-9]+$ && "$ROUND" -ge 13 ]] || { echo "round must be an integer >= 13, got '$ROUND'" >&2; exit 2; }
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
DATA="${DATA:-data}"
RUNS="${RUNS:-runs/train_onpolicy_round$ROUND}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
SOUP="${SOUP:-$RUNS/soup}"
ALPHA="${ALPHA:-0.5}"
if [[ "$ROUND" == 13 ]]; then START="${START:-weights/candidates/round12_unet_occ}"  # the weights shipped 2026-12-24
else START="${START:-runs/train_onpolicy_round$((ROUND - 1))/soup}"; fi
WORKERS="${WORKERS:-$(nproc)}"
SCENES="${SCENES:-600}"
PILE_SCENES="${PILE_SCENES:-600}"
STEPS="${STEPS:-1000}"
LR="${LR:-3e-4}"
SHARES="${SHARES:-0.5 0.3 0.2}"  # round${R}_packed_top round${R}_pile_top replay_v2
THREADS="${THREADS:-$(nproc)}"
HERE="$(dirname "${BASH_SOURCE[0]}")"
if [[ ! -f "$START/configs.json" && "$START" == "runs/train_onpolicy_round$((ROUND - 1))/soup" ]]; then
  DATA="$DATA" WORKERS="$WORKERS" bash "$HERE/train_onpolicy_round.sh" "$((ROUND - 1))"  # the previous round first
fi
[[ -f "$START/configs.json" ]] || { echo "no weights at START='$START' (no configs.json)" >&2; exit 2; }
TOP=posterior=0.6,informed=0.25,near_surface=0.1,uniform=0.05
gen() {  # a data set: gen NAME SCENES SEED OBJECTS [datagen options]; datagen resumes or skips what exists
  local name="$1" scenes="$2" seed="$3" objects="$4"; shift 4
  python -m sim_bridge.sim.datagen --out "$DATA/$name" --scenes "$scenes" --objects "$objects" --seed "$seed" \
    --workers "$WORKERS" "$@"
}
# 1. the data
gen "round${ROUND}_packed_top" "$SCENES" $((1600000 + 100000 * (ROUND - 11))) train+procedural --scene-type packed \
  --num-objects 5 --polar-range 0.85 1.0472 --mix "$TOP" --posterior-weights "$START" --posterior-pick top
gen test_v2 100 0 test
gen "round${ROUND}_pile_top" "$PILE_SCENES" $((2500000 + 100000 * (ROUND - 13))) train+procedural --scene-type pile \
  --num-objects 5 --min-objects 1 --polar-range 0.85 1.0472 --mix "$TOP" --posterior-weights "$START" \
  --posterior-pick top
gen replay_v2 432 100000 train+procedural
# 2. the U-Net's clouds
SOURCES=("round${ROUND}_packed_top" "round${ROUND}_pile_top" replay_v2)
TRAIN=()
for d in "${SOURCES[@]}" test_v2; do
  [[ -f "$DATA/${d}_unet/manifest.json" ]] || \
    python -m bayesgrasp_core.train.recloud --data "$DATA/$d" --weights "$START" --out "$DATA/${d}_unet"
  [[ "$d" == test_v2 ]] || TRAIN+=("$DATA/${d}_unet")
done
[[ "${DATA_ONLY:-0}" == 1 ]] && exit 0
# 3. the members
# shellcheck disable=SC2086
python -m bayesgrasp_core.train.ratio --train "${TRAIN[@]}" --train-shares $SHARES --test "$DATA/test_v2_unet" \
  --out "$RUNS" --init-from "$START" --members 6 --steps "$STEPS" --learning-rate "$LR" --threads "$THREADS"
# 4. the weights
[[ -f "$WEIGHTS/configs.json" ]] || python -m bayesgrasp_core.train.export --runs "$RUNS" --to "$WEIGHTS" \
  --members 6 --segmenter-from "$START" --occupancy-from "$START" --train-data "${TRAIN[@]}" \
  --test-data "$DATA/test_v2_unet" --recipe "$0" \
  --note "round $ROUND on its posterior's own packed and pile candidates (scripts/train_onpolicy_round.sh $ROUND)" \
  --note "fine-tuned from START=$START"
# 5. the soup
[[ -f "$SOUP/configs.json" ]] || python -m bayesgrasp_core.train.combine --base "$START" --tuned "$WEIGHTS" \
  --to "$SOUP" --how soup --alpha "$ALPHA"
echo "wrote $WEIGHTS and $SOUP"
