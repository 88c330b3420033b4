#!/usr/bin/env bash
# The main job on its built-in default, no hardware needed: set up the venv, build with colcon,
# start the node on the emulated MPU6050 (source:=sim, +-90 deg swings about x, then y, then z)
# and print its orientation once a second while it runs.
#   PYTHON, VENV   as for scripts/setup.sh
#   SECONDS_TO_RUN how long to watch (default 30)
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export VENV="${VENV:-$repo/.venv}"
"$repo/scripts/setup.sh" >&2
"$repo/scripts/build.sh" >&2

# shellcheck disable=SC1091
source "$VENV/bin/activate"
set +u  # the generated setup scripts read unset variables
# shellcheck disable=SC1091
source "$repo/install/setup.bash"
set -u
# A domain of its own on this machine only, so the demo never talks to other ROS graphs.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$((RANDOM % 100 + 1))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

node="$repo/install/imu_dcm_fusion/lib/imu_dcm_fusion/imu_dcm_fusion_node"
offset='[2.5, -1.8, 1.2]'
echo "emulated MPU-6050: rests 5 s, then swings +-90 deg about x, y, z; its gyro reads a"
echo "zero-rate offset of $offset deg/s, which the calibration must find (roll, pitch, yaw in deg)"
"$node" --ros-args \
  --params-file "$repo/install/imu_dcm_fusion/share/imu_dcm_fusion/config/imu_dcm_fusion.yaml" \
  -p source:=sim -p "sim.gyro_offset_deg_s:=$offset" &
node_pid=$!
trap 'kill -INT "$node_pid" 2>/dev/null || true; wait "$node_pid" 2>/dev/null || true' EXIT
python "$repo/scripts/watch_orientation.py" --seconds "${SECONDS_TO_RUN:-30}"
