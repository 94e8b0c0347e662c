#!/usr/bin/env bash
# Configures and builds lsm (Release, warnings as errors) into build/ — incremental.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/tools/install-deps.sh"
cmake -S "$root" -B "$root/build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DLSM_WERROR=ON >/dev/null
cmake --build "$root/build" -j"$(nproc)"
