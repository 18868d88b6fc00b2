#!/usr/bin/env bash
# Set up quav-ftc in ./.venv: pinned dependencies and the four packages (editable).
# Idempotent and quick when nothing changed. Usage: scripts/setup.sh
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
python="${PYTHON:-python3}"
stamp_src=$(cat "$root/requirements.txt" "$root"/src/*/setup.py "$root/scripts/setup.sh" \
            | sha256sum | cut -d' ' -f1)
log="$root/.venv-setup.log"
# Build the numeric kernels ahead of time (quav_core.jit) when they are missing or older
# than their sources: a quick check (~0.3 s) when they are current.
build_kernels() {
  if "$venv/bin/python" "$root/scripts/build_kernels.py" --check 2>/dev/null; then
    return 0
  fi
  echo "setup: building the numeric kernels (about 40 s, again after a kernel changes)" >&2
  if ! "$venv/bin/python" "$root/scripts/build_kernels.py" >> "$log" 2>&1; then
    # Not fatal: the kernels then run compiled by numba (simulator) or as plain Python.
    echo "setup: warning: building the kernels ahead of time failed (a C compiler and the" \
         "Python headers are needed); runs use numba or plain Python. The end of $log:" >&2
    tail -5 "$log" >&2
  fi
}
# nftables, for the tests of runs over a faulty network (random packet loss between network
# namespaces; test/ros/test_hosts.py): Debian's package, installed when missing and possible.
if ! command -v nft > /dev/null 2>&1 && [ "$(id -u)" = 0 ] && command -v apt-get > /dev/null 2>&1; then
  echo "setup: installing Debian's nftables (for the network tests)" >&2
  if ! DEBIAN_FRONTEND=noninteractive apt-get install -y nftables >> "$log" 2>&1; then
    # The package lists may be missing on a fresh machine: fetch them once and retry.
    DEBIAN_FRONTEND=noninteractive apt-get update >> "$log" 2>&1 || true
    DEBIAN_FRONTEND=noninteractive apt-get install -y nftables >> "$log" 2>&1 \
      || echo "setup: warning: nftables could not be installed; the packet-loss test will" \
              "skip (see $log)" >&2
  fi
fi
if [ -f "$venv/.quav-stamp" ] && [ "$(cat "$venv/.quav-stamp")" = "$stamp_src" ]; then
  build_kernels
  exit 0
fi
echo "setup: installing pinned dependencies into $venv (about a minute; log: $log)" >&2
{
  "$python" -m venv "$venv"
  "$venv/bin/python" -m pip install --upgrade pip
  "$venv/bin/python" -m pip install -r "$root/requirements.txt"
  for pkg in quav_msgs_py quav_fault_detector quav_controller quav_sim; do
    "$venv/bin/python" -m pip install --no-deps -e "$root/src/$pkg"
  done
  # The package sources on sys.path itself: setuptools' editable installs resolve a package
  # through an import hook that comes after the path search, so a directory of the same name
  # on sys.path (pytest puts test/, holding test/quav_sim/run/ ..., there) would shadow the
  # real subpackages as namespace packages. A regular package found on sys.path always wins.
  site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
  printf '%s\n' "$root"/src/quav_msgs_py "$root"/src/quav_fault_detector \
    "$root"/src/quav_controller "$root"/src/quav_sim > "$site/quav_ftc_src.pth"
} > "$log" 2>&1 || { echo "setup: installation failed; the end of $log:" >&2; tail -20 "$log" >&2; exit 1; }
QUAV_JIT=0 "$venv/bin/python" -c 'import rclpy, numpy, rosbags, numba, quav_sim.run.engine' \
  || { echo "setup: the installed packages do not import" >&2; exit 1; }
build_kernels
echo "$stamp_src" > "$venv/.quav-stamp"
