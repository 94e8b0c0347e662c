#!/usr/bin/python3
"""Mutation testing (issue 22): do the unit and CLI tests, without the goldens, catch small
plausible bugs on their own?

Each mutant in the list (tests/mutants.txt) names a file, a literal text that must occur in it
exactly once, and its replacement: a one-line bug (a constant off by 0.1-1 %, a swapped pair, a
field dropped from the checkpoint). For each mutant the harness edits a private copy of the
sources, rebuilds it incrementally (its own build directory, never build/), runs the unit tier,
then the CLI tier (both stopping at the first failure; the golden and validation tiers are not
run), restores the file and records the outcome:

    killed     a test failed (the first failing tests are named)
    survived   every test passed: a hole in the tests, unless the mutant is marked equivalent
    equivalent survived, and the list says why the change cannot alter any result
    stillborn  the mutant does not compile (fix the mutant)

    tools/mutants.sh [--only ID,ID...] [--jobs N] [--dir DIR] [--list FILE] [--unit-only]
    tools/mutants.sh --check     # only that every mutant still applies to the sources (seconds)

Long (a rebuild and up to both tiers per mutant): not part of tools/test.sh or CI. --jobs sets
both the build's and ctest's parallelism (default 1, to leave a core to others). The report is
printed and written to DIR/report.md. Exit status 1 if a non-equivalent mutant survived.
"""
import argparse
import configparser
import filecmp
import os
import re
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def load_mutants(path):
    cp = configparser.ConfigParser(interpolation=None, delimiters=("=",), comment_prefixes=("#",),
                                   inline_comment_prefixes=None, strict=True)
    cp.optionxform = str
    with open(path) as f:
        cp.read_file(f)
    mutants = []
    for name in cp.sections():
        s = cp[name]
        for key in ("area", "file", "find", "replace"):
            if key not in s:
                sys.exit(f"mutant {name}: missing '{key}'")
        mutants.append({"id": name, "area": s["area"], "file": s["file"], "find": s["find"],
                        "replace": s["replace"], "equivalent": s.get("equivalent", "")})
    return mutants


def applies(m, root):
    """Why mutant m cannot be applied to the sources under root, or None if it can."""
    path = os.path.join(root, m["file"])
    if not os.path.isfile(path):
        return f"mutant {m['id']}: no file {m['file']}"
    n = open(path).read().count(m["find"])
    if n != 1:
        return f"mutant {m['id']}: the text occurs {n} times in {m['file']} (must be once)"
    return None


def sync_sources(src):
    """Copies the tracked files into src, touching only those whose content changed (so the
    build stays incremental from one harness run to the next)."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split("\n")
    for rel in filter(None, files):
        a = os.path.join(ROOT, rel)
        b = os.path.join(src, rel)
        if not os.path.isfile(a):
            continue
        if os.path.exists(b) and filecmp.cmp(a, b, shallow=False):
            continue
        os.makedirs(os.path.dirname(b), exist_ok=True)
        shutil.copyfile(a, b)
        shutil.copymode(a, b)


def run(cmd, cwd, log, env=None):
    with open(log, "w") as f:
        r = subprocess.run(cmd, cwd=cwd, stdout=f, stderr=subprocess.STDOUT, env=env)
    return r.returncode


def failed_tests(log):
    names = []
    with open(log, errors="replace") as f:
        for line in f:
            m = re.search(r"\d+ - (\S+) \((Failed|Timeout|SEGFAULT|Subprocess aborted|Exception)", line)
            if m:
                names.append(m.group(1))
    return names


def tiers(build, jobs, unit_only, log_prefix):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    for label in ["unit"] + ([] if unit_only else ["cli"]):
        log = f"{log_prefix}.{label}.log"
        # (not mutants_apply: in the mutated copy it finds the mutant's text gone, and would
        # kill every mutant that reaches it)
        rc = run(["ctest", "-L", f"^{label}$", "-E", "^mutants_apply$", "--stop-on-failure", "-j",
                  str(jobs)], build, log, env)
        if rc != 0:
            return label, failed_tests(log) or ["(see " + log + ")"]
    return None, []


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--list", default=os.path.join(ROOT, "tests", "mutants.txt"))
    ap.add_argument("--dir", default=os.path.join(ROOT, "build-mutants"))
    ap.add_argument("--only", default="")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--unit-only", action="store_true")
    ap.add_argument("--skip-baseline", action="store_true")
    ap.add_argument("--check", action="store_true",
                    help="only check that every mutant applies to the repository's sources")
    a = ap.parse_args()

    mutants = load_mutants(a.list)
    if a.check:
        # A mutant whose text the code no longer has stops the whole harness: found here, when
        # the code changes, not when someone next runs it.
        problems = [p for p in (applies(m, ROOT) for m in mutants) if p]
        for p in problems:
            print(p)
        print(f"{len(mutants) - len(problems)} of {len(mutants)} mutants apply")
        return 1 if problems else 0
    if a.only:
        want = set(a.only.split(","))
        unknown = want - {m["id"] for m in mutants}
        if unknown:
            sys.exit("unknown mutants: " + ", ".join(sorted(unknown)))
        mutants = [m for m in mutants if m["id"] in want]
    src, build, logs = (os.path.join(a.dir, d) for d in ("src", "build", "logs"))
    for d in (src, build, logs):
        os.makedirs(d, exist_ok=True)
    sync_sources(src)
    # Every mutant must match its file exactly once before anything is built.
    for m in mutants:
        problem = applies(m, src)
        if problem:
            sys.exit(problem)
    if not os.path.exists(os.path.join(build, "build.ninja")):
        rc = run(["cmake", "-S", src, "-B", build, "-G", "Ninja", "-DCMAKE_BUILD_TYPE=Release",
                  "-DLSM_WERROR=OFF"], a.dir, os.path.join(logs, "configure.log"))
        if rc != 0:
            sys.exit("configure failed: see " + os.path.join(logs, "configure.log"))
    t0 = time.time()
    if run(["cmake", "--build", build, "-j", str(a.jobs)], a.dir, os.path.join(logs, "baseline.build.log")) != 0:
        sys.exit("the unmutated sources do not build: see " + os.path.join(logs, "baseline.build.log"))
    if not a.skip_baseline:
        tier, names = tiers(build, a.jobs, a.unit_only, os.path.join(logs, "baseline"))
        if tier:
            sys.exit(f"the unmutated sources fail the {tier} tier ({', '.join(names)}): fix that first")
    state = "built" if a.skip_baseline else "built and passing"
    print(f"baseline {state} ({time.time() - t0:.0f} s); {len(mutants)} mutants", flush=True)

    results = []
    for m in mutants:
        path = os.path.join(src, m["file"])
        original = open(path).read()
        t1 = time.time()
        try:
            with open(path, "w") as f:
                f.write(original.replace(m["find"], m["replace"], 1))
            if run(["cmake", "--build", build, "-j", str(a.jobs)], a.dir,
                   os.path.join(logs, m["id"] + ".build.log")) != 0:
                status, by = "stillborn", []
            else:
                tier, by = tiers(build, a.jobs, a.unit_only, os.path.join(logs, m["id"]))
                if tier:
                    status = "killed"
                else:
                    status = "equivalent" if m["equivalent"] else "survived"
        finally:
            with open(path, "w") as f:  # a newer mtime than the mutant's objects: rebuilt next
                f.write(original)
        results.append((m, status, by, time.time() - t1))
        print(f"{m['id']:28s} {status:10s} {time.time() - t1:6.0f} s  {', '.join(by[:3])}", flush=True)
    run(["cmake", "--build", build, "-j", str(a.jobs)], a.dir, os.path.join(logs, "restore.build.log"))

    lines = ["| mutant | area | outcome | first failing tests |", "|---|---|---|---|"]
    for m, status, by, _ in results:
        note = ", ".join(by[:3]) if by else (m["equivalent"] if status == "equivalent" else "")
        lines.append(f"| {m['id']} | {m['area']} | {status} | {note} |")
    counts = {s: sum(1 for r in results if r[1] == s) for s in ("killed", "survived", "equivalent", "stillborn")}
    lines.append("")
    lines.append(", ".join(f"{v} {k}" for k, v in counts.items()) + f" of {len(results)} mutants"
                 + (" (unit tier only)" if a.unit_only else " (unit and CLI tiers, no goldens)")
                 + f"; {time.time() - t0:.0f} s")
    report = "\n".join(lines) + "\n"
    with open(os.path.join(a.dir, "report.md"), "w") as f:
        f.write(report)
    print(report)
    return 1 if counts["survived"] or counts["stillborn"] else 0


if __name__ == "__main__":
    sys.exit(main())
