#!/usr/bin/env bash
# The main job on its built-in default, no hardware needed: set up, simulate an MPU6050
# trial with +-90 deg swings, and compare the paper's four estimators on it.
#   PYTHON, VENV   as for scripts/setup.sh
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export VENV="${VENV:-$repo/.venv}"
"$repo/scripts/setup.sh" >&2
trial="$(mktemp -d)/swings.csv.gz"
cd "$repo"
"$VENV/bin/python" -m imu_dcm_fusion simulate "$trial" --motion swings
"$VENV/bin/python" -m imu_dcm_fusion evaluate "$trial" --estimator all
