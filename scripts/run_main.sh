#!/usr/bin/env bash
# The main job of the README: set up (idempotent), then the sim-in-the-loop cell on the shipped weights:
# sim_node + segmentation_node + infer_node + planner_node over ROS topics clear packed scenes of 5 test objects,
# printing every grasp and each round's success rate and percent cleared (node logs in ./cell_logs/).
# Arguments go to the cell (e.g. --rounds 10 --seed 0 --objects test --num-objects 5 --scene-type packed).
# The paper's toy problem (the previous main job) is `python -m bayesgrasp_core.toy.run`.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/activate.sh"
exec ros2 run bayesgrasp_ros cell --rounds 5 "$@"
