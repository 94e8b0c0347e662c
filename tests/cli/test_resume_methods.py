#!/usr/bin/python3
"""Resume through the command line for every friction method (lsm, cundall, iterative, none)
and both time-step policies (fixed, adaptive): a run stopped at an intermediate duration and
resumed to the full one ends in the same State digest and the same summary (apart from
invocation fields) as the run that went to the full duration at once. The small busy fault
breaks bonds (friction memory on new faces, heat) so that every part of the State is live.

    /usr/bin/python3 tests/cli/test_resume_methods.py RUNNER SOURCE_DIR
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

RUNNER = SRC = None
BASE = ["--quiet", "--set", "geometry.nx=16", "--set", "geometry.block_rows=6",
        "--set", "material.r_break.block=1.03", "--set", "loading.sigma_n_mpa=1470",
        "--set", "loading.plate_speed_vp=0.003", "--set", "output.snapshot_interval=0",
        "--set", "checkpoint.every_model_time=100"]
FULL, PART = 400, 230  # model times; the second leg resumes from the first one's final checkpoint


def run(out, *extra):
    r = subprocess.run([RUNNER, os.path.join(SRC, "scenarios", "flat_fault.yaml"), "--out", out,
                        *BASE, *extra], capture_output=True, text=True, timeout=600)
    return r.returncode, r.stderr


def summary(out):
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


class ResumeEveryMethod(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="lsm-resume-methods-")

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def check(self, method, policy):
        sets = ["--set", f"friction.method={method}", "--set", f"time.policy={policy}"]
        ref = os.path.join(self.tmp, f"{method}_{policy}_ref")
        rc, err = run(ref, *sets, "--set", f"time.duration={FULL}")
        self.assertEqual(rc, 0, err)
        out = os.path.join(self.tmp, f"{method}_{policy}_resumed")
        rc, err = run(out, *sets, "--set", f"time.duration={PART}")
        self.assertEqual(rc, 0, err)
        rc, err = run(out, *sets, "--set", f"time.duration={FULL}", "--resume")
        self.assertEqual(rc, 0, err)
        a, b = summary(ref), summary(out)
        self.assertGreater(b["run"]["resumed_from_step"], 0)
        self.assertEqual(a["state_digest"], b["state_digest"], f"{method}/{policy}")
        cmp = subprocess.run(["/usr/bin/python3", os.path.join(SRC, "analysis", "compare_summaries.py"),
                              os.path.join(ref, "summary.json"), os.path.join(out, "summary.json"),
                              os.path.join(SRC, "tests", "cli", "resume_tolerances.json")],
                             capture_output=True, text=True)
        self.assertEqual(cmp.returncode, 0, cmp.stdout + cmp.stderr)


for _m in ("lsm", "cundall", "iterative", "none"):
    for _p in ("fixed", "adaptive"):
        setattr(ResumeEveryMethod, f"test_{_m}_{_p}",
                lambda self, m=_m, p=_p: self.check(m, p))


if __name__ == "__main__":
    RUNNER, SRC = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    unittest.main(argv=[sys.argv[0], "-v"])
