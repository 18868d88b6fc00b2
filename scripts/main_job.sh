#!/usr/bin/env bash
# The main job: set up, run the paper scenario distributed (9 node processes and a recorder),
# record it to an MCAP bag, analyse the bag into the metrics table and Figures 5-10.
# Files go to out/paper/run-<UTC time>/ (out/paper/latest points at the newest run).
# Extra arguments go to run_formation.py (e.g. --layout per-agent, --set key=value).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
run="$root/out/paper/run-$(date -u +%Y%m%d-%H%M%S)"
mkdir -p "$run"
ln -sfn "$run" "$root/out/paper/latest"
py="$root/.venv/bin/python"
status=0
"$py" "$root/scripts/run_formation.py" --config "$root/config/paper.yaml" \
  --record "$run/bag" --summary "$run/summary.json" --trace "$run/trace.npz" "$@" || status=$?
if [ -f "$run/bag/metadata.yaml" ]; then
  echo
  echo "== analysis of $run/bag"
  "$py" "$root/scripts/analyze_bag.py" "$run/bag" --out "$run/analysis"
fi
echo "main job: files in $run"
exit "$status"
