#!/usr/bin/env bash
# The test command of the README (and of .ci/run): set up (idempotent), then the whole suite, slow tests included.
#   scripts/run_tests.sh [pytest args...]      e.g. scripts/run_tests.sh -m "not slow" -x
# Discovery stays on loopback and the run gets a ROS_DOMAIN_ID of its own (override by exporting ROS_DOMAIN_ID).
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$((10 + $$ % 90))}"
echo "[tests] ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE ($BAYESGRASP_ROS_MODE)"
# pytest exits 5 when it collected no test: that is a failure here, as any non-zero code is.
exec python -m pytest "$@"
