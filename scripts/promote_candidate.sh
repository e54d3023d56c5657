#!/usr/bin/env bash
# Promotes candidate weights to the served weights/default and re-measures every table of the served weights: the
# steps of docs/training.md, "Promoting a candidate", with their documented commands (CPU only; resumable: a finished
# step leaves OUT/promote/STEP.done and a later call skips it; the report and the benchmarks resume their runs).
#   1. refuses (exit 2, nothing made) unless WEIGHTS has configs.json, OUT/sim holds every method of the committed
#      report's simulation finished with WEIGHTS' fingerprint (sim_bridge.sim.report_progress: scripts/
#      report_candidate.sh WEIGHTS OUT ran to the end), and WEIGHTS is not weights/default byte for byte;
#   2. keeps weights/default as runs/weights/replaced_<its fingerprint> (the tables' reference), copies WEIGHTS over it;
#   3. approach_ranking; 4. the whole report on OUT, resumed, with the ROS sections; 5. the held-out shapes (earlier
#      rows kept, the replaced `full` relabelled); 6. report_progress beside the replaced report (the run records into
#      docs/report/sim_progress.tar.xz), OUT's report copied into docs/report (--render-only edits it in place, it
#      copies nothing), then --render-only --heldout; 7. the cell and cell_comparison, the replaced cell kept as a row;
#   8. the scaling row (the replaced row "previously shipped"); 9. plan_latency, the replaced weights as baseline;
#   10. the latency benchmark; 11. doc_tables. Left by hand: the prose, the model card, the commit.
#   scripts/promote_candidate.sh weights/candidates/round12_unet runs/report_round12_unet
# Environment overrides: WORKERS (nproc), SKIP (comma list of steps 3-11 by name), PLAN_ONLY=1 (print each step's
# commands, run and make nothing), TODAY (date +%F), REPLACED_SINCE (default: the date of the last commit of
# weights/default/configs.json), NAME (the new scaling row's words; basename WEIGHTS), RUNS (OUT/promote), REPLACED.
set -euo pipefail
[[ $# -eq 2 ]] || { echo "usage: $0 WEIGHTS OUT" >&2; exit 2; }
WEIGHTS="$1" OUT="$2" PLAN_ONLY="${PLAN_ONLY:-}" SKIP="${SKIP:-}"
STEPS=" approach_ranking report heldout report_docs cell scaling plan_latency latency doc_tables "
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
DEFAULT=bayesgrasp_core/src/bayesgrasp_core/weights/default
refuse() { echo "$0: $*" >&2; exit 2; }
for name in ${SKIP//,/ }; do [[ "$STEPS" == *" $name "* ]] || refuse "SKIP: no step '$name' (steps:$STEPS)"; done
[[ -f "$WEIGHTS/configs.json" ]] || refuse "no weights at '$WEIGHTS' (no configs.json)"
[[ -d "$OUT/sim" ]] || refuse "no '$OUT/sim': run scripts/report_candidate.sh $WEIGHTS $OUT to the end first"
WEIGHTS="$(cd "$WEIGHTS" && pwd)" OUT="$(cd "$OUT" && pwd)"  # both absolute: activate.sh moves to the root
STATE="$OUT/promote"
if [[ -f "$STATE/weights.done" ]]; then
  diff -rq "$WEIGHTS" "$ROOT/$DEFAULT" >/dev/null || refuse "weights/default is not $WEIGHTS: $STATE is of another"
elif diff -rq "$WEIGHTS" "$ROOT/$DEFAULT" >/dev/null; then
  refuse "$WEIGHTS is weights/default byte for byte already: nothing to promote"
fi
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
WORKERS="${WORKERS:-$(nproc)}" TODAY="${TODAY:-$(date +%F)}" NAME="${NAME:-$(basename "$WEIGHTS")}"
[[ ! -f "$STATE/replaced" ]] || { read -r KEPT; read -r SINCE; } <"$STATE/replaced"  # step 2's record
REPLACED_SINCE="${REPLACED_SINCE:-${SINCE:-$(git log -1 --format=%cs -- "$DEFAULT/configs.json")}}"
RUNS="${RUNS:-$STATE}"
step() {  # step N NAME WHAT: says what step N does; false when it is skipped or done already
  if [[ ",$SKIP," == *",$2,"* ]]; then echo "[promote] step $1: $2: skipped (SKIP)"; return 1; fi
  if [[ -f "$STATE/$2.done" ]]; then echo "[promote] step $1: $2: done already ($STATE/$2.done)"; return 1; fi
  echo "[promote] step $1: $2: $3"
}
run() { printf '  $'; printf ' %q' "$@"; echo; [[ -n "$PLAN_ONLY" ]] || "$@"; }
finished() { [[ -n "$PLAN_ONLY" ]] || touch "$STATE/$1.done"; }

echo "[promote] step 1: check: $OUT/sim against docs/report/report.json, the fingerprint of $WEIGHTS"
FPS="$(python - "$WEIGHTS" "$OUT/sim" "$DEFAULT" <<'PY'
import json, sys
from pathlib import Path
from bayesgrasp_core.posterior import GraspModels
from sim_bridge.sim.report_progress import progress
weights, sim, default = map(Path, sys.argv[1:])
try:
    p = progress(sim, json.loads(Path("docs/report/report.json").read_text()))
except (ValueError, KeyError) as err:
    sys.exit(f"{sim}: not the committed report's simulation ({err})")
if p["running"]:
    sys.exit(f"{sim}: the candidate report has not finished (rounds done): " + ", ".join(
        f"{r['scene_type']} {r['method']} ({r['rounds_done']})" for r in p["running"])
        + "; run scripts/report_candidate.sh WEIGHTS OUT to the end first")
fingerprint = GraspModels.load(weights).fingerprint()
if p["weights_fingerprint"] != fingerprint:
    sys.exit(f"{sim}: its runs are of the weights {p['weights_fingerprint']}, not {weights} ({fingerprint})")
print("fingerprints", fingerprint, GraspModels.load(default).fingerprint())
PY
)" || refuse "step 1: refused (the reason above)"
read -r _ FP DEFAULT_FP < <(grep '^fingerprints ' <<<"$FPS")
echo "[promote]   $NAME ${FP:0:12}..., weights/default ${DEFAULT_FP:0:12}..., replaced since $REPLACED_SINCE"
[[ -n "$PLAN_ONLY" ]] || mkdir -p "$STATE"

if [[ -f "$STATE/weights.done" ]]; then
  REPLACED="$KEPT"; echo "[promote] step 2: weights: done already (the replaced weights in $REPLACED)"
else
  REPLACED="${REPLACED:-$ROOT/runs/weights/replaced_${DEFAULT_FP:0:12}}"
  echo "[promote] step 2: weights: keep weights/default as $REPLACED, then copy $WEIGHTS over it"
  run mkdir -p "$(dirname "$REPLACED")"
  [[ -e "$REPLACED" ]] || run cp -a "$DEFAULT" "$REPLACED"
  run rm -rf "$DEFAULT"
  run cp -a "$WEIGHTS" "$DEFAULT"
  [[ -n "$PLAN_ONLY" ]] || { diff -rq "$WEIGHTS" "$DEFAULT" && printf '%s\n' "$REPLACED" "$REPLACED_SINCE" \
    >"$STATE/replaced"; }
  finished weights
fi

if step 3 approach_ranking "the MAP and the lambdas' first grasps on the new default (400 development scenes)"; then
  run python -m sim_bridge.sim.approach_ranking --rounds 400 --seed 30000 --weights 10 100 1000 \
    --map-only-weights 100 --sample-counts 32 96 --model "$DEFAULT" --runs "$RUNS/approach_ranking"
  finished approach_ranking
fi
if step 4 report "the whole report on $OUT, resumed, with the ROS sections"; then
  run ros2 run sim_bridge report --out "$OUT" --seed 20000 --workers "$WORKERS" \
    --reliability docs/benchmarks/reliability.json
  finished report
fi
if step 5 heldout "the held-out shapes on the new default, the earlier rows carried over"; then
  TEXT="$(python - "$REPLACED_SINCE" "$TODAY" <<'PY'
import json, sys
for label in json.load(open("docs/benchmarks/heldout.json"))["rows"]:
    print(label, f"full, weights shipped {sys.argv[1]} to {sys.argv[2]}" if label == "full" else label, sep="\n")
PY
  )"
  mapfile -t HELD <<<"$TEXT"
  KEEP=()
  for ((i = 0; i + 1 < ${#HELD[@]}; i += 2)); do KEEP+=(--keep "${HELD[i]}" "${HELD[i + 1]}"); done
  BENCH=(python -m sim_bridge.sim.benchmark --rounds 50 --methods full --pile-rounds 0 --efficiency-scenes 0
         --objects heldout --seed 5000 --workers "$WORKERS" --out "$RUNS/heldout")
  run "${BENCH[@]}"
  run python -m sim_bridge.sim.heldout_table --row full "$RUNS/heldout/packed/full" "${KEEP[@]}" \
    --weights "the weights shipped since $TODAY ($NAME) for \`full\`; earlier weights for their rows" \
    --command "${BENCH[*]} [weights shipped since $TODAY]; the earlier rows (heldout_table --keep) as in \
docs/benchmarks/heldout.json at commit $(git rev-parse --short HEAD)"
  finished heldout
fi
if step 6 report_docs "the report beside the one it replaces, then into docs/report with the held-out JSON"; then
  run python -m sim_bridge.sim.report_progress --sim "$OUT/sim" --report docs/report/report.json \
    --out docs/benchmarks/report_progress.json --archive docs/report/sim_progress.tar.xz
  run cp "$OUT"/{report.md,report.json,clutter_packed.png,clutter_pile.png,sample_efficiency.png,latency.png} \
    docs/report/
  run ros2 run sim_bridge report --render-only --out docs/report --heldout docs/benchmarks/heldout.json
  finished report_docs
fi
if step 7 cell "the cell (20 rounds) and cell_comparison in $RUNS, the replaced weights' cell kept as a row"; then
  run mkdir -p "$RUNS/cell"
  [[ -f "$RUNS/cell/replaced_summary.json" ]] || run python -c "import json, sys; json.dump(json.load(open(\
sys.argv[1]))['cell'], open(sys.argv[2], 'w'), indent=2)" docs/benchmarks/cell.json "$RUNS/cell/replaced_summary.json"
  [[ -f "$RUNS/cell/summary.json" ]] || run scripts/run_main.sh --rounds 20 --summary "$RUNS/cell/summary.json"
  run python -m sim_bridge.sim.cell_comparison --cell-summary "$RUNS/cell/summary.json" \
    --runs "$RUNS/cell_comparison" --out docs/benchmarks/cell.json \
    --other-cell "$RUNS/cell/replaced_summary.json" "weights shipped $REPLACED_SINCE to $TODAY"
  finished cell
fi
if step 8 scaling "the scaling table's row of the new default"; then
  TEXT="$(python - "$TODAY" <<'PY'
import json, re, sys
old = [r["run"] for r in json.load(open("docs/benchmarks/scaling.json"))["rows"] if r["run"].startswith("shipped:")]
print(old[-1], re.sub(r"\(since ([^)]*)\)$", rf"(\1 to {sys.argv[1]})", "previously " + old[-1]), sep="\n")
PY
  )"
  mapfile -t OLD <<<"$TEXT"
  run python -m sim_bridge.sim.scaling_rows --weights "$DEFAULT" "shipped: $NAME (since $TODAY)" \
    --relabel "${OLD[0]}" "${OLD[1]}" --out "$RUNS/scaling_rows" --png docs/benchmarks/scaling.png
  finished scaling
fi
if step 9 plan_latency "plan() per stage, the replaced weights as the baseline in the same run"; then
  run python -m bayesgrasp_core.benchmarks.plan_latency --threads 2 --baseline "$REPLACED" \
    --out docs/benchmarks/plan_latency.json
  finished plan_latency
fi
if step 10 latency "the grasp service's latency through ROS (docs/latency.md)"; then
  run python -m bayesgrasp_ros.bench_latency --out docs/benchmarks --logs "$RUNS/latency"
  finished latency
fi
if step 11 doc_tables "the docs' tables from their JSON"; then
  run python -m sim_bridge.doc_tables
fi
echo "[promote] ${PLAN_ONLY:+(PLAN_ONLY: nothing run) }done; left by hand: the prose, the model card, the commit"
