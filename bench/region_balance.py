#!/usr/bin/python3
"""Each OpenMP region of a run: its calls, its wall time, each thread's work and the main
thread's wait at its end (docs/PERFORMANCE.md, "Twelfth round").

    /usr/bin/python3 bench/region_balance.py [--case flat256|gouge] [--threads 2]
        [--build build] [--library L] [--json FILE] [-- EXTRA RUNNER ARGUMENTS]

Runs the case once with build/bench/libregion_balance.so preloaded (it wraps GOMP_parallel)
and prints the regions by wall time, named by addr2line where binutils is installed.
--build names the runner's build (an older binary may be measured: --library defaults to this
checkout's build/bench/libregion_balance.so). A thread's
figure is its time from the region's start to the end of its work, so the main thread's wait
is the region's wall time less its own; on a balanced region it is a fork-join's worth.
  flat256  scenarios/flat_fault.yaml at 256 x 256, 1,000 units (--no-thread-tuning)
  gouge    scenarios/gouge.yaml, 1,500 units (--no-thread-tuning)
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASES = {
    "flat256": ["scenarios/flat_fault.yaml", "--set", "geometry.nx=256", "--set",
                "geometry.block_rows=128", "--set", "time.duration=1000"],
    "gouge": ["scenarios/gouge.yaml", "--set", "time.duration=1500"],
}
QUIET = ["--set", "output.snapshot_interval=0", "--set", "checkpoint.every_model_time=0",
         "--quiet", "--no-thread-tuning"]


def names(runner, addresses):
    """Function names of the regions' outlined bodies ('?' without addr2line)."""
    if not addresses or shutil.which("addr2line") is None:
        return ["?"] * len(addresses)
    r = subprocess.run(["addr2line", "-f", "-C", "-e", runner] + addresses,
                       capture_output=True, text=True, check=False)
    lines = r.stdout.splitlines()
    return [lines[2 * k] if 2 * k < len(lines) else "?" for k in range(len(addresses))]


def measure(build, library, case_args, threads, extra):
    runner = os.path.join(build, "lsm-runner")
    with tempfile.TemporaryDirectory() as tmp:
        report = os.path.join(tmp, "regions.json")
        cmd = [runner] + [a if not a.endswith(".yaml") else os.path.join(ROOT, a)
                          for a in case_args]
        cmd += QUIET + ["--threads", str(threads), "--out", os.path.join(tmp, "out")] + extra
        env = dict(os.environ, OMP_NUM_THREADS=str(threads), LD_PRELOAD=library,
                   REGION_BALANCE_OUT=report)
        subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL, timeout=3600)
        with open(report) as f:
            d = json.load(f)
        with open(os.path.join(tmp, "out", "summary.json")) as f:
            s = json.load(f)
    in_runner = [r for r in d["regions"] if os.path.realpath(r["object"]) ==
                 os.path.realpath(runner)]
    for r, name in zip(in_runner, names(runner, [r["address"] for r in in_runner])):
        r["name"] = name
    for r in d["regions"]:
        r.setdefault("name", "? (%s)" % os.path.basename(r["object"]))
    d["particle_steps_per_second"] = s["run"]["particle_steps_per_second"]
    d["steps"] = s["run"]["steps"]
    return d


def main(argv):
    extra = []
    if "--" in argv:
        extra = argv[argv.index("--") + 1:]
        argv = argv[:argv.index("--")]
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", choices=sorted(CASES), default="flat256")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--library",
                    default=os.path.join(ROOT, "build", "bench", "libregion_balance.so"))
    ap.add_argument("--top", type=int, default=12, help="regions listed (by wall time)")
    ap.add_argument("--json", help="write the regions here")
    a = ap.parse_args(argv)
    runner = os.path.join(a.build, "lsm-runner")
    if not os.access(runner, os.X_OK):
        ap.error(f"--build {a.build}: no lsm-runner there")
    if not os.path.isfile(a.library):
        ap.error(f"--library {a.library}: no such file (build the bench targets)")
    d = measure(a.build, os.path.abspath(a.library), CASES[a.case], a.threads, extra)
    regions = sorted(d["regions"], key=lambda r: -r["wall_s"])
    print("%8s %9s %9s %9s %9s  %s" % ("calls", "wall s", "thread 0", "thread 1", "main wait",
                                        "region"))
    for r in regions[:a.top]:
        print("%8d %9.4f %9.4f %9.4f %9.4f  %s" % (r["calls"], r["wall_s"], r["thread_s"][0],
                                                   r["thread_s"][1], r["main_wait_s"],
                                                   r["name"][:70]))
    print("all %d regions: wall %.4f s, main thread waiting %.4f s; %.1f M particle-steps/s" %
          (len(regions), d["wall_s"], d["main_wait_s"], d["particle_steps_per_second"] / 1e6))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(d, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
