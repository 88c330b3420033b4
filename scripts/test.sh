#!/usr/bin/env bash
# Set up the venv, build the package with colcon, and run the whole test suite.
#   PYTHON, VENV   as for scripts/setup.sh
#   extra arguments go to pytest
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export VENV="${VENV:-$repo/.venv}"
"$repo/scripts/setup.sh"
"$repo/scripts/build.sh"
cd "$repo"
exec "$VENV/bin/python" -m pytest "$@"
