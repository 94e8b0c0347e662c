#!/usr/bin/env bash
# Configures and builds lsm (Release, warnings as errors) into build/ — incremental.
set -euo pipefail
# -h/--help: this header, and nothing built, installed or run.
case "${1:-}" in -h | --help) sed -n '2,/^set -euo/{/^set -euo/d;s/^# \{0,1\}//;p}' "$0"; exit 0 ;; esac
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/tools/install-deps.sh"
cmake -S "$root" -B "$root/build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DLSM_WERROR=ON >/dev/null
cmake --build "$root/build" -j"$(nproc)"
