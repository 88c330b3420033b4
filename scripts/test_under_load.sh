#!/usr/bin/env bash
# Run the test suite on a busy machine: CPU-bound processes (two by default) compete with it
# for the whole run, as on a shared CI host. A test that depends on how fast the machine is
# fails here.
#   LOAD_PROCESSES  how many CPU-bound processes to run beside the tests (default 2)
#   PYTHON, VENV    as for scripts/test.sh
#   arguments       go to pytest through scripts/test.sh; after a leading `--`, the rest is the
#                   command to run instead of scripts/test.sh (e.g. an existing venv's pytest)
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
processes="${LOAD_PROCESSES:-2}"
if ! [[ "$processes" =~ ^[0-9]+$ ]]; then
  echo "LOAD_PROCESSES must be a whole number, got '$processes'" >&2
  exit 2
fi

load_pids=()
stop_load() {
  local pid
  for pid in "${load_pids[@]}"; do
    kill "$pid" 2>/dev/null || true
  done
  for pid in "${load_pids[@]}"; do
    wait "$pid" 2>/dev/null || true
  done
}
trap stop_load EXIT
trap 'exit 130' INT TERM

for _ in $(seq 1 "$processes"); do
  # A shell busy loop: no interpreter or file needed, and it stops on SIGTERM.
  sh -c 'while :; do :; done' &
  load_pids+=("$!")
done
echo "under load: ${#load_pids[@]} CPU-bound process(es) (pids ${load_pids[*]:-none})" >&2

if [ "${1:-}" = "--" ]; then
  shift
  command=("$@")
else
  command=("$repo/scripts/test.sh" "$@")
fi
start_s=$SECONDS
status=0
"${command[@]}" || status=$?
echo "under load: finished in $((SECONDS - start_s)) s with exit code $status" >&2
exit "$status"
