#!/usr/bin/env bash
# The main job of the README: set up (idempotent), then run it.
# Today that is the seed paper's toy problem (NRE + geodesic HMC on S^1 and S^3, Appendix B), which prints the MMD
# table and writes runs/toy/{toy_results.json,toy_table.md,toy_posterior_S1.png}. The node-suite issue replaces it
# with the sim-in-the-loop cell (sim_bridge + the nodes). Arguments go to the job (e.g. --out DIR, --quick for a seconds-long smoke run).
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
exec python -m bayesgrasp_core.toy.run "$@"
