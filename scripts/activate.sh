# Sourced by the project's scripts: run the idempotent set-up, then enter its environment.
#   source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"      (sets ROOT to the repository root)
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$ROOT/scripts/setup.sh"
set +u
# shellcheck disable=SC1091
source "$ROOT/ros2_ws/setup_env.bash"
set -u
cd "$ROOT"
