#!/usr/bin/python3
"""Time per particle-step against the number of particles (issue 8: within 1.5x across sizes).

    /usr/bin/python3 bench/plot_scaling.py [--bench build/bench/bench_core] [--json FILE]
                                           [--out docs/img/step_scaling.png]

Runs bench_core's BM_StepBySize (the flat fault, lsm friction, 4,096 to 1,048,576 particles,
1 thread), or plots an earlier --benchmark_format=json output given with --json, and prints
the figures it plots.
"""
import argparse
import json
import os
import subprocess

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bench", default=os.path.join(ROOT, "build", "bench", "bench_core"))
    ap.add_argument("--json", help="bench_core JSON output to plot instead of running it")
    ap.add_argument("--repetitions", type=int, default=3)
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "img", "step_scaling.png"))
    args = ap.parse_args()
    if args.json:
        try:
            with open(args.json) as f:
                data = json.load(f)
        except (OSError, ValueError) as e:
            ap.error(f"--json {args.json}: {e}")
    else:
        if not os.access(args.bench, os.X_OK):
            ap.error(f"--bench {args.bench}: not an executable (build the bench targets)")
        text = subprocess.run(
            [args.bench, "--benchmark_filter=^BM_StepBySize/", "--benchmark_format=json",
             "--benchmark_min_time=0.5", "--benchmark_repetitions=%d" % args.repetitions,
             "--benchmark_report_aggregates_only=true"],
            check=True, stdout=subprocess.PIPE, text=True, env=dict(os.environ, OMP_NUM_THREADS="1")).stdout
        data = json.loads(text[text.index("{"):])
    if not isinstance(data, dict) or not isinstance(data.get("benchmarks"), list):
        ap.error("not Google Benchmark JSON output (no 'benchmarks' list)")
    rows = []
    for b in data["benchmarks"]:
        if b.get("aggregate_name", "median") != "median":
            continue
        nx = int(b["name"].split("nx:")[1].split("/")[0])
        n = nx * nx  # nx particles per row, 2 blocks of nx/2 rows
        rows.append((n, 1e9 / b["items_per_second"]))
    rows.sort()
    best = min(t for _, t in rows)
    print("%10s %12s %8s" % ("particles", "ns/p-step", "vs best"))
    for n, t in rows:
        print("%10d %12.2f %8.2f" % (n, t, t / best))
    fig, ax = plt.subplots(figsize=(6, 3.6))
    ax.plot([n for n, _ in rows], [t for _, t in rows], "o-", label="lsm step, 1 thread")
    ax.axhspan(best, 1.5 * best, color="0.9", label="within 1.5x of the best (goal)")
    ax.set_xscale("log", base=2)
    ax.set_xlabel("particles N (flat fault, nx = 2 x rows per block)")
    ax.set_ylabel("time per particle-step (ns)")
    ax.set_ylim(0, 1.1 * max(1.5 * best, max(t for _, t in rows)))
    ax.set_title("Cost per particle-step against N (lsm friction, dt 0.1)")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    fig.savefig(args.out, dpi=120)
    print("written", args.out)


if __name__ == "__main__":
    main()
