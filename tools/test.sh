#!/usr/bin/env bash
# The test command (also what CI runs): installs what it needs, builds with warnings as
# errors, runs the unit, end-to-end (cli) and golden tests, then builds the unit tests with
# AddressSanitizer + UndefinedBehaviorSanitizer and runs them again.
# LSM_SKIP_ASAN=1 skips the sanitizer pass. Long validations: ctest -L validation (build/).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/tools/build.sh"
(cd "$root/build" && ctest --output-on-failure -j"$(nproc)" -L "unit|golden|cli" "$@")
if [ "${LSM_SKIP_ASAN:-0}" != "1" ]; then
  cmake --preset asan -S "$root" >/dev/null
  # Only the unit-test executables: the sanitizer pass runs the unit label alone.
  cmake --build "$root/build-asan" -j"$(nproc)" --target test_scenario test_physics \
    test_friction test_gouge test_checkpoint
  (cd "$root/build-asan" && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
     ctest --output-on-failure -j"$(nproc)" -L unit)
fi
