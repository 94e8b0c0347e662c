#!/usr/bin/env bash
# Fuzzes with libFuzzer (+ ASan + UBSan, clang 14) for SECONDS (default 60) per target:
#   tools/fuzz.sh [SECONDS] [scenario|checkpoint|state|all ...]     (default target: scenario)
# scenario:   the scenario loader, from a corpus of the shipped scenarios and the
#             bad/good-scenario files and every earlier finding;
# checkpoint: the checkpoint reader on whole files, from real checkpoints of a tiny run;
# state:      what resume does with a State that passed the file checks (edited States of a
#             real run: refused by name, or stepped without fault).
# Several targets run side by side, at most one per core. SEED fixes libFuzzer's random seed
# (CI: SEED=1, so a CI finding replays with the same command). With RUNS set (RUNS=20000)
# each executes a fixed number of inputs instead of running for SECONDS.
# A crash, sanitizer report, uncaught exception, hang (10 s) or 2 GB of memory fails the run
# and leaves the input in build-fuzz/findings-<target>/ (fixed scenario findings go to
# tests/data/fuzz_regressions/: the unit and CLI tests replay every file there).
set -euo pipefail
# -h/--help: this header, and nothing built, installed or run.
case "${1:-}" in -h | --help) sed -n '2,/^set -euo/{/^set -euo/d;s/^# \{0,1\}//;p}' "$0"; exit 0 ;; esac
root="$(cd "$(dirname "$0")/.." && pwd)"
seconds="${1:-60}"
shift || true
targets=("$@")
((${#targets[@]})) || targets=(scenario)
[ "${targets[*]}" = all ] && targets=(scenario checkpoint state)
# (libFuzzer reads a -max_total_time it cannot parse as 0: no limit at all)
if ! [[ "$seconds" =~ ^[0-9]+$ ]] || ((seconds == 0)); then
  echo "tools/fuzz.sh: SECONDS must be a whole number above 0, not '$seconds' (tools/fuzz.sh --help)" >&2
  exit 2
fi
for t in "${targets[@]}"; do
  case "$t" in scenario | checkpoint | state) ;; *)
    echo "tools/fuzz.sh: unknown target '$t' (scenario, checkpoint, state or all)" >&2
    exit 2 ;;
  esac
done
build_targets=()
for t in "${targets[@]}"; do
  case "$t" in scenario|checkpoint|state) build_targets+=("fuzz_$t");;
    *) echo "unknown fuzz target $t" >&2; exit 2;; esac
done
[[ " ${targets[*]} " == *" checkpoint "* ]] && build_targets+=(lsm-runner)
"$root/tools/install-deps.sh" clang-14 libclang-rt-14-dev
cmake -S "$root" -B "$root/build-fuzz" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 -DLSM_FUZZ=ON -DLSM_NATIVE=OFF \
  -DLSM_BUILD_TESTS=OFF -DLSM_BUILD_BENCH=OFF >/dev/null
cmake --build "$root/build-fuzz" --target "${build_targets[@]}" -j"$(nproc)"

prepare() {  # corpus of target $1 into $2; prints the largest input worth trying
  local target="$1" corpus="$2"
  case "$target" in
    scenario)
      cp "$root"/scenarios/*.yaml "$root"/tests/data/bad_scenarios/*.yaml \
         "$root"/tests/data/good_scenarios/*.yaml "$root"/tests/data/fuzz_regressions/* "$corpus"/
      echo 65536;;
    checkpoint)
      # Real checkpoints of a tiny run (two blocks of 8 x 3, a few broken bonds).
      local tmp; tmp="$(mktemp -d)"
      "$root/build-fuzz/lsm-runner" "$root/scenarios/flat_fault.yaml" --out "$tmp/run" --quiet \
        --set geometry.nx=8 --set geometry.block_rows=3 --set time.duration=40 \
        --set output.sample_interval=10 --set checkpoint.every_model_time=20 \
        --set output.snapshot_interval=0 >/dev/null
      cp "$tmp"/run/checkpoints/ckpt_*.h5 "$corpus"/
      rm -rf "$tmp"
      echo $(( $(stat -c %s "$corpus"/* | sort -n | tail -1) + 4096 ));;
    state)
      : > "$corpus/unedited"  # no edit: the real State, which must fit
      echo $(( 11 * 32 ));;   # up to 32 edits of 11 bytes
  esac
}

limit=(-max_total_time="$seconds")
[ -n "${SEED:-}" ] && limit+=(-seed="$SEED")
[ -n "${RUNS:-}" ] && limit=(-runs="$RUNS" -seed="${SEED:-1}")
pids=()
for t in "${targets[@]}"; do
  corpus="$root/build-fuzz/corpus-$t"
  findings="$root/build-fuzz/findings-$t"
  rm -rf "$findings"
  mkdir -p "$corpus" "$findings"
  max_len="$(prepare "$t" "$corpus")"
  while (( $(jobs -rp | wc -l) >= $(nproc) )); do sleep 1; done
  (cd "$findings" && exec "$root/build-fuzz/fuzz_$t" "${limit[@]}" -timeout=10 \
     -rss_limit_mb=2048 -max_len="$max_len" -artifact_prefix="$findings/" \
     -print_final_stats=1 "$corpus" > "$findings/fuzz.log" 2>&1) &
  pids+=($!)
done
rc=0
for k in "${!targets[@]}"; do
  t="${targets[$k]}"
  if wait "${pids[$k]}"; then status=passed; else status=FAILED; rc=1; fi
  log="$root/build-fuzz/findings-$t/fuzz.log"
  echo "fuzz_$t: $status; $(grep -E '^stat::number_of_executed_units' "$log" | awk '{print $2}') inputs" \
       "(peak RSS $(grep -E '^stat::peak_rss_mb' "$log" | awk '{print $2}') MB)"
  if [ "$status" = FAILED ]; then
    grep -E "ERROR|SUMMARY|Test unit written|timeout|out-of-memory" "$log" | head -20 >&2
    echo "the input is in build-fuzz/findings-$t/ (full log: $log)" >&2
  fi
done
exit $rc
