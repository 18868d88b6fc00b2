#!/usr/bin/env bash
# Set up quav-ftc in ./.venv: pinned dependencies and the four packages (editable).
# Idempotent and quick when nothing changed. Usage: scripts/setup.sh
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
python="${PYTHON:-python3}"
stamp_src=$(cat "$root/requirements.txt" "$root"/src/*/setup.py | sha256sum | cut -d' ' -f1)
if [ -f "$venv/.quav-stamp" ] && [ "$(cat "$venv/.quav-stamp")" = "$stamp_src" ]; then
  exit 0
fi
echo "setup: creating $venv and installing pinned dependencies (about a minute)" >&2
"$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade pip 2>&1 | grep -v '^WARNING: Location' >&2 || true
"$venv/bin/python" -m pip install --quiet -r "$root/requirements.txt" 2>&1 \
  | grep -v '^WARNING: Location' >&2 || true
for pkg in quav_msgs_py quav_fault_detector quav_controller quav_sim; do
  "$venv/bin/python" -m pip install --quiet --no-deps -e "$root/src/$pkg" 2>&1 \
    | grep -v '^WARNING: Location' >&2 || true
done
"$venv/bin/python" -c 'import rclpy, numpy, quav_sim.engine' \
  || { echo "setup: installation failed" >&2; exit 1; }
echo "$stamp_src" > "$venv/.quav-stamp"
