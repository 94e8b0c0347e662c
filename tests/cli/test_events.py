#!/usr/bin/python3
"""Event catalogue tests (runner/events.hpp): the catalogue comes from every step, so it is the
same at every output.sample_interval; every event slips and heats; the recurrence is one lattice
spacing of relative plate travel; a run interrupted inside a slip and resumed catalogues exactly
what an uninterrupted one does.

A smaller, faster flat fault than the default (2 x 32 x 16, V = 0.003 Vp: r0/(2V) = 157 time
units, ~3 s for 5,000 time units).

    /usr/bin/python3 tests/cli/test_events.py RUNNER SOURCE_DIR
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

RUNNER = SRC = None
DURATION = 5000
BASE = ["--quiet", "--set", "geometry.nx=32", "--set", "geometry.block_rows=16",
        "--set", "loading.plate_speed_vp=0.003", "--set", "output.snapshot_interval=0",
        "--set", "checkpoint.every_model_time=0"]


def run(out, *extra):
    p = subprocess.run([RUNNER, os.path.join(SRC, "scenarios", "flat_fault.yaml"), "--out", out,
                        *BASE, *extra], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


class Events(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="lsm-events-")
        cls.by_interval = {
            si: run(os.path.join(cls.tmp, "si_%s" % si), "--set", "time.duration=%d" % DURATION,
                    "--set", "output.sample_interval=%s" % si)
            for si in ("10", "1", "0.1")}
        cls.ref = cls.by_interval["10"]

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def test_catalogue_is_the_same_at_every_sample_interval(self):
        ref = self.ref["events"]
        self.assertGreater(ref["count"], 10)
        for si, s in self.by_interval.items():
            self.assertEqual(s["events"], ref, "sample_interval %s" % si)
            for k in ("mu_h", "mu_h_window", "mu_h_cycles"):
                self.assertEqual(s["heat"][k], self.ref["heat"][k], "%s at %s" % (k, si))

    def test_every_event_slips_and_heats(self):
        ev = self.ref["events"]
        self.assertEqual(len(ev["list"]), ev["count"])
        for e in ev["list"]:
            self.assertGreaterEqual(e["slip"], ev["rule"]["min_slip"], e)
            self.assertGreater(e["heat"], 0.0, e)
            self.assertGreater(e["heat_theoretical"], 0.0, e)
            self.assertGreater(e["stress_drop"], 0.0, e)
            self.assertLess(e["t_start"], e["t_end"], e)
            self.assertLessEqual(e["t_start"], e["t_trough"], e)

    def test_recurrence_is_one_lattice_spacing_of_plate_travel(self):
        # The fault is periodic along x with period r0 (= 1): its locked state repeats after one
        # lattice spacing of relative plate travel, 2V T = r0, T = r0 / (2V) (docs/MODEL.md,
        # "Observables"). The catalogue's mean recurrence is (t_last - t_first) / (n - 1) over n
        # events; one missed event would make it T (n - 1) / (n - 2), one extra event
        # T (n - 1) / n, i.e. move it by at least T / n. Half of that is the tolerance: tight enough that a miscount fails, while
        # the first cycles' transient (the first slip comes from a higher, unloaded-start peak:
        # measured -0.4 % with 31 events in 5,000 time units, tolerance 1.6 %) stays inside it.
        ev = self.ref["events"]
        n = ev["count"]
        T = 1.0 / (2.0 * self.ref["model"]["plate_speed"])
        self.assertLess(abs(ev["recurrence_mean"] - T) / T, 0.5 / n,
                        "recurrence %g, r0/(2V) %g, %d events" % (ev["recurrence_mean"], T, n))
        starts = [e["t_start"] for e in ev["list"]]
        gaps = [b - a for a, b in zip(starts, starts[1:])]
        mean = sum(gaps) / len(gaps)
        std = (sum((g - mean) ** 2 for g in gaps) / len(gaps)) ** 0.5
        self.assertAlmostEqual(ev["recurrence_std"], std, delta=1e-9 * T)

    def test_run_resumed_inside_a_slip_catalogues_alike(self):
        ev = self.ref["events"]["list"]
        e = ev[len(ev) // 2]
        t_cut = 0.5 * (e["t_start"] + e["t_end"])  # the first piece ends (and checkpoints) mid-slip
        out = os.path.join(self.tmp, "resumed")
        first = run(out, "--set", "time.duration=%r" % t_cut)
        self.assertTrue(all(x["t_end"] < t_cut for x in first["events"]["list"]))
        resumed = run(out, "--resume", "--set", "time.duration=%d" % DURATION)
        self.assertGreater(resumed["run"]["resumes"], 0)
        self.assertEqual(resumed["events"], self.ref["events"])
        self.assertEqual(resumed["heat"]["mu_h"], self.ref["heat"]["mu_h"])
        self.assertEqual(resumed["state_digest"], self.ref["state_digest"])


if __name__ == "__main__":
    RUNNER, SRC = sys.argv[1], sys.argv[2]
    unittest.main(argv=sys.argv[:1], verbosity=2)
