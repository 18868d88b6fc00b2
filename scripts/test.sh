#!/usr/bin/env bash
# Set up, then run the test suite. Extra arguments go to pytest; with test paths among them
# only those run (./scripts/test.sh test/ros/test_failures.py), else the whole suite.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
targets=("$root/test")
for arg in "$@"; do
    if [[ "$arg" != -* && -e "$arg" ]]; then
        targets=()
        break
    fi
done
cd "$root"
exec "$root/.venv/bin/python" -m pytest "${targets[@]}" "$@"
