#!/usr/bin/env bash
# Set up, then run the paper scenario distributed (9 node processes) and print its summary;
# files go to out/paper/.
# Extra arguments go to run_formation.py (e.g. --controller pid, --set key=value).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
mkdir -p "$root/out/paper"
exec "$root/.venv/bin/python" "$root/scripts/run_formation.py" \
  --config "$root/config/paper.yaml" \
  --summary "$root/out/paper/summary.json" --trace "$root/out/paper/trace.npz" "$@"
