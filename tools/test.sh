#!/usr/bin/env bash
# The test command (also what CI runs): installs what it needs, builds with warnings as
# errors, runs the unit, end-to-end (cli) and golden tests, then builds the unit tests with
# AddressSanitizer + UndefinedBehaviorSanitizer and runs them again, then fuzzes the scenario
# loader, the checkpoint reader and resume's State check for 60 s each (tools/fuzz.sh, clang 14
# + libFuzzer, installed if missing; two targets at a time on two cores).
# LSM_SKIP_ASAN=1 skips the sanitizer pass, LSM_SKIP_FUZZ=1 the fuzzing, LSM_FUZZ_SECONDS sets
# its length per target. Long validations: ctest -L validation (build/).
set -euo pipefail
# -h/--help: this header, and nothing built, installed or run.
case "${1:-}" in -h | --help) sed -n '2,/^set -euo/{/^set -euo/d;s/^# \{0,1\}//;p}' "$0"; exit 0 ;; esac
root="$(cd "$(dirname "$0")/.." && pwd)"
start=$SECONDS
stage() { printf '\n=== lsm tests: %s (%d s so far) ===\n' "$*" "$((SECONDS - start))"; }
trap 'rc=$?; [ $rc -eq 0 ] || printf "\n=== lsm tests: FAILED (exit %d) after %d s ===\n" "$rc" "$((SECONDS - start))"' EXIT
stage "build (Release, warnings as errors)"
"$root/tools/build.sh"
stage "unit, cli and golden tests"
(cd "$root/build" && ctest --output-on-failure -j"$(nproc)" -L "unit|golden|cli" "$@")
stages="unit, cli, golden"
if [ "${LSM_SKIP_ASAN:-0}" != "1" ]; then
  stage "unit tests under AddressSanitizer + UndefinedBehaviorSanitizer"
  cmake --preset asan -S "$root" >/dev/null
  # Only the unit-test executables: the sanitizer pass runs the unit label alone.
  cmake --build "$root/build-asan" -j"$(nproc)" --target test_scenario test_physics \
    test_friction test_gouge test_checkpoint test_stability test_resume_methods test_laws \
    test_grains test_events
  (cd "$root/build-asan" && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
     ctest --output-on-failure -j"$(nproc)" -L unit)
  stages="$stages, sanitizers"
fi
if [ "${LSM_SKIP_FUZZ:-0}" != "1" ]; then
  stage "fuzzing (${LSM_FUZZ_SECONDS:-60} s per target)"
  SEED="${SEED:-1}" "$root/tools/fuzz.sh" "${LSM_FUZZ_SECONDS:-60}" all
  stages="$stages, fuzzing"
fi
printf '\n=== lsm tests: PASSED (%s) in %d s ===\n' "$stages" "$((SECONDS - start))"
