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
log="$root/.venv-setup.log"
echo "setup: installing pinned dependencies into $venv (about a minute; log: $log)" >&2
{
  "$python" -m venv "$venv"
  "$venv/bin/python" -m pip install --upgrade pip
  "$venv/bin/python" -m pip install -r "$root/requirements.txt"
  for pkg in quav_msgs_py quav_fault_detector quav_controller quav_sim; do
    "$venv/bin/python" -m pip install --no-deps -e "$root/src/$pkg"
  done
} > "$log" 2>&1 || { echo "setup: installation failed; the end of $log:" >&2; tail -20 "$log" >&2; exit 1; }
"$venv/bin/python" -c 'import rclpy, numpy, rosbags, numba, quav_sim.engine' \
  || { echo "setup: the installed packages do not import" >&2; exit 1; }
# Compile the numeric kernels once (numba caches them beside the sources): later runs start
# in about a second instead of spending ~15 s compiling.
echo "setup: compiling the numeric kernels (about 20 s, once)" >&2
for controller in nussbaum pid afo; do
  "$venv/bin/python" "$root/scripts/run_formation.py" --in-process --no-progress \
    --config "$root/config/paper.yaml" --controller "$controller" --duration 0.01 >> "$log" 2>&1 \
    || { echo "setup: compiling the kernels failed; the end of $log:" >&2; tail -20 "$log" >&2; exit 1; }
done
echo "$stamp_src" > "$venv/.quav-stamp"
