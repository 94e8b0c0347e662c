#!/usr/bin/python3
"""lsm beside LAMMPS and ESyS-Particle on the flat fault, in one invocation (issue 8).

    /usr/bin/python3 bench/compare_peers.py [--repeats 5] [--steps 20000] [--json FILE]

Every repeat runs each case once, in the same order (interleaved), so that a change in the
machine's load hits all cases alike; the table shows medians over the repeats and the ratios
against the goals of issue 8. Particle-steps/s = particles x steps / seconds of each code's
own time-stepping loop (set-up and output excluded):
  lsm flat fault      build/lsm-runner, fixed dt 0.1: summary.json run.particle_steps_per_second
  lsm elastic         build/bench/bench_core BM_ElasticLatticeStep (welded lattice, no contacts)
  LAMMPS              "Loop time" of bench/peers/lammps/{flat_fault,elastic}.lmp, 1 and 2 ranks
  ESyS-Particle       sim.run() time of bench/peers/esys/flat_fault.py, 1 and 2 workers
A peer that is not installed (lmp, esysparticle or mpirun not on PATH) is skipped with a note.
"""
import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PEERS = os.path.join(ROOT, "bench", "peers")
PARTICLES = 4096


class Skip(Exception):
    pass


def mpirun_flags():
    flags = ["--oversubscribe"]  # ESyS: one master + workers on 2 cores
    if os.geteuid() == 0:
        flags.append("--allow-run-as-root")
    return flags


def need(program):
    if shutil.which(program) is None:
        raise Skip("%s not found on PATH" % program)


def run(cmd, cwd=None, env=None, timeout=1800):
    p = subprocess.run(cmd, cwd=cwd, env=env, timeout=timeout, stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True)
    if p.returncode != 0:
        raise RuntimeError("%s failed (%d):\n%s" % (" ".join(cmd), p.returncode, p.stdout[-2000:]))
    return p.stdout


def lsm_flat_fault(args, threads, tmp):
    runner = os.path.join(args.build, "lsm-runner")
    if not os.path.exists(runner):
        raise Skip("%s not built (tools/build.sh)" % runner)
    out = os.path.join(tmp, "lsm_ff_%d" % threads)
    run([runner, os.path.join(ROOT, "scenarios", "flat_fault.yaml"), "--quiet",
         "--threads", str(threads), "--out", out,
         "--set", "time.policy=fixed", "--set", "time.dt=0.1",
         "--set", "time.duration=%g" % (args.steps * 0.1),
         "--set", "output.snapshot_interval=0", "--set", "checkpoint.every_model_time=0"])
    with open(os.path.join(out, "summary.json")) as f:
        s = json.load(f)
    shutil.rmtree(out, ignore_errors=True)
    return s["run"]["particle_steps_per_second"]


def lsm_elastic(args, threads, tmp):
    bench = os.path.join(args.build, "bench", "bench_core")
    if not os.path.exists(bench):
        raise Skip("%s not built (cmake -DLSM_BUILD_BENCH=ON)" % bench)
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    text = run([bench, "--benchmark_filter=^BM_ElasticLatticeStep/threads:%d$" % threads,
                "--benchmark_min_time=%g" % args.bench_seconds, "--benchmark_format=json"],
               env=env)
    data = json.loads(text[text.index("{"):])
    return data["benchmarks"][0]["items_per_second"]


def lammps(args, deck, ranks, tmp):
    need("lmp")
    need("mpirun")
    screen = os.path.join(tmp, "lammps.screen")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    run(["mpirun"] + mpirun_flags() + ["-np", str(ranks), "lmp", "-in", deck + ".lmp",
         "-log", "none", "-screen", screen, "-var", "steps", str(args.steps)],
        cwd=os.path.join(PEERS, "lammps"), env=env)
    with open(screen) as f:
        m = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms",
                      f.read())
    if not m:
        raise RuntimeError("no 'Loop time' line in the LAMMPS output")
    return int(m.group(4)) * int(m.group(3)) / float(m.group(1))


def esys(args, workers, tmp):
    need("esysparticle")
    need("mpirun")
    env = dict(os.environ, PEER_WORKERS=str(workers), PEER_STEPS=str(args.esys_steps),
               OMP_NUM_THREADS="1")
    text = run(["mpirun"] + mpirun_flags() + ["-np", str(workers + 1), "esysparticle",
                os.path.join(PEERS, "esys", "flat_fault.py")], cwd=tmp, env=env)
    m = re.search(r"RESULT particles=(\d+) steps=(\d+) .*loop_seconds=([0-9.]+)", text)
    if not m:
        raise RuntimeError("no RESULT line in the ESyS-Particle output:\n" + text[-2000:])
    return int(m.group(1)) * int(m.group(2)) / float(m.group(3))


CASES = [
    ("lsm flat fault, 1 thread", lambda a, t: lsm_flat_fault(a, 1, t)),
    ("lsm flat fault, 2 threads", lambda a, t: lsm_flat_fault(a, 2, t)),
    ("lsm elastic, 1 thread", lambda a, t: lsm_elastic(a, 1, t)),
    ("lsm elastic, 2 threads", lambda a, t: lsm_elastic(a, 2, t)),
    ("LAMMPS flat fault, 1 rank", lambda a, t: lammps(a, "flat_fault", 1, t)),
    ("LAMMPS flat fault, 2 ranks", lambda a, t: lammps(a, "flat_fault", 2, t)),
    ("LAMMPS elastic, 1 rank", lambda a, t: lammps(a, "elastic", 1, t)),
    ("LAMMPS elastic, 2 ranks", lambda a, t: lammps(a, "elastic", 2, t)),
    ("ESyS flat fault, 1 worker", lambda a, t: esys(a, 1, t)),
    ("ESyS flat fault, 2 workers", lambda a, t: esys(a, 2, t)),
]

# (ours, peer, goal): issue 8's table
GOALS = [
    ("lsm flat fault, 1 thread", "LAMMPS flat fault, 1 rank", 2.0),
    ("lsm flat fault, 1 thread", "ESyS flat fault, 1 worker", 8.0),
    ("lsm flat fault, 2 threads", "LAMMPS flat fault, 2 ranks", 2.0),
    ("lsm flat fault, 2 threads", "ESyS flat fault, 2 workers", 8.0),
    ("lsm elastic, 1 thread", "LAMMPS elastic, 1 rank", 2.0),
    ("lsm elastic, 2 threads", "LAMMPS elastic, 2 ranks", 2.0),
]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1])
    ap.add_argument("--repeats", type=int, default=5, help="runs of every case (default 5)")
    ap.add_argument("--steps", type=int, default=20000,
                    help="time steps per lsm and LAMMPS run (default 20000)")
    ap.add_argument("--esys-steps", type=int, default=5000,
                    help="time steps per ESyS-Particle run (default 5000: it is slow)")
    ap.add_argument("--bench-seconds", type=float, default=1.0,
                    help="Google Benchmark min time of the elastic case (default 1 s)")
    ap.add_argument("--build", default=os.path.join(ROOT, "build"), help="lsm build directory")
    ap.add_argument("--only", default="", help="run only cases whose name contains this")
    ap.add_argument("--json", default=os.path.join(ROOT, "runs", "peers", "compare_peers.json"),
                    help="where to write the results")
    args = ap.parse_args()
    # (without it every lsm case is skipped, and the peers' runs take minutes for no ratio)
    if not os.access(os.path.join(args.build, "lsm-runner"), os.X_OK):
        ap.error(f"--build {args.build}: no lsm-runner there")

    cases = [c for c in CASES if args.only.lower() in c[0].lower()]
    samples = {name: [] for name, _ in cases}
    skipped = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(1, args.repeats + 1):
            for name, fn in cases:
                if name in skipped:
                    continue
                t0 = time.time()
                try:
                    v = fn(args, tmp)
                except Skip as e:
                    skipped[name] = str(e)
                    print("skipping %s: %s" % (name, e), flush=True)
                    continue
                samples[name].append(v)
                print("run %d/%d  %-28s %8.2f M particle-steps/s  (%.1f s)"
                      % (r, args.repeats, name, v / 1e6, time.time() - t0), flush=True)

    med = {k: statistics.median(v) for k, v in samples.items() if v}
    print("\nmedians of %d runs (particle-steps/s; %d cores, load average %.2f at the end)"
          % (args.repeats, os.cpu_count(), os.getloadavg()[0]))
    print("%-28s %10s %10s %10s" % ("case", "median", "min", "max"))
    for name, _ in cases:
        if name in med:
            v = samples[name]
            print("%-28s %9.2fM %9.2fM %9.2fM" % (name, med[name] / 1e6, min(v) / 1e6,
                                                 max(v) / 1e6))
        else:
            print("%-28s %10s  (%s)" % (name, "skipped", skipped.get(name, "not run")))
    ratios = []
    print("\n%-28s %-28s %7s %6s %s" % ("ours", "against", "ratio", "goal", ""))
    for ours, peer, goal in GOALS:
        if ours in med and peer in med:
            ratio = med[ours] / med[peer]
            ratios.append({"ours": ours, "peer": peer, "ratio": ratio, "goal": goal,
                           "met": ratio >= goal})
            print("%-28s %-28s %6.2fx %5.1fx %s" % (ours, peer, ratio, goal,
                                                  "met" if ratio >= goal else "NOT met"))
    result = {"repeats": args.repeats, "steps": args.steps, "esys_steps": args.esys_steps,
              "particles": PARTICLES, "cores": os.cpu_count(),
              "samples": samples, "medians": med, "skipped": skipped, "ratios": ratios,
              "time": time.strftime("%Y-%m-%dT%H:%M:%S")}
    os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
    with open(args.json, "w") as f:
        json.dump(result, f, indent=1)
    print("\nwritten %s" % args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
