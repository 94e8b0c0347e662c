#!/usr/bin/env bash
# The main job: installs what it needs, builds, and runs the paper's flat-fault experiment.
# Extra arguments go to lsm-runner, e.g. --set time.duration=250000 for a paper-length run.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/tools/build.sh"
cd "$root"
exec ./build/lsm-runner scenarios/flat_fault.yaml "$@"
