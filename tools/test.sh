#!/usr/bin/env bash
# The test command (also what CI runs): installs what it needs, builds with warnings as
# errors, and runs the unit and golden tests. Long validations: ctest -L validation.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/tools/build.sh"
cd "$root/build"
ctest --output-on-failure -j"$(nproc)" -L "unit|golden|cli" "$@"
