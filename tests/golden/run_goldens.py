#!/usr/bin/python3
"""Runs the golden cases and compares their summaries with the stored ones.

    /usr/bin/python3 tests/golden/run_goldens.py RUNNER SOURCE_DIR            # check (CI)
    /usr/bin/python3 tests/golden/run_goldens.py RUNNER SOURCE_DIR --update   # show diffs
    /usr/bin/python3 tests/golden/run_goldens.py RUNNER SOURCE_DIR --update --yes  # rewrite

Checking never writes a golden. --update prints each case's differences first and rewrites
the stored summaries only with --yes (tools/update-goldens.sh wraps this)."""
import json
import os
import shutil
import subprocess
import sys
import tempfile


def main(argv):
    runner, src = os.path.abspath(argv[1]), os.path.abspath(argv[2])
    update, yes = "--update" in argv, "--yes" in argv
    gdir = os.path.join(src, "tests", "golden")
    spec = json.load(open(os.path.join(gdir, "cases.json")))
    tmp = tempfile.mkdtemp(prefix="lsm-golden-")
    compare = os.path.join(src, "analysis", "compare_summaries.py")
    tol = os.path.join(gdir, "tolerances.json")
    bad = []
    try:
        for name, case in spec["cases"].items():
            out = os.path.join(tmp, name)
            if isinstance(case, dict):
                sets = spec["common"] + spec["cases"][case["same_as"]]
            else:
                sets = spec["common"] + case
            args = [runner, os.path.join(src, "scenarios", "flat_fault.yaml"), "--out", out, "--quiet"]
            for s in sets:
                args += ["--set", s]
            if isinstance(case, dict) and "resume_from" in case:
                r = subprocess.run(args + ["--set", f"time.duration={case['resume_from']}"], capture_output=True, text=True)
                if r.returncode != 0:
                    print(f"{name}: first leg failed ({r.returncode}): {r.stderr}")
                    bad.append(name)
                    continue
                args += ["--resume"]
            r = subprocess.run(args, capture_output=True, text=True)
            if r.returncode != 0:
                print(f"{name}: lsm-runner exit {r.returncode}: {r.stderr}")
                bad.append(name)
                continue
            got = os.path.join(out, "summary.json")
            ref_name = case["same_as"] if isinstance(case, dict) else name
            ref = os.path.join(gdir, f"{ref_name}.summary.json")
            if not os.path.exists(ref):
                print(f"{name}: no golden {os.path.basename(ref)}")
                if update and yes and not isinstance(case, dict):
                    shutil.copy(got, ref)
                    print(f"{name}: golden written")
                else:
                    bad.append(name)
                continue
            c = subprocess.run(["/usr/bin/python3", compare, ref, got, tol], capture_output=True, text=True)
            print(f"{name}: " + c.stdout.strip().replace("\n", f"\n{name}: "))
            if c.returncode != 0:
                if update and yes and not isinstance(case, dict):
                    shutil.copy(got, ref)
                    print(f"{name}: golden rewritten (after the diff above)")
                else:
                    bad.append(name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if bad:
        print("golden cases differing or failing: " + ", ".join(bad))
        if update and not yes:
            print("re-run with --update --yes to accept these differences as the new goldens")
        return 1
    print("all golden cases match")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
