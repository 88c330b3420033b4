#!/usr/bin/env bash
# Build the package with colcon into a workspace beside the sources, as a ROS user would:
# the result is install/imu_dcm_fusion/lib/imu_dcm_fusion/imu_dcm_fusion_node (what
# `ros2 run imu_dcm_fusion imu_dcm_fusion_node` executes) and install/setup.bash.
#   VENV       the venv made by scripts/setup.sh (default: .venv)
#   WORKSPACE  where build/, install/ and log/ go (default: the repository)
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${VENV:-$repo/.venv}"
workspace="${WORKSPACE:-$repo}"
# shellcheck disable=SC1091
source "$venv/bin/activate"
cd "$workspace"
colcon --log-base "$workspace/log" build --base-paths "$repo" \
  --build-base "$workspace/build" --install-base "$workspace/install" 1>&2
test -x "$workspace/install/imu_dcm_fusion/lib/imu_dcm_fusion/imu_dcm_fusion_node"
echo "built: $workspace/install (source $workspace/install/setup.bash)"
