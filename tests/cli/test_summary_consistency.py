#!/usr/bin/python3
"""The summary's derived numbers recomputed from what they are derived from: mu_f.mean and
mu_f.loaded_time from a time series sampled at every step (Eq. 95's time-weighted mean over
loaded steps), heat.mu_h from the series' E_h and E_th at the ends of its window, heat.eps_h
and energy.viscous_share_of_W_H from the summary's own ledger, model.plate_speed and
model.normal_force from the scenario. Each agrees to round-off: the same sums in the same
order (bit for bit where the order is the runner's), or a few roundings (2^-53 each) apart.

    /usr/bin/python3 tests/cli/test_summary_consistency.py RUNNER SOURCE_DIR
"""
import csv
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

RUNNER = SRC = None
U = 2.0 ** -53
# A sample interval equal to the smallest step (time.adaptive.dt_min = 0.04, below the fixed
# dt): the sampling cursor advances by at most one step per step, so the runner samples at the
# end of every step. (A shorter interval is refused: outputs happen at step boundaries.)
SETS = ["geometry.nx=16", "geometry.block_rows=6", "time.duration=400", "loading.plate_speed_vp=0.003",
        "friction.method=lsm", "output.sample_interval=0.04", "output.snapshot_interval=0"]


class SummaryConsistency(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="lsm-summary-")
        cls.runs = {}
        for policy in ("adaptive", "fixed"):
            out = os.path.join(cls.tmp, policy)
            args = [RUNNER, os.path.join(SRC, "scenarios", "flat_fault.yaml"), "--out", out, "--quiet"]
            for s in SETS + [f"time.policy={policy}"]:
                args += ["--set", s]
            r = subprocess.run(args, capture_output=True, text=True, timeout=600)
            assert r.returncode == 0, r.stderr
            with open(os.path.join(out, "summary.json")) as f:
                summary = json.load(f)
            with open(os.path.join(out, "timeseries.csv")) as f:
                rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
            cls.runs[policy] = (summary, rows)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def test_every_step_is_sampled(self):
        for policy, (s, rows) in self.runs.items():
            self.assertEqual(len(rows), s["run"]["steps"], policy)

    def test_mu_f_mean_is_the_time_weighted_mean_over_loaded_steps(self):
        # The ledger weights each step's mu_f by its dt while the plates carry more than half
        # the load (loaded); the same sum in the same order from the series.
        for policy, (s, rows) in self.runs.items():
            fn = s["model"]["normal_force"]
            w = m = sq = 0.0
            for r in rows:
                if r["plate_normal"] > 0.5 * fn:
                    w += r["dt"]
                    m += r["dt"] * r["mu_f"]
                    sq += r["dt"] * r["mu_f"] * r["mu_f"]
            self.assertGreater(w, 0.5 * s["run"]["model_time"], policy)
            self.assertEqual(s["mu_f"]["loaded_time"], w, policy)
            self.assertEqual(s["mu_f"]["mean"], m / w, policy)
            # std from the same sums: a few roundings (sqrt of a difference of ~mean^2-sized
            # terms, relative std/mean ~ 1 here): 1e-13.
            std = math.sqrt(max(sq / w - (m / w) ** 2, 0.0))
            self.assertLess(abs(s["mu_f"]["std"] / std - 1), 1e-13, policy)
            mus = [r["mu_f"] for r in rows if r["plate_normal"] > 0.5 * fn]
            self.assertEqual(s["mu_f"]["min"], min(mus), policy)
            self.assertEqual(s["mu_f"]["max"], max(mus), policy)

    def test_mu_h_is_mu_times_heat_over_theoretical_heat_on_its_window(self):
        for policy, (s, rows) in self.runs.items():
            t0, t1 = s["heat"]["mu_h_window"]
            a = next(r for r in rows if r["t"] == t0)
            b = next(r for r in rows if r["t"] == t1)
            mu = s["model"]["mu"]
            expect = mu * (b["E_h"] - a["E_h"]) / (b["E_th"] - a["E_th"])
            self.assertLess(abs(s["heat"]["mu_h"] / expect - 1), 4 * U, policy)

    def test_ledger_ratios(self):
        for policy, (s, _) in self.runs.items():
            e, h = s["energy"], s["heat"]
            self.assertEqual(e["viscous_share_of_W_H"], e["E_v"] / e["W_H"], policy)
            self.assertEqual(h["eps_h"], abs(h["E_h_neg"] / (h["E_h"] - h["E_h_neg"])), policy)
            self.assertEqual(e["W_ext"], e["W_H"] + e["W_top"] + e["W_bottom"], policy)

    def test_friction_phases_add_up_to_the_solve_time(self):
        # process.friction_phase_seconds splits process.friction_seconds by phase of the lsm
        # solve (src/lsm/friction.hpp, FrictionPhaseSeconds). Each phase's clock reads happen
        # inside the stepper's own around each solve, so the phases (later_factor is part of
        # later_newton) add up to at most friction_seconds, to the rounding of the sums; and
        # they cover the solve's whole body but its few lines of bookkeeping, so a phase that
        # stopped counting would leave far less than half of it.
        for policy, (s, _) in self.runs.items():
            p = s["process"]
            ph = p["friction_phase_seconds"]
            self.assertEqual(sorted(ph), sorted(["graph", "setup", "first_newton", "later_newton",
                                                 "later_factor", "bouncing", "states",
                                                 "same_matrix"]))
            for k, v in ph.items():
                self.assertGreaterEqual(v, 0.0, (policy, k))
            self.assertLessEqual(ph["later_factor"], ph["later_newton"], policy)
            total = sum(v for k, v in ph.items() if k not in ("later_factor", "same_matrix"))
            self.assertGreater(p["friction_seconds"], 0.0, policy)
            self.assertLessEqual(total, p["friction_seconds"] * (1 + 1e-9), policy)
            self.assertGreater(total, 0.5 * p["friction_seconds"], policy)
            self.assertGreater(ph["first_newton"], 0.0, policy)  # every solve takes a first step
            # same_matrix: the solves whose G was the last solve's, timed whole inside the
            # stepper's clock reads. Every step's first half kick is at the instant of the last
            # step's second, with the same contacts and tangents (the fault's chain keeps its
            # pairs), so about half the solves, and never more than all of them.
            self.assertLessEqual(ph["same_matrix"], p["friction_seconds"] * (1 + 1e-9), policy)
            self.assertGreater(ph["same_matrix"], 0.0, policy)

    def test_model_echoes_eq92_and_the_plate_speed(self):
        # V = plate_speed_vp x the model Vp sqrt(9/8) (one rounding of the product, plus
        # sqrt(9/8)'s own); F_n by Eq. 92's closed form for rho = 3000, Vp = 3 sqrt 3 (16 u).
        for policy, (s, _) in self.runs.items():
            self.assertLess(abs(s["model"]["plate_speed"] / (0.003 * math.sqrt(9 / 8)) - 1), 3 * U)
            self.assertLess(abs(s["model"]["normal_force"] / (300 * math.sqrt(3) / 108000) - 1), 16 * U)


class ScheduleSegments(unittest.TestCase):
    """The summary's schedule section recomputed from a series sampled at every step: a slide,
    a hold, reversed shear at twice the speed and a lower normal stress (loading.schedule)."""

    SCHEDULE = ("loading.schedule=[{duration: 150}, {duration: 100, plate_speed_vp: 0},"
                " {duration: 150, plate_speed_vp: -0.006, sigma_n_mpa: 200}]")

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="lsm-schedule-")
        out = os.path.join(cls.tmp, "s")
        args = [RUNNER, os.path.join(SRC, "scenarios", "flat_fault.yaml"), "--out", out, "--quiet"]
        for s in SETS + ["time.policy=fixed", cls.SCHEDULE, "loading.schedule_ramp=5"]:
            args += ["--set", s]
        r = subprocess.run(args, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
        with open(os.path.join(out, "summary.json")) as f:
            cls.s = json.load(f)
        with open(os.path.join(out, "timeseries.csv")) as f:
            cls.rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def test_summary_is_valid(self):
        import jsonschema
        with open(os.path.join(SRC, "schemas", "summary.schema.json")) as f:
            jsonschema.validate(self.s, json.load(f))

    def test_segments_from_the_series(self):
        segs = self.s["schedule"]["segments"]
        self.assertEqual([g["t_start"] for g in segs], [0, 150, 250])
        self.assertEqual([g["plate_speed_vp"] for g in segs], [0.003, 0, -0.006])
        self.assertEqual([g["sigma_n_mpa"] for g in segs], [300, 300, 200])
        fn = self.s["model"]["normal_force"] * 200 / 300  # the smallest load's (loaded rule)
        rows = self.rows
        sense = [1.0, 1.0, -1.0]  # the hold keeps the forward sense
        for g, d in zip(segs, sense):
            t0, t1 = g["t_start"], g["t_end"]
            first = max(i for i, r in enumerate(rows) if r["t"] <= t0) if rows[0]["t"] <= t0 else 0
            inside = [i for i, r in enumerate(rows) if t0 <= r["t"] < t1]
            last = inside[-1]
            # The same subtraction on the same doubles (the CSV carries 17 digits): exact.
            self.assertEqual(g["slip"], d * (rows[last]["fault_slip"] - rows[first]["fault_slip"]))
            self.assertEqual(g["heat"], rows[last]["E_h"] - rows[first]["E_h"])
            loaded = [rows[i] for i in inside if rows[i]["plate_normal"] > 0.5 * fn]
            steady = [r["mu_f"] for r in loaded if r["t"] >= t0 + 0.5 * (t1 - t0)]
            # The same sum in the same order, one division: bit for bit.
            self.assertEqual(g["mu_f_steady"], sum(steady) / len(steady))
            self.assertEqual(g["mu_f_peak"], max(r["mu_f"] for r in loaded))
            self.assertEqual(g["mu_f_peak_late"], max(steady))
        # Slid forward, held, slid backward (slip in the sense of the drive is positive).
        self.assertGreater(segs[0]["slip"], 0.0)
        self.assertGreater(segs[2]["slip"], 0.0)
        # The held plates move only during the 5-unit ramp into the hold (relative displacement
        # V x 5); the rest is the blocks' elastic relaxation: far less than the slide's 2 V x 150.
        self.assertLess(abs(segs[1]["slip"]), 0.2 * segs[0]["slip"])


if __name__ == "__main__":
    RUNNER, SRC = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    unittest.main(argv=[sys.argv[0], "-v"])
