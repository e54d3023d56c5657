#!/usr/bin/env bash
# The committed report's simulation on candidate weights: the measurement that decides a promotion (session 20; CPU
# only; resumable: the report resumes its run records, and a later call with the same arguments goes on from them).
#   1. unless $OUT/sim holds them already, takes the model-free rows (random, heuristic, oracle: their rounds do not
#      depend on the weights, so their runs record no fingerprint) out of the committed report's run records
#      (docs/report/sim_progress.tar.xz): the same scenes and harness, so the report accepts and skips them;
#   2. runs the committed report's simulation (seed 20000, 200 packed and 100 pile rounds of every method, the sample
#      efficiency study) on $WEIGHTS, without the ROS sections (they serve weights/default, which a candidate is not
#      yet): about 2.3 hours of the 2 cores, so it may outlast a session;
#   3. tables every finished method beside the committed report's on the same scenes ($OUT/report_progress.json,
#      `python -m sim_bridge.doc_tables` renders it when copied to docs/benchmarks/) and packs the run records
#      ($OUT/sim_progress.tar.xz) so that another machine resumes from them:
#      mkdir -p OUT/sim && tar -xJf OUT/sim_progress.tar.xz -C OUT/sim, then this script again.
# Promoting the candidate afterwards (docs/training.md, "Promoting a candidate"): copy it to weights/default, then
# `ros2 run sim_bridge report --out $OUT --seed 20000 --workers 2 --reliability docs/benchmarks/reliability.json`
# resumes the whole simulation (the fingerprint is the same wherever the files lie) and adds the ROS sections.
#   scripts/report_candidate.sh weights/candidates/round12 runs/report_round12
# Environment overrides: WORKERS, SEED (the committed report's range by default; never a development range),
# REPORT_FLAGS (more report options; "--quick" checks this script in minutes, without the committed records).
set -euo pipefail
[[ $# -ge 1 && $# -le 2 ]] || { echo "usage: $0 WEIGHTS [OUT]" >&2; exit 2; }
WEIGHTS="$1"
OUT="${2:-runs/report_$(basename "$WEIGHTS")}"
[[ -f "$WEIGHTS/configs.json" ]] || { echo "no weights at '$WEIGHTS' (no configs.json)" >&2; exit 2; }
WEIGHTS="$(cd "$WEIGHTS" && pwd)"
mkdir -p "$OUT/sim" && OUT="$(cd "$OUT" && pwd)"  # both absolute: activate.sh moves to the repository root
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
WORKERS="${WORKERS:-$(nproc)}"
SEED="${SEED:-20000}"
COMMITTED=docs/report/sim_progress.tar.xz
# 1. the model-free rows from the committed report's run records (same scenes: only for the committed seed range)
REPORT_FLAGS="${REPORT_FLAGS:-}"
if [[ "$SEED" == 20000 && -z "$REPORT_FLAGS" && -f "$COMMITTED" ]]; then
  for scenes in packed pile; do
    for method in random heuristic oracle; do
      [[ -f "$OUT/sim/$scenes/$method/run_config.json" ]] && continue
      tar -xJf "$COMMITTED" -C "$OUT/sim" "$scenes/$method" && echo "[report_candidate] $scenes/$method from $COMMITTED"
    done
  done
fi
# 2. the simulation on the candidate
# shellcheck disable=SC2086
ros2 run sim_bridge report --out "$OUT" --seed "$SEED" --workers "$WORKERS" --weights "$WEIGHTS" --skip-ros \
  $REPORT_FLAGS
# 3. beside the committed report, and the run records packed
if [[ -n "$REPORT_FLAGS" ]]; then echo "wrote $OUT/report.json (with $REPORT_FLAGS: no table)"; exit 0; fi
python -m sim_bridge.sim.report_progress --sim "$OUT/sim" --out "$OUT/report_progress.json" \
  --archive "$OUT/sim_progress.tar.xz"
echo "wrote $OUT/report.json, $OUT/report_progress.json and $OUT/sim_progress.tar.xz"
