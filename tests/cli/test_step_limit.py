#!/usr/bin/python3
"""The start-of-run check of the time step against the step limit measured on the lattice
under its normal load (issue 16, item 8): refused above it (exit 2, nothing written), warned
within time.step_limit_margin of it, silent below.

The figures are the flat fault's (64 x 2 x 32, 300 MPa): 2/omega_max = 0.816623 unloaded,
0.816434 under the normal load (docs/RELIABILITY.md); a step between 0.816434 and 2/sqrt(6) =
0.816497 passes the old fixed check and is refused by the measured one.

    /usr/bin/python3 tests/cli/test_step_limit.py RUNNER SOURCE_DIR
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

RUNNER = SRC = None
SHORT = ["--quiet", "--set", "time.duration=5", "--set", "output.snapshot_interval=0"]


class StepLimit(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="lsm-step-limit-")

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def run_case(self, name, *sets):
        out = os.path.join(self.tmp, name)
        args = [RUNNER, os.path.join(SRC, "scenarios", "flat_fault.yaml"), "--out", out, *SHORT]
        for s in sets:
            args += ["--set", s]
        p = subprocess.run(args, capture_output=True, text=True, timeout=300)
        return p.returncode, p.stderr, out

    def warnings(self, out):
        """The summary's step-limit warnings (the end-of-run ones about mu_h, loading and
        sampling are another matter)."""
        with open(os.path.join(out, "summary.json")) as f:
            return [w for w in json.load(f).get("warnings", []) if "step limit" in w]

    def test_fixed_dt_above_the_measured_limit_is_refused_and_writes_nothing(self):
        rc, err, out = self.run_case("above", "time.policy=fixed", "time.dt=0.81645")
        self.assertEqual(rc, 2, err)
        self.assertIn("time.dt", err)
        self.assertIn("0.816434", err)  # the limit measured under the normal load
        self.assertIn("time.allow_unstable_dt", err)
        self.assertFalse(os.path.exists(out), "a refused run must write nothing")

    def test_dt_within_the_margin_is_warned_about(self):
        rc, err, out = self.run_case("within", "time.policy=fixed", "time.dt=0.81")
        self.assertEqual(rc, 0, err)
        w = [x for x in self.warnings(out) if "step_limit_margin" in x]
        self.assertEqual(len(w), 1, self.warnings(out))
        self.assertIn("time.dt = 0.81 ", w[0])
        self.assertIn("0.816434", w[0])
        self.assertIn("0.808269", w[0])  # (1 - 0.01) x the limit: below it, no warning

    def test_dt_below_the_margin_is_silent(self):
        rc, err, out = self.run_case("below", "time.policy=fixed", "time.dt=0.808")
        self.assertEqual(rc, 0, err)
        self.assertEqual(self.warnings(out), [])

    def test_the_limit_measured_during_the_run_is_warned_about_once(self):
        # 0.808 keeps the start margin (limit 0.816434 under the normal load alone), but the
        # shear the plates build lowers the limit: measured every 10,000 steps, 0.81274 at step
        # 10,000 (t 8,080; docs/RELIABILITY.md), 0.6 % from the step: one warning, none at
        # step 20,000 (the same kind is given once).
        rc, err, out = self.run_case("during", "time.policy=fixed", "time.dt=0.808",
                                     "time.duration=16500")
        self.assertEqual(rc, 0, err)
        w = self.warnings(out)
        self.assertEqual(len(w), 1, w)
        self.assertTrue(w[0].startswith("time.dt = 0.808 is within time.step_limit_margin of the "
                                        "step limit measured at t = 8080 (step 10000)"), w[0])
        # The figure itself moves with the rounding of the friction solve (0.81274 before the
        # component-wise factorization, 0.812739 after): what must hold is that it lies within
        # the margin above the step, dt < limit < dt / (1 - margin), or there would be no warning.
        limit = float(w[0].split("2/omega_max = ")[1].split(";")[0])
        self.assertGreater(limit, 0.808)
        self.assertLess(limit, 0.808 / (1 - 0.01))

    def test_a_resumed_run_warns_as_an_uninterrupted_one(self):
        # The measurement is made by the step count and its warnings travel in the
        # checkpoint: stopping at t 7,000 (before step 10,000) and resuming gives the same
        # warnings and the same State.
        sets = ["time.policy=fixed", "time.dt=0.808", "checkpoint.every_model_time=0"]
        rc, err, a = self.run_case("whole", *sets, "time.duration=9000")
        self.assertEqual(rc, 0, err)
        rc, err, b = self.run_case("pieces", *sets, "time.duration=7000")
        self.assertEqual(rc, 0, err)
        p = subprocess.run([RUNNER, os.path.join(SRC, "scenarios", "flat_fault.yaml"), "--out", b,
                            *SHORT, "--resume", *sum((["--set", s] for s in sets), []),
                            "--set", "time.duration=9000"], capture_output=True, text=True,
                           timeout=300)
        self.assertEqual(p.returncode, 0, p.stderr)
        with open(os.path.join(a, "summary.json")) as f:
            sa = json.load(f)
        with open(os.path.join(b, "summary.json")) as f:
            sb = json.load(f)
        self.assertEqual(len(sa["warnings"]), 1, sa["warnings"])
        self.assertEqual(sa["warnings"], sb["warnings"])
        self.assertEqual(sa["state_digest"], sb["state_digest"])

    def test_a_blow_up_after_the_warning_names_it(self):
        # dt 0.816 passes the start check (below 0.816434) with a warning and blows up at
        # t = 894 (shear has lowered the limit below it): exit 3, and the message says the
        # step limit was warned about (with --quiet nothing else would show it).
        rc, err, out = self.run_case("blowup", "time.policy=fixed", "time.dt=0.816",
                                     "time.duration=2000")
        self.assertEqual(rc, 3, err)
        self.assertRegex(err, r"numerical failure at step \d+, t = [0-9.]+: ")
        self.assertIn("warned before: time.dt = 0.816 is within time.step_limit_margin", err)
        self.assertFalse(os.path.exists(os.path.join(out, "summary.json")))

    def test_the_margin_is_a_scenario_key(self):
        rc, err, out = self.run_case("wide", "time.policy=fixed", "time.dt=0.808",
                                     "time.step_limit_margin=0.02")
        self.assertEqual(rc, 0, err)
        self.assertTrue(any("step_limit_margin = 0.02" in x for x in self.warnings(out)))

    def largest_adaptive_step_is_checked(self, rule, key):
        # Within the margin below the limit (0.816434 here): a warning; above it: refused.
        rc, err, out = self.run_case(rule + "_within", "time.adaptive.rule=" + rule, key + "=0.812")
        self.assertEqual(rc, 0, err)
        self.assertTrue(any(x.startswith(key + " = 0.812 ") for x in self.warnings(out)))
        rc, err, out = self.run_case(rule + "_above", "time.adaptive.rule=" + rule, key + "=0.81645")
        self.assertEqual(rc, 2, err)
        self.assertIn(key, err)
        self.assertFalse(os.path.exists(out))

    def test_adaptive_dt_max_is_checked_too(self):
        # The paper's rule, whose largest step is dt_max.
        self.largest_adaptive_step_is_checked("paper", "time.adaptive.dt_max")

    def test_predictive_dt_stick_is_checked_too(self):
        # The predictive rule's largest step is its stick step (dt_stick >= dt_max).
        self.largest_adaptive_step_is_checked("predictive", "time.adaptive.dt_stick")

    def test_allow_unstable_dt_turns_the_refusal_into_a_warning(self):
        rc, err, out = self.run_case("allowed", "time.policy=fixed", "time.dt=0.81645",
                                     "time.allow_unstable_dt=true")
        self.assertEqual(rc, 0, err)  # 5 time units: far too short to blow up
        self.assertTrue(any("expect a blow-up" in x for x in self.warnings(out)))


if __name__ == "__main__":
    RUNNER, SRC = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    unittest.main(argv=[sys.argv[0], "-v"])
