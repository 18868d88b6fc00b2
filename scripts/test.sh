#!/usr/bin/env bash
# Set up, then run the test suite. Extra arguments go to pytest; with test paths among them
# only those run (./scripts/test.sh test/ros/test_failures.py), else the whole suite.
#   ./scripts/test.sh          everything (what CI runs): the tests without node processes on
#                              both cores, then the ROS tests one at a time
#   ./scripts/test.sh --fast   the inner loop: unit, command-line and scenario tests, no ROS
#                              node process started, nothing marked slow (under 3 minutes)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
args=()
for arg in "$@"; do
    if [[ "$arg" == --fast ]]; then
        args+=(-m "not ros and not slow" -n 2)     # no node processes: safe on both cores at once
    else
        args+=("$arg")
    fi
done
targets=("$root/test")
for arg in "${args[@]}"; do
    if [[ "$arg" != -* && -e "$arg" ]]; then
        targets=()
        break
    fi
done
cd "$root"
if [[ ${#args[@]} -eq 0 ]]; then
    # The whole suite in two sessions: the tests without node processes on both cores, then
    # the ROS tests one after the other (each starts up to 13 node processes on the machine's
    # cores: two at once would only slow each other). Both run; the first failure's code wins.
    status=0
    "$root/.venv/bin/python" -m pytest "${targets[@]}" -m "not ros" -n 2 || status=$?
    "$root/.venv/bin/python" -m pytest "${targets[@]}" -m ros || { [[ $status -ne 0 ]] || status=$?; }
    exit "$status"
fi
exec "$root/.venv/bin/python" -m pytest "${targets[@]}" "${args[@]}"
