#!/usr/bin/python3
"""What 2 threads give against 1 (issue 14's goals), with the machine's regime beside each set.

    /usr/bin/python3 bench/thread_scaling.py [--case flat256|gouge] [--sets 6]
        [--build build] [--untuned] [--threshold-ns 250] [--json FILE]

Each set runs the case on 1 thread, then on 2 (tuned, as a user runs it; --untuned adds
--no-thread-tuning), then build/bench/core_probe: the cache-line round trip between the two
vCPUs and the OpenMP fork-join and barrier costs at that moment. On a shared virtual machine the
second core comes in two regimes minutes apart (docs/PERFORMANCE.md, "Tenth round"); a set
whose round trip is below --threshold-ns is counted as the fast regime. The table gives each
set, then the median of the sets' ratios (2 threads / 1 thread, run.particle_steps_per_second)
per regime and over all sets. The cases:
  flat256  scenarios/flat_fault.yaml at 256 x 256 (65,536 particles), 1,000 units (goal 1.7x)
  gouge    scenarios/gouge.yaml, 1,500 units (16,384 particles; goal 1.6x)
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
QUIET = ["--set", "output.snapshot_interval=0", "--set", "checkpoint.every_model_time=0"]
CASES = {
    "flat256": (["scenarios/flat_fault.yaml", "--set", "geometry.nx=256", "--set",
                 "geometry.block_rows=128", "--set", "time.duration=1000"], 1.7),
    "gouge": (["scenarios/gouge.yaml", "--set", "time.duration=1500"], 1.6),
}


def run_case(runner, case, threads, untuned, tmp):
    args, _ = CASES[case]
    out = os.path.join(tmp, "%s_%d" % (case, threads))
    cmd = [runner] + [a if not a.endswith(".yaml") else os.path.join(ROOT, a) for a in args]
    cmd += QUIET + ["--quiet", "--threads", str(threads), "--out", out]
    if untuned and threads > 1:
        cmd.append("--no-thread-tuning")
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL, timeout=3600)
    with open(os.path.join(out, "summary.json")) as f:
        s = json.load(f)
    return {"psps": s["run"]["particle_steps_per_second"],
            "steps_on_one_thread": s["process"]["thread_tuning"]["steps_on_one_thread"]}


def probe(path):
    r = subprocess.run([path], check=True, capture_output=True, text=True, timeout=600)
    return json.loads(r.stdout)


def summarise(sets, threshold_ns):
    """Median 2-thread/1-thread ratio per regime ("fast": round trip below threshold_ns, "slow")
    and over all sets, with the number of sets in each."""
    groups = {"fast": [], "slow": [], "all": []}
    for s in sets:
        ratio = s["threads2"]["psps"] / s["threads1"]["psps"]
        regime = "fast" if s["probe"]["round_trip_ns"] < threshold_ns else "slow"
        groups[regime].append(ratio)
        groups["all"].append(ratio)
    return {k: {"sets": len(v), "median_ratio": statistics.median(v) if v else None,
                "min_ratio": min(v) if v else None, "max_ratio": max(v) if v else None}
            for k, v in groups.items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--case", choices=sorted(CASES), default="flat256")
    ap.add_argument("--sets", type=int, default=6)
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--untuned", action="store_true", help="2 threads with --no-thread-tuning")
    ap.add_argument("--threshold-ns", type=float, default=250.0)
    ap.add_argument("--json", help="write the sets and the summary here")
    a = ap.parse_args()
    runner = os.path.join(a.build, "lsm-runner")
    probe_bin = os.path.join(a.build, "bench", "core_probe")
    for p in (runner, probe_bin):
        if not os.path.exists(p):
            sys.exit("thread_scaling.py: %s is not built" % p)
    sets = []
    print("%-4s %12s %12s %7s %14s %10s %10s" % ("set", "1 thread", "2 threads", "2 / 1",
                                                 "round trip ns", "region ns", "barrier ns"))
    with tempfile.TemporaryDirectory(prefix="lsm-threads-") as tmp:
        for k in range(a.sets):
            one = run_case(runner, a.case, 1, a.untuned, tmp)
            two = run_case(runner, a.case, 2, a.untuned, tmp)
            pr = probe(probe_bin)
            sets.append({"threads1": one, "threads2": two, "probe": pr})
            print("%-4d %10.1f M %10.1f M %6.2fx %14.0f %10.0f %10.0f" % (
                k + 1, one["psps"] / 1e6, two["psps"] / 1e6, two["psps"] / one["psps"],
                pr["round_trip_ns"], pr["omp_region_ns"], pr["omp_barrier_ns"]), flush=True)
    summary = summarise(sets, a.threshold_ns)
    goal = CASES[a.case][1]
    for regime in ("fast", "slow", "all"):
        g = summary[regime]
        if not g["sets"]:
            continue
        print("%-5s %d sets: median %.2fx (%.2f-%.2f), goal %.1fx" % (
            regime, g["sets"], g["median_ratio"], g["min_ratio"], g["max_ratio"], goal))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"case": a.case, "untuned": a.untuned, "threshold_ns": a.threshold_ns,
                       "sets": sets, "summary": summary}, f, indent=1)


if __name__ == "__main__":
    main()
