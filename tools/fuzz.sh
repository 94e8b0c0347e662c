#!/usr/bin/env bash
# Fuzzes the scenario loader with libFuzzer for SECONDS (default 60), starting from a corpus of
# the shipped scenarios and the bad-scenario files. With RUNS set (CI: RUNS=20000 SEED=1) it
# executes a fixed number of inputs from a fixed seed instead: the same inputs every time. A crash, sanitizer report, uncaught
# exception or hang fails the run and leaves the input in build-fuzz/findings/ (copy it to
# tests/data/fuzz_regressions/ once fixed: the unit tests replay every file there).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
seconds="${1:-60}"
"$root/tools/install-deps.sh" clang-14 libclang-rt-14-dev
cmake -S "$root" -B "$root/build-fuzz" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 -DLSM_FUZZ=ON -DLSM_NATIVE=OFF \
  -DLSM_BUILD_TESTS=OFF -DLSM_BUILD_BENCH=OFF >/dev/null
cmake --build "$root/build-fuzz" --target fuzz_scenario -j"$(nproc)"
corpus="$root/build-fuzz/corpus"
findings="$root/build-fuzz/findings"
mkdir -p "$corpus" "$findings"
cp "$root"/scenarios/*.yaml "$root"/tests/data/bad_scenarios/*.yaml "$root"/tests/data/good_scenarios/*.yaml "$corpus"/
cp "$root"/tests/data/fuzz_regressions/* "$corpus"/ 2>/dev/null || true
cd "$findings"
limit=(-max_total_time="$seconds")
[ -n "${RUNS:-}" ] && limit=(-runs="$RUNS" -seed="${SEED:-1}")
set +e
"$root/build-fuzz/fuzz_scenario" "${limit[@]}" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
  -print_final_stats=1 "$corpus" > "$findings/fuzz.log" 2>&1
rc=$?
set -e
tail -8 "$findings/fuzz.log"
exit $rc
