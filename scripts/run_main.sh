#!/usr/bin/env bash
# The main job of the README: set up (idempotent), then run it.
# Today that is the seed paper's toy problem (NRE + geodesic HMC on S^1 and S^3, Appendix B), which prints the MMD
# table and writes runs/toy/{toy_results.json,toy_table.md,toy_posterior_S1.png}. The simulated cell replaces it
# once it exists. Arguments go to the job (e.g. --out DIR, --quick for a seconds-long smoke run).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$ROOT/scripts/setup.sh"
set +u
# shellcheck disable=SC1091
source "$ROOT/ros2_ws/setup_env.bash"
set -u
cd "$ROOT"
exec python -m bayesgrasp_core.toy.run "$@"
