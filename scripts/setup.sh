#!/usr/bin/env bash
# bayesgrasp set-up: one venv with pinned packages, the colcon workspace built, one environment file written.
#
#   scripts/setup.sh            # idempotent; a second run takes seconds and reinstalls nothing
#
# Where it puts things (override with the environment variables):
#   BAYESGRASP_VENV   the venv                    default: $HOME/.venvs/bayesgrasp
#   env file          ros2_ws/setup_env.bash      source it to use the project (ros2 run, tests, tools)
#
# ROS 2 comes from one of two places:
#   * a regular Jazzy install that is already sourced (ROS_DISTRO=jazzy, e.g. /opt/ros/jazzy or the ros:jazzy image):
#     the venv is created with --system-site-packages on that Python and no ROS wheel is installed;
#   * otherwise the ros-jazzy-* wheels from PyPI (requirements/ros-jazzy-pypi.txt), with the two documented fixes
#     (the extra build packages are in that file; the wheels' CMake exports are rewritten below).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${BAYESGRASP_VENV:-$HOME/.venvs/bayesgrasp}"
WS="$ROOT/ros2_ws"
ENV_FILE="$WS/setup_env.bash"
LOG_DIR="$ROOT/.setup-logs"
mkdir -p "$LOG_DIR"

say() { printf '[setup] %s\n' "$*" >&2; }
die() { printf '[setup] ERROR: %s\n' "$*" >&2; exit 1; }

# Our own environment may be sourced already: never take the venv's Python as the base interpreter.
clean_path=""
IFS=':' read -r -a path_parts <<<"$PATH"
for part in "${path_parts[@]}"; do
  [[ "$part" == "$VENV/bin" || "$part" == "$ROOT/scripts/ros2_standin" ]] && continue
  clean_path="${clean_path:+$clean_path:}$part"
done
export PATH="$clean_path"
unset VIRTUAL_ENV PYTHONHOME

# ---------------------------------------------------------------------------------------------- which ROS
if [[ "${BAYESGRASP_ROS_MODE:-}" != "pypi-ros" && "${ROS_DISTRO:-}" == "jazzy" && -n "${AMENT_PREFIX_PATH:-}" ]] && python3 -c "import rclpy" 2>/dev/null; then
  MODE="system-ros"
  SYSTEM_ROS_PREFIX="${AMENT_PREFIX_PATH%%:*}"
  BASE_PYTHON="$(command -v python3)"
else
  if [[ -n "${ROS_DISTRO:-}" && "${ROS_DISTRO}" != "jazzy" && -z "${BAYESGRASP_ROS_MODE:-}" ]]; then
    die "a ROS 2 '$ROS_DISTRO' environment is sourced; bayesgrasp targets Jazzy. Open a clean shell or source Jazzy."
  fi
  MODE="pypi-ros"
  SYSTEM_ROS_PREFIX=""
  BASE_PYTHON="${BAYESGRASP_PYTHON:-$(command -v python3.11 || command -v python3)}"
  "$BASE_PYTHON" -c 'import sys; assert sys.version_info[:2] == (3, 11), sys.version' 2>/dev/null \
    || die "ROS 2 Jazzy wheels and the local torch 2.13.0 CPU wheel need CPython 3.11; set BAYESGRASP_PYTHON"
fi

# ------------------------------------------------------------------------------------------- venv + pins
REQS=("$ROOT/requirements/python.txt" "$ROOT/requirements/numpy-stack-$MODE.txt")
[[ "$MODE" == "pypi-ros" ]] && REQS+=("$ROOT/requirements/ros-jazzy-pypi.txt")
# Where the local torch 2.13.0 CPU wheel is absent (another machine, the Docker image), a CPU index avoids the
# multi-GB CUDA build: e.g. BAYESGRASP_TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu
TORCH_INDEX="${BAYESGRASP_TORCH_INDEX_URL:-}"
STAMP_WANT="$( { echo "$MODE $TORCH_INDEX $("$BASE_PYTHON" -c 'import sys; print(sys.version)')"; cat "${REQS[@]}"; } | sha256sum | cut -c1-16)"
STAMP_FILE="$VENV/.bayesgrasp-stamp"

if [[ -f "$STAMP_FILE" && "$(cat "$STAMP_FILE")" == "$STAMP_WANT" && -x "$VENV/bin/python" ]]; then
  say "venv up to date: $VENV ($MODE)"
else
  if [[ -d "$VENV" && ! -f "$STAMP_FILE" && -n "$(ls -A "$VENV" 2>/dev/null)" ]]; then
    die "$VENV exists but was not made by this script; remove it or set BAYESGRASP_VENV"
  fi
  say "creating venv $VENV ($MODE, $("$BASE_PYTHON" --version)); pip log: $LOG_DIR/pip.log"
  rm -rf "$VENV"
  mkdir -p "$(dirname "$VENV")"
  if [[ "$MODE" == "system-ros" ]]; then
    "$BASE_PYTHON" -m venv --system-site-packages "$VENV"
  else
    "$BASE_PYTHON" -m venv "$VENV"
  fi
  pip_args=(--disable-pip-version-check --no-input)
  for r in "${REQS[@]}"; do pip_args+=(-r "$r"); done
  start=$SECONDS
  if [[ -n "$TORCH_INDEX" ]]; then
    torch_pin="$(grep -E '^torch==' "$ROOT/requirements/python.txt")"
    "$VENV/bin/python" -m pip install --disable-pip-version-check --no-input --index-url "$TORCH_INDEX" "$torch_pin" \
      >"$LOG_DIR/pip-torch.log" 2>&1 || { tail -n 20 "$LOG_DIR/pip-torch.log" >&2; die "torch from $TORCH_INDEX failed"; }
  fi
  if ! "$VENV/bin/python" -m pip install "${pip_args[@]}" >"$LOG_DIR/pip.log" 2>&1; then
    tail -n 40 "$LOG_DIR/pip.log" >&2
    die "pip install failed (full log: $LOG_DIR/pip.log)"
  fi
  say "installed pinned packages in $((SECONDS - start)) s ($(du -sh "$VENV" | cut -f1))"
  if [[ "$MODE" == "pypi-ros" ]]; then
    # Fix 2 of the notes: the wheels' generator exports hard-code the wheel builder's include paths.
    py_inc="$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
    np_inc="$("$VENV/bin/python" -c 'import numpy; print(numpy.get_include())')"
    [[ -f "$py_inc/Python.h" ]] || die "Python headers not found at $py_inc (needed to build the interfaces)"
    n=0
    while IFS= read -r -d '' f; do
      sed -i -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include#$np_inc#g" \
             -e "s#/opt/python/cp311-cp311/include/python3.11#$py_inc#g" "$f"
      n=$((n + 1))
    done < <(find "$VENV/share" -name '*__rosidl_generator_pyExport.cmake' -print0)
    say "rewrote include paths in $n rosidl_generator_py CMake exports"
  fi
  echo "$STAMP_WANT" >"$STAMP_FILE"
fi

PY="$VENV/bin/python"

# ---------------------------------------------------------------------- bayesgrasp_core (editable, ROS-free)
core_link="$("$PY" -c 'import bayesgrasp_core, os; print(os.path.dirname(bayesgrasp_core.__file__))' 2>/dev/null || true)"
if [[ "$core_link" != "$ROOT/bayesgrasp_core/src/bayesgrasp_core" ]]; then
  say "installing bayesgrasp_core (editable) from $ROOT/bayesgrasp_core"
  "$PY" -m pip install --disable-pip-version-check --no-deps --no-build-isolation -e "$ROOT/bayesgrasp_core" \
    >"$LOG_DIR/pip-core.log" 2>&1 || { tail -n 30 "$LOG_DIR/pip-core.log" >&2; die "installing bayesgrasp_core failed"; }
fi

# ---------------------------------------------------------------------------------- environment file
ros2cli_available=0
if [[ "$MODE" == "system-ros" ]] && command -v ros2 >/dev/null && python3 -c "import ros2cli" 2>/dev/null; then
  ros2cli_available=1
fi
tmp_env="$(mktemp)"
{
  echo "# Generated by scripts/setup.sh: source this file to use bayesgrasp ($MODE)."
  echo "export BAYESGRASP_ROOT='$ROOT'"
  echo "export BAYESGRASP_VENV='$VENV'"
  echo "export BAYESGRASP_ROS_MODE='$MODE'"
  if [[ "$MODE" == "system-ros" ]]; then
    echo "source '$SYSTEM_ROS_PREFIX/setup.bash'"
  fi
  echo "export VIRTUAL_ENV='$VENV'"
  echo "export PATH='$VENV/bin':\"\$PATH\""
  if [[ "$MODE" == "pypi-ros" ]]; then
    echo "# The venv is the ROS install prefix (venv/share/<pkg>, venv/lib/*.so)."
    echo "export AMENT_PREFIX_PATH='$VENV'\${AMENT_PREFIX_PATH:+:\$AMENT_PREFIX_PATH}"
    echo "export ROS_DISTRO=jazzy"
    echo "export ROS_VERSION=2"
    echo "export ROS_PYTHON_VERSION=3"
  fi
  if [[ "$ros2cli_available" == 0 ]]; then
    echo "# No ros2cli here (no PyPI wheel exists): the project's stand-in provides 'ros2 run' only."
    echo "export PATH='$ROOT/scripts/ros2_standin':\"\$PATH\""
  fi
  echo "export RMW_IMPLEMENTATION=\${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
  echo "# Large depth images over Fast DDS: 16 MB shared-memory segments (bayesgrasp_ros/config/fastdds_large_messages.xml)."
  echo "export FASTRTPS_DEFAULT_PROFILES_FILE=\${FASTRTPS_DEFAULT_PROFILES_FILE:-'$ROOT/bayesgrasp_ros/config/fastdds_large_messages.xml'}"
  echo "# Discovery stays on loopback unless you widen it for a real multi-host cell."
  echo "export ROS_AUTOMATIC_DISCOVERY_RANGE=\${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
  echo "if [ -f '$WS/install/setup.bash' ]; then source '$WS/install/setup.bash'; fi"
} >"$tmp_env"
mv "$tmp_env" "$ENV_FILE"

# --------------------------------------------------------------------------------- colcon workspace
src_hash="$(cd "$ROOT" && find ros2_ws/src/ ros2_ws/pypi_only/ bayesgrasp_ros sim_bridge -type f \
  -not -path '*/__pycache__/*' -not -name '*.pyc' -print0 | sort -z | xargs -0 sha256sum | sha256sum | cut -c1-16)"
build_stamp="$WS/install/.bayesgrasp-build-stamp"
build_want="$src_hash $STAMP_WANT $VENV"
if [[ -f "$build_stamp" && "$(cat "$build_stamp")" == "$build_want" ]]; then
  say "workspace up to date: $WS/install"
else
  say "building the colcon workspace (log: $LOG_DIR/colcon.log)"
  start=$SECONDS
  (
    set +u
    # shellcheck disable=SC1090
    source "$ENV_FILE"
    cd "$WS"
    # ros2_ws/pypi_only holds what PyPI lacks (tf2_msgs' TFMessage, control_msgs' FollowJointTrajectory and
    # GripperCommand actions); a system ROS has the real packages
    skip=()
    if [[ "$MODE" == system-ros ]]; then skip=(--packages-ignore tf2_msgs control_msgs); fi
    "$VENV/bin/colcon" build --symlink-install --event-handlers console_direct- "${skip[@]}" \
      --cmake-args -DPython3_EXECUTABLE="$PY" -DBUILD_TESTING=OFF
  ) >"$LOG_DIR/colcon.log" 2>&1 || { tail -n 60 "$LOG_DIR/colcon.log" >&2; die "colcon build failed"; }
  echo "$build_want" >"$build_stamp"
  say "workspace built in $((SECONDS - start)) s"
fi
say "ready: source $ENV_FILE"
