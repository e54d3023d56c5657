#!/usr/bin/env bash
# Both networks taught a second camera (session 39; CPU only; resumable: every step skips or resumes what exists).
# The shipped networks learnt from one camera's clouds only, and on a cell with a second camera across the workspace
# they lose 9 points of success on the development packed rounds (docs/benchmarks.md, "A second camera"). This recipe
#   1. generates ${NAME}_packed ($SCENES packed scenes of 5, scene seeds 4,400,000-) and ${NAME}_pile ($PILE_SCENES
#      piles of 5, seeds 4,500,000-) as train_rollout_round.sh's rounds do (each scene played first by k ~ U{0..4} of
#      $START's MAP grasps, 60 % of the trials $START's top candidates), each frame with a second camera at the same
#      polar angle and the azimuth plus $AZIMUTH (datagen --extra-view-azimuths); and test_2v, the test split's 100
#      scenes with that camera too (its first frames are test_v2's);
#   2. re-makes every set's clouds under $START's U-Net twice: the first camera's (DIR_unet, --views first) and both
#      cameras' pooled, each point with its own camera's ray (DIR_unet2v, --views all);
#   3. fine-tunes $START's occupancy network on the four sets' clouds ($OCC_STEPS steps of 8 scenes at $OCC_LR), then
#      $START's six members over it ($STEPS steps at $LR, the sets drawing $SHARES of the scenes: the same scenes seen
#      by one camera and by two);
#   4. exports them with $START's U-Net to $WEIGHTS, this script in the card.
#   scripts/train_two_view.sh    # writes runs/train_two_view/weights
# Environment overrides: DATA, RUNS, WEIGHTS, START, NAME, AZIMUTH, WORKERS, SCENES, PILE_SCENES, OCC_STEPS, OCC_LR,
# STEPS, LR, SHARES, THREADS; DATA_ONLY=1 stops after step 2.
set -euo pipefail
DATA="${DATA:-data}"
RUNS="${RUNS:-runs/train_two_view}"
WEIGHTS="${WEIGHTS:-$RUNS/weights}"
START="${START:-weights/candidates/rollout1_tuned}"
NAME="${NAME:-rollout3_2v}"
AZIMUTH="${AZIMUTH:-3.141592653589793}"
WORKERS="${WORKERS:-$(OMP_NUM_THREADS= nproc)}"  # nproc alone obeys OMP_NUM_THREADS
SCENES="${SCENES:-600}"
PILE_SCENES="${PILE_SCENES:-300}"
OCC_STEPS="${OCC_STEPS:-1000}"
OCC_LR="${OCC_LR:-1e-4}"
STEPS="${STEPS:-1000}"
LR="${LR:-3e-4}"
SHARES="${SHARES:-0.325 0.175 0.325 0.175}"  # packed and pile pooled, packed and pile first camera
THREADS="${THREADS:-$(OMP_NUM_THREADS= nproc)}"
[[ -f "$START/configs.json" ]] || { echo "no weights at '$START' (no configs.json)" >&2; exit 2; }
[[ "$SCENES" =~ ^[1-9][0-9]*$ && "$PILE_SCENES" =~ ^[0-9]+$ ]] || \
  { echo "SCENES must be an integer >= 1 and PILE_SCENES >= 0, got '$SCENES' and '$PILE_SCENES'" >&2; exit 2; }
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
TOP=posterior=0.6,informed=0.25,near_surface=0.1,uniform=0.05
VIEWS=(--extra-view-azimuths "$AZIMUTH")
gen() {  # a data set: gen NAME SCENES SEED OBJECTS [datagen options]; datagen resumes or skips what exists
  local name="$1" scenes="$2" seed="$3" objects="$4"; shift 4
  python -m sim_bridge.sim.datagen --out "$DATA/$name" --scenes "$scenes" --objects "$objects" --seed "$seed" \
    --workers "$WORKERS" "$@"
}
ROLL=(--num-objects 5 --polar-range 0.85 1.0472 --mix "$TOP" --posterior-weights "$START" --posterior-pick top
      --rollout-grasps 4 --rollout-min-grasps 0 "${VIEWS[@]}")
gen "${NAME}_packed" "$SCENES" 4400000 train+procedural --scene-type packed "${ROLL[@]}"
gen "${NAME}_pile" "$PILE_SCENES" 4500000 train+procedural --scene-type pile "${ROLL[@]}"
gen test_2v 100 0 test "${VIEWS[@]}"
recloud() {  # recloud SET VIEWS SUFFIX
  [[ -f "$DATA/$1$3/manifest.json" ]] || \
    python -m bayesgrasp_core.train.recloud --data "$DATA/$1" --weights "$START" --out "$DATA/$1$3" --views "$2"
}
for d in "${NAME}_packed" "${NAME}_pile" test_2v; do
  recloud "$d" all _unet2v
  recloud "$d" first _unet
done
[[ "${DATA_ONLY:-0}" == 1 ]] && exit 0
TRAIN=("$DATA/${NAME}_packed_unet2v" "$DATA/${NAME}_pile_unet2v" "$DATA/${NAME}_packed_unet" "$DATA/${NAME}_pile_unet")
TEST="$DATA/test_2v_unet"  # the test split's first camera: the figures compare with the one-camera weights'
[[ -f "$RUNS/occupancy_metrics.json" ]] || python -m bayesgrasp_core.train.occupancy --train "${TRAIN[@]}" \
  --test "$TEST" --out "$RUNS" --init-from "$START" --resolution 64 --learning-rate "$OCC_LR" \
  --batch-size 8 --steps "$OCC_STEPS" --view-inputs --threads "$THREADS"
# shellcheck disable=SC2086
python -m bayesgrasp_core.train.ratio --train "${TRAIN[@]}" --train-shares $SHARES --test "$TEST" \
  --out "$RUNS" --occupancy "$RUNS/occupancy.pt" --init-from "$START" --members 6 --steps "$STEPS" \
  --learning-rate "$LR" --threads "$THREADS"
[[ -f "$WEIGHTS/configs.json" ]] || python -m bayesgrasp_core.train.export --runs "$RUNS" --to "$WEIGHTS" \
  --members 6 --segmenter-from "$START" --train-data "${TRAIN[@]}" --test-data "$TEST" --recipe "$0" \
  --note "$START's networks fine-tuned on one camera's and two cameras' clouds of the same scenes \
(scripts/train_two_view.sh; second camera at azimuth + $AZIMUTH rad)"
echo "wrote $WEIGHTS"
