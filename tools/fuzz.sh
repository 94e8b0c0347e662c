#!/usr/bin/env bash
# Fuzzes with libFuzzer (+ ASan + UBSan, clang 14) for SECONDS (default 60):
#   tools/fuzz.sh [SECONDS] [scenario|checkpoint]      (default target: scenario)
# scenario:   the scenario loader, from a corpus of the shipped scenarios and the
#             bad/good-scenario files;
# checkpoint: the checkpoint reader, from a corpus of real checkpoints of a tiny run.
# With RUNS set (RUNS=20000 SEED=1) it executes a fixed number of inputs from a fixed seed
# instead: the same inputs every time. A crash, sanitizer report, uncaught exception or hang
# fails the run and leaves the input in build-fuzz/findings-<target>/ (copy it to
# tests/data/fuzz_regressions/ once fixed: the unit tests replay every scenario there).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
seconds="${1:-60}"
target="${2:-scenario}"
case "$target" in scenario|checkpoint) ;; *) echo "unknown fuzz target $target" >&2; exit 2;; esac
"$root/tools/install-deps.sh" clang-14 libclang-rt-14-dev
cmake -S "$root" -B "$root/build-fuzz" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 -DLSM_FUZZ=ON -DLSM_NATIVE=OFF \
  -DLSM_BUILD_TESTS=OFF -DLSM_BUILD_BENCH=OFF >/dev/null
cmake --build "$root/build-fuzz" --target "fuzz_$target" lsm-runner -j"$(nproc)"
corpus="$root/build-fuzz/corpus-$target"
findings="$root/build-fuzz/findings-$target"
mkdir -p "$corpus" "$findings"
max_len=65536
if [ "$target" = scenario ]; then
  cp "$root"/scenarios/*.yaml "$root"/tests/data/bad_scenarios/*.yaml \
     "$root"/tests/data/good_scenarios/*.yaml "$corpus"/
  cp "$root"/tests/data/fuzz_regressions/* "$corpus"/ 2>/dev/null || true
else
  # Real checkpoints of a tiny run (two blocks of 8 x 3, a few broken bonds).
  tmp="$(mktemp -d)"
  "$root/build-fuzz/lsm-runner" "$root/scenarios/flat_fault.yaml" --out "$tmp/run" --quiet \
    --set geometry.nx=8 --set geometry.block_rows=3 --set time.duration=40 \
    --set output.sample_interval=10 --set checkpoint.every_model_time=20 \
    --set output.snapshot_interval=0 >/dev/null
  cp "$tmp"/run/checkpoints/ckpt_*.h5 "$corpus"/
  rm -rf "$tmp"
  max_len=$(( $(stat -c %s "$corpus"/* | sort -n | tail -1) + 4096 ))
fi
cd "$findings"
limit=(-max_total_time="$seconds")
[ -n "${RUNS:-}" ] && limit=(-runs="$RUNS" -seed="${SEED:-1}")
set +e
"$root/build-fuzz/fuzz_$target" "${limit[@]}" -timeout=10 -rss_limit_mb=2048 -max_len="$max_len" \
  -print_final_stats=1 "$corpus" > "$findings/fuzz.log" 2>&1
rc=$?
set -e
tail -8 "$findings/fuzz.log"
exit $rc
