#!/usr/bin/env bash
# Both networks taught the clouds the served pipeline cuts since session 40 (CPU only; resumable: every step skips or
# resumes what exists). The shipped networks learnt from clouds whose frame's depth scale was left in (the noise model
# scales each frame by ~3 %); infer_node now undoes it from the table (bayesgrasp_core.depth_scale) and gains 9 points
# of success with those networks (docs/benchmarks.md, "A second camera"). This recipe
#   1. generates the data sets scripts/train_two_view.sh makes (${NAME}_packed, ${NAME}_pile: $START's rolled-out
#      scenes, and test_v2) where they are missing: datagen resumes or skips what exists;
#   2. re-makes their first camera's clouds under $START's U-Net with each frame's depth scale undone
#      (train.recloud --table-scale, into DIR_unet_ts);
#   3. fine-tunes $START's occupancy network on them ($OCC_STEPS steps of 8 scenes at $OCC_LR; OCC_STEPS=0 keeps
#      $START's), then $START's six members over it ($STEPS steps at $LR, the sets drawing $SHARES of the scenes);
#   4. exports them with $START's U-Net to $WEIGHTS, this script in the card;
#   5. averages each member with the $START member it was fine-tuned from (train.combine --how soup, weight $ALPHA
#      on the fine-tuned one) into $SOUP.
#   scripts/train_table_scale.sh    # writes runs/train_table_scale/{weights,soup}
# Environment overrides: DATA, RUNS, WEIGHTS, SOUP, ALPHA, START, NAME, WORKERS, SCENES, PILE_SCENES, OCC_STEPS,
# OCC_LR, STEPS, LR, SHARES, THREADS; DATA_ONLY=1 stops after step 2.
set -euo pipefail
DATA="${DATA:-data}"
RUNS="${RUNS:-runs/train_table_scale}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
SOUP="${SOUP:-$RUNS/soup}"
ALPHA="${ALPHA:-0.5}"
START="${START:-weights/candidates/rollout1_tuned}"
NAME="${NAME:-rollout3_2v}"
WORKERS="${WORKERS:-$(OMP_NUM_THREADS= nproc)}"  # nproc alone obeys OMP_NUM_THREADS
SCENES="${SCENES:-600}"
PILE_SCENES="${PILE_SCENES:-300}"
OCC_STEPS="${OCC_STEPS:-1000}"
OCC_LR="${OCC_LR:-1e-4}"
STEPS="${STEPS:-1000}"
LR="${LR:-3e-4}"
SHARES="${SHARES:-0.65 0.35}"  # packed, pile
THREADS="${THREADS:-$(OMP_NUM_THREADS= nproc)}"
[[ -f "$START/configs.json" ]] || { echo "no weights at '$START' (no configs.json)" >&2; exit 2; }
[[ "$SCENES" =~ ^[1-9][0-9]*$ && "$PILE_SCENES" =~ ^[1-9][0-9]*$ ]] || \
  { echo "SCENES and PILE_SCENES must be integers >= 1, got '$SCENES' and '$PILE_SCENES'" >&2; exit 2; }
[[ "$OCC_STEPS" =~ ^[0-9]+$ ]] || { echo "OCC_STEPS must be an integer >= 0, got '$OCC_STEPS'" >&2; exit 2; }
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
TOP=posterior=0.6,informed=0.25,near_surface=0.1,uniform=0.05
gen() {  # a data set: gen NAME SCENES SEED OBJECTS [datagen options]; datagen resumes or skips what exists
  local name="$1" scenes="$2" seed="$3" objects="$4"; shift 4
  python -m sim_bridge.sim.datagen --out "$DATA/$name" --scenes "$scenes" --objects "$objects" --seed "$seed" \
    --workers "$WORKERS" "$@"
}
ROLL=(--num-objects 5 --polar-range 0.85 1.0472 --mix "$TOP" --posterior-weights "$START" --posterior-pick top
      --rollout-grasps 4 --rollout-min-grasps 0 --extra-view-azimuths 3.141592653589793)  # train_two_view.sh's sets
gen "${NAME}_packed" "$SCENES" 4400000 train+procedural --scene-type packed "${ROLL[@]}"
gen "${NAME}_pile" "$PILE_SCENES" 4500000 train+procedural --scene-type pile "${ROLL[@]}"
gen test_v2 100 0 test
for d in "${NAME}_packed" "${NAME}_pile" test_v2; do
  [[ -f "$DATA/${d}_unet_ts/manifest.json" ]] || python -m bayesgrasp_core.train.recloud --data "$DATA/$d" \
    --weights "$START" --out "$DATA/${d}_unet_ts" --table-scale
done
[[ "${DATA_ONLY:-0}" == 1 ]] && exit 0
TRAIN=("$DATA/${NAME}_packed_unet_ts" "$DATA/${NAME}_pile_unet_ts")
TEST="$DATA/test_v2_unet_ts"
OCCUPANCY=(--occupancy "$RUNS/occupancy.pt")  # the members read the fine-tuned network ...
EXPORT_OCC=()
if [[ "$OCC_STEPS" == 0 ]]; then  # ... or $START's
  OCCUPANCY=()
  EXPORT_OCC=(--occupancy-from "$START")
elif [[ ! -f "$RUNS/occupancy_metrics.json" ]]; then
  python -m bayesgrasp_core.train.occupancy --train "${TRAIN[@]}" --test "$TEST" --out "$RUNS" --init-from "$START" \
    --resolution 64 --learning-rate "$OCC_LR" --batch-size 8 --steps "$OCC_STEPS" --view-inputs --threads "$THREADS"
fi
# shellcheck disable=SC2086
python -m bayesgrasp_core.train.ratio --train "${TRAIN[@]}" --train-shares $SHARES --test "$TEST" \
  --out "$RUNS" "${OCCUPANCY[@]}" --init-from "$START" --members 6 --steps "$STEPS" \
  --learning-rate "$LR" --threads "$THREADS"
[[ -f "$WEIGHTS/configs.json" ]] || python -m bayesgrasp_core.train.export --runs "$RUNS" --to "$WEIGHTS" \
  --members 6 --segmenter-from "$START" "${EXPORT_OCC[@]}" --train-data "${TRAIN[@]}" --test-data "$TEST" --recipe "$0" \
  --note "$START's networks fine-tuned on clouds with each frame's depth scale undone (scripts/train_table_scale.sh)"
[[ -f "$SOUP/configs.json" ]] || python -m bayesgrasp_core.train.combine --base "$START" --tuned "$WEIGHTS" \
  --to "$SOUP" --how soup --alpha "$ALPHA"
echo "wrote $WEIGHTS and $SOUP"
