#!/usr/bin/python3
"""Tests of analysis/compare_summaries.py, analysis/report.py, analysis/lsmio.py and the other
analysis scripts.

    /usr/bin/python3 tests/analysis/test_analysis.py      (from any working directory)

Synthetic inputs only (written to temporary directories); no lsm-runner run needed.
"""
import contextlib
import copy
import io
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import unittest

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ANALYSIS = os.path.join(ROOT, "analysis")
sys.path.insert(0, ANALYSIS)
sys.path.insert(0, os.path.join(ROOT, "bench"))  # thread_scaling.py

import compare_summaries  # noqa: E402
import event_stats  # noqa: E402
import lsmio  # noqa: E402
import thread_scaling  # noqa: E402

PYTHON = "/usr/bin/python3" if os.path.exists("/usr/bin/python3") else sys.executable
COMPARE = os.path.join(ANALYSIS, "compare_summaries.py")
REPORT = os.path.join(ANALYSIS, "report.py")
ENV = dict(os.environ, MPLBACKEND="Agg")

PNGS = ("mu_f.png", "heat.png", "energy.png", "vmax.png", "dt.png", "events.png")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def summary(events=3):
    """A small summary.json in the shape lsm-runner writes."""
    ev = [{"t_start": 1000.0 + 700 * i, "t_end": 1100.0 + 700 * i, "stress_drop": d,
           "heat": 0.2 * d, "kinetic_max": 0.04 * d, "vmax": 0.008, "mu_peak": 2.4,
           "mu_trough": 2.4 - d, "duration": 100.0, "slip": 0.5 * d, "radiated": 0.03 * d,
           "stress_drop_mpa": 300.0 * d}
          for i, d in enumerate([1.9, 0.06, 1.7, 0.3, 1.2][:events])]
    return {
        "format": "lsm-summary/1",
        "scenario": {"name": "synthetic_fault", "sha256": "a" * 64, "source": "x.yaml"},
        "model": {"normal_force": 0.004811, "particles": 64, "plate_speed": 0.000254558,
                  "friction_method": "lsm", "sigma_n_mpa": 300.0, "mu": 0.8, "viscosity": 0.064},
        "dt": {"policy": "fixed", "initial": 0.1, "min": 0.1, "mean": 0.1, "max": 0.1, "redone_steps": 0, "max_precision_factor": 0.001},
        "run": {"steps": 40000, "model_time": 4000.0, "wall_seconds": 1.25,
                "particle_steps_per_second": 2.0e6, "resumed_from_step": 0, "resumes": 0,
                "status": "completed", "threads": 1, "code_version": "0.1.0"},
        "energy": {"max_error": 7.2e-06, "final_error": 7.1e-06, "E0": 4.1e-06, "E_ke": 4.5e-05,
                   "E_p": 0.376, "E_f": 0.0, "E_v": 2.72, "E_h": 2.27, "W_H": 5.3,
                   "W_top": 0.03, "W_bottom": 0.03, "W_ext": 5.37, "viscous_share_of_W_H": 0.513},
        "heat": {"E_h": 2.27, "E_h_neg": -5.4e-14, "E_th": 2.51, "eps_h": 2.4e-14,
                 "mu_h": 0.817, "mu_h_window": [1100.0, 3900.0], "mu_h_cycles": 4},
        "mu_f": {"mean": 1.69, "min": 0.03, "max": 2.63, "std": 0.53, "loaded_time": 3999.0},
        "bonds": {"broken": 0},
        "friction": {"method": "lsm", "unconverged_solves": 0, "max_slip_residual": 8.1e-16,
                     "solves": 39786, "largest_system": 128,
                     "klu": {"analyses": 14, "factorizations": 14}},
        "events": {"count": len(ev), "list": ev, "min_drop": 0.05,
                   "stress_drop_mean": (sum(e["stress_drop"] for e in ev) / len(ev)) if ev else 0.0,
                   "stress_drop_max": max([e["stress_drop"] for e in ev] or [0.0]),
                   "recurrence_mean": 700.0},
        "warnings": ["synthetic <warning> for the test"],
        "state_digest": "b" * 64,
    }


def timeseries(n=240):
    """Columns of a synthetic stick-slip time series (t = 0 sample included)."""
    t = np.linspace(0.0, 4000.0, n)
    mu_f = 2.4 * ((t / 700.0) % 1.0)
    e_h = 0.2 * np.floor(t / 700.0)
    cols = {
        "t": t, "dt": np.full(n, 0.1), "mu_f": mu_f, "plate_normal": np.full(n, 0.3),
        "plate_shear": 0.3 * mu_f, "E_ke": 1e-5 + 1e-3 * (mu_f < 0.1), "E_p": 0.1 * mu_f,
        "E_f": np.zeros(n), "E_v": 1.2 * e_h, "E_h": e_h, "E_h_neg": np.zeros(n),
        "W_ext": 1.3e-3 * t, "E_th": 6.2e-4 * t,
        "energy_error": np.where(t > 0, 1e-6 * (1 + np.sin(t / 100.0) ** 2), 0.0),
        "vmax": np.where(t > 0, 2.5e-4 + 8e-3 * (mu_f < 0.1), 0.0),
        "top_z": np.full(n, 54.5), "bottom_z": np.zeros(n), "contacts": np.full(n, 128.0),
        "bonds_broken": np.zeros(n), "fault_slip": 2 * 0.000254558 * t,
        "grain_slip_heat": np.zeros(n), "grain_centre_heat": np.zeros(n),
    }
    return {c: cols[c] for c in lsmio.COLUMNS}


def write_csv(path, cols):
    names = list(cols)
    with open(path, "w") as f:
        f.write(",".join(names) + "\n")
        for row in zip(*(cols[c] for c in names)):
            f.write(",".join(repr(float(x)) for x in row) + "\n")


def write_h5(path, cols):
    import h5py
    with h5py.File(path, "w") as f:
        g = f.create_group("timeseries")
        for name, v in cols.items():
            g.create_dataset(name, data=np.asarray(v))


def write_json(path, obj):
    with open(path, "w") as f:
        json.dump(obj, f, indent=1)


TOL = {"default": {"rel": 1e-12},
       "fields": {"run.wall_seconds": "ignore", "run.particle_steps_per_second": "ignore",
                  "state_digest": "exact", "energy.max_error": {"abs": 1e-9},
                  "heat.mu_h": {"rel": 1e-6, "abs": 1e-12}, "events.list": "ignore"}}


class CompareSummaries(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="lsm-cmp-")
        self.exp = summary()

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def files(self, actual, tol=TOL, expected=None):
        pe, pa, pt = (os.path.join(self.tmp, n) for n in ("e.json", "a.json", "t.json"))
        write_json(pe, self.exp if expected is None else expected)
        write_json(pa, actual)
        write_json(pt, tol)
        return pe, pa, pt

    def run_main(self, actual, tol=TOL, quiet=False, expected=None):
        """In-process run; returns (exit code, stdout lines, stderr)."""
        args = list(self.files(actual, tol, expected)) + (["--quiet"] if quiet else [])
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = compare_summaries.main(args)
            except SystemExit as e:
                rc = e.code
        return rc, out.getvalue().splitlines(), err.getvalue()

    def changed(self, path, value):
        s = copy.deepcopy(self.exp)
        *parents, last = path.split(".")
        d = s
        for k in parents:
            d = d[k]
        if value is KeyError:
            del d[last]
        else:
            d[last] = value
        return s

    def diff_paths(self, lines):
        return [ln.split(": ", 1)[0] for ln in lines[:-1]]

    # --- basic behaviour -------------------------------------------------------------------
    def test_identical_is_equal(self):
        rc, out, _ = self.run_main(copy.deepcopy(self.exp))
        self.assertEqual(rc, 0)
        self.assertEqual(len(out), 1)
        self.assertTrue(out[0].startswith("EQUAL"), out)

    def test_change_beyond_default_tolerance(self):
        rc, out, _ = self.run_main(self.changed("energy.E_v", 2.72 * (1 + 1e-9)))
        self.assertEqual(rc, 1)
        self.assertEqual(self.diff_paths(out), ["energy.E_v"])
        self.assertRegex(out[0], r"^energy\.E_v: expected 2\.72, actual \S+ "
                                 r"\(\|diff\| \S+ > tol \S+[;)]")
        self.assertTrue(out[-1].startswith("DIFFERENT"), out)

    def test_change_within_default_tolerance(self):
        rc, out, _ = self.run_main(self.changed("energy.E_v", 2.72 * (1 + 1e-14)))
        self.assertEqual(rc, 0, out)

    def test_default_is_exact_when_absent(self):
        tol = {"fields": {}}
        self.assertEqual(self.run_main(self.changed("energy.E_v", 2.72 * (1 + 1e-15)), tol)[0], 1)
        self.assertEqual(self.run_main(copy.deepcopy(self.exp), tol)[0], 0)

    # --- rules -----------------------------------------------------------------------------
    def test_exact_rule(self):
        rc, out, _ = self.run_main(self.changed("state_digest", "c" * 64))
        self.assertEqual(rc, 1)
        self.assertEqual(self.diff_paths(out), ["state_digest"])
        # An exact number: one ulp off is a difference even though the default would pass.
        tol = copy.deepcopy(TOL)
        tol["fields"]["energy.E_p"] = "exact"
        rc, out, _ = self.run_main(self.changed("energy.E_p", math.nextafter(0.376, 1)), tol)
        self.assertEqual(rc, 1)
        self.assertIn("exact", out[0])
        # Strings compare exactly whatever the rule.
        tol["fields"]["scenario.name"] = {"abs": 1e9}
        self.assertEqual(self.run_main(self.changed("scenario.name", "other"), tol)[0], 1)

    def test_ignore_rule(self):
        s = self.changed("run.wall_seconds", 99.0)
        s["run"]["particle_steps_per_second"] = 1.0
        s["events"]["list"] = s["events"]["list"][:1]        # ignored container, length differs
        rc, out, _ = self.run_main(s)
        self.assertEqual(rc, 0, out)
        self.assertIn("ignored", out[-1])
        # An ignored field may be missing on either side.
        self.assertEqual(self.run_main(self.changed("run.wall_seconds", KeyError))[0], 0)

    def test_abs_rule(self):
        self.assertEqual(self.run_main(self.changed("energy.max_error", 7.2e-06 + 5e-10))[0], 0)
        rc, out, _ = self.run_main(self.changed("energy.max_error", 7.2e-06 + 2e-9))
        self.assertEqual(rc, 1)
        self.assertEqual(self.diff_paths(out), ["energy.max_error"])
        self.assertIn("> tol 1e-09", out[0])

    def test_rel_rule(self):
        self.assertEqual(self.run_main(self.changed("heat.mu_h", 0.817 * (1 + 5e-7)))[0], 0)
        rc, out, _ = self.run_main(self.changed("heat.mu_h", 0.817 * (1 + 1e-5)))
        self.assertEqual(rc, 1)
        self.assertEqual(self.diff_paths(out), ["heat.mu_h"])

    def test_abs_or_rel_passes_if_either(self):
        tol = {"default": "exact", "fields": {"x": {"abs": 1e-12, "rel": 1e-6}}}
        e = {"x": 0.0}
        self.assertEqual(self.run_main({"x": 5e-13}, tol, expected=e)[0], 0)    # abs passes
        e = {"x": 1000.0}
        self.assertEqual(self.run_main({"x": 1000.0005}, tol, expected=e)[0], 0)  # rel passes
        self.assertEqual(self.run_main({"x": 1000.01}, tol, expected=e)[0], 1)    # neither

    def test_wildcard_rule(self):
        tol = copy.deepcopy(TOL)
        tol["fields"]["friction.*"] = {"rel": 1e-3}
        s = self.changed("friction.solves", 39786 + 10)                  # 2.5e-4 relative
        s["friction"]["klu"]["analyses"] = 14.01                         # nested, 7e-4
        self.assertEqual(self.run_main(s, tol)[0], 0)
        s["friction"]["klu"]["factorizations"] = 15                      # 7 % off
        rc, out, _ = self.run_main(s, tol)
        self.assertEqual((rc, self.diff_paths(out)), (1, ["friction.klu.factorizations"]))
        # The exact path wins over the wildcard.
        tol["fields"]["friction.solves"] = "exact"
        rc, out, _ = self.run_main(self.changed("friction.solves", 39787), tol)
        self.assertEqual((rc, self.diff_paths(out)), (1, ["friction.solves"]))
        # A wildcard does not leak into sibling sections.
        rc, out, _ = self.run_main(self.changed("energy.E_p", 0.376 * (1 + 1e-6)), tol)
        self.assertEqual((rc, self.diff_paths(out)), (1, ["energy.E_p"]))
        # "friction.*": "ignore" skips everything below, not the object itself.
        tol = {"default": {"rel": 1e-12}, "fields": {"friction.*": "ignore"}}
        s = copy.deepcopy(self.exp)
        s["friction"] = {"method": "cundall"}
        self.assertEqual(self.run_main(s, tol)[0], 0)
        rc, out, _ = self.run_main(self.changed("friction", KeyError), tol)
        self.assertEqual((rc, self.diff_paths(out)), (1, ["friction"]))

    def test_lists_elementwise(self):
        rc, out, _ = self.run_main(self.changed("heat.mu_h_window", [1100.0, 3900.5]))
        self.assertEqual((rc, self.diff_paths(out)), (1, ["heat.mu_h_window[1]"]))
        rc, out, _ = self.run_main(self.changed("heat.mu_h_window", [1100.0]))
        self.assertEqual((rc, self.diff_paths(out)), (1, ["heat.mu_h_window"]))
        self.assertIn("length", out[0])
        # A rule on the list applies to its elements; one on "list.field" to every element.
        tol = copy.deepcopy(TOL)
        tol["fields"]["heat.mu_h_window"] = {"abs": 1.0}
        self.assertEqual(self.run_main(self.changed("heat.mu_h_window", [1100.0, 3900.5]),
                                       tol)[0], 0)
        tol["fields"]["events.list"] = {"rel": 1e-12}
        tol["fields"]["events.list.stress_drop"] = {"rel": 1e-2}
        s = copy.deepcopy(self.exp)
        s["events"]["list"][2]["stress_drop"] = 1.7 * 1.001
        self.assertEqual(self.run_main(s, tol)[0], 0)
        s["events"]["list"][1]["heat"] = 1.0
        rc, out, _ = self.run_main(s, tol)
        self.assertEqual((rc, self.diff_paths(out)), (1, ["events.list[1].heat"]))

    def test_missing_field(self):
        rc, out, _ = self.run_main(self.changed("heat.eps_h", KeyError))
        self.assertEqual((rc, self.diff_paths(out)), (1, ["heat.eps_h"]))
        self.assertIn("missing", out[0])
        s = copy.deepcopy(self.exp)
        s["heat"]["new_field"] = 1.0
        rc, out, _ = self.run_main(s)
        self.assertEqual((rc, self.diff_paths(out)), (1, ["heat.new_field"]))
        self.assertIn("expected (missing)", out[0])

    def test_type_and_null(self):
        self.assertEqual(self.run_main(self.changed("mu_f.mean", None))[0], 1)
        self.assertEqual(self.run_main(self.changed("mu_f.mean", "1.69"))[0], 1)
        self.assertEqual(self.run_main(self.changed("bonds.broken", False))[0], 1)  # 0 vs false
        e = self.changed("mu_f.mean", None)
        self.assertEqual(self.run_main(copy.deepcopy(e), expected=e)[0], 0)

    def test_quiet_prints_only_verdict(self):
        rc, out, err = self.run_main(self.changed("energy.E_v", 3.0), quiet=True)
        self.assertEqual(rc, 1)
        self.assertEqual(len(out), 1)
        self.assertTrue(out[0].startswith("DIFFERENT"))

    # --- errors ----------------------------------------------------------------------------
    def test_bad_tolerance_files(self):
        bad = [[], {"default": "approx"}, {"default": {"abs": -1}}, {"default": {}},
               {"default": {"tol": 1}}, {"fields": {"a*b": "exact"}}, {"fields": []},
               {"fields": {"x": {"rel": "1e-3"}}}, {"field": {}}]
        for tol in bad:
            rc, out, err = self.run_main(copy.deepcopy(self.exp), tol)
            self.assertEqual(rc, 2, tol)
            self.assertIn("error", err)

    def test_exit_codes_cli(self):
        """The real command line: 0 equal, 1 different, 2 usage/IO error."""
        pe, pa, pt = self.files(self.changed("energy.E_v", 3.0))
        def cli(*args):
            return subprocess.run([PYTHON, COMPARE, *args], capture_output=True, text=True,
                                  timeout=60)
        self.assertEqual(cli(pe, pe, pt).returncode, 0)
        p = cli(pe, pa, pt)
        self.assertEqual(p.returncode, 1)
        self.assertIn("energy.E_v: expected 2.72, actual 3.0", p.stdout)
        self.assertEqual(cli(pe, os.path.join(self.tmp, "nope.json"), pt).returncode, 2)
        badjson = os.path.join(self.tmp, "bad.json")
        with open(badjson, "w") as f:
            f.write("{not json")
        p = cli(badjson, pa, pt)
        self.assertEqual(p.returncode, 2)
        self.assertIn("not valid JSON", p.stderr)
        self.assertEqual(cli(pe, pa, badjson).returncode, 2)
        self.assertEqual(cli(pe).returncode, 2)                          # usage
        # Without a tolerance file the built-in same-scenario rules compare (exactly).
        self.assertIn(cli(pe, pa).returncode, (0, 1))
        arr = os.path.join(self.tmp, "arr.json")
        write_json(arr, [1, 2])
        self.assertEqual(cli(arr, pa, pt).returncode, 2)                 # not a summary object


class LsmIO(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="lsm-io-")

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def test_csv_and_h5_agree_and_h5_preferred(self):
        cols = timeseries(50)
        write_csv(os.path.join(self.tmp, "timeseries.csv"), cols)
        ts = lsmio.load_timeseries(self.tmp)
        self.assertTrue(ts.source.endswith(".csv"))
        self.assertEqual(ts.columns, list(lsmio.COLUMNS))
        self.assertEqual(len(ts), 50)
        np.testing.assert_array_equal(ts["mu_f"], cols["mu_f"])
        write_h5(os.path.join(self.tmp, "timeseries.h5"), timeseries(30))
        ts = lsmio.load_timeseries(self.tmp)
        self.assertTrue(ts.source.endswith(".h5"))
        self.assertEqual(len(ts), 30)
        self.assertEqual(ts.columns, list(lsmio.COLUMNS))

    def test_errors(self):
        with self.assertRaises(lsmio.LsmIOError):
            lsmio.load_timeseries(self.tmp)
        with self.assertRaises(lsmio.LsmIOError):
            lsmio.load_summary(self.tmp)
        # Not a summary: report.py drew a full report, "no warnings" included, from {"foo": 1}.
        for bad, why in (({"foo": 1}, "format None"),
                         ({**summary(), "heat": None}, "'heat' is NoneType"),
                         ({k: v for k, v in summary().items() if k != "events"}, "'events' is missing")):
            write_json(os.path.join(self.tmp, "summary.json"), bad)
            with self.assertRaisesRegex(lsmio.LsmIOError, "not an lsm-runner summary.*" + why):
                lsmio.load_summary(self.tmp)
        write_json(os.path.join(self.tmp, "summary.json"), summary())
        self.assertEqual(lsmio.load_summary(self.tmp)["format"], "lsm-summary/1")
        os.remove(os.path.join(self.tmp, "summary.json"))

    def test_summary_sections_are_the_schemas_required(self):
        with open(os.path.join(os.path.dirname(ANALYSIS), "schemas", "summary.schema.json")) as f:
            schema = json.load(f)
        self.assertEqual(sorted(schema["required"]), sorted(["format", *lsmio.SUMMARY_SECTIONS]))
        self.assertEqual(schema["properties"]["format"]["const"], lsmio.SUMMARY_FORMAT)
        for key, kind in lsmio.SUMMARY_SECTIONS.items():
            self.assertEqual(schema["properties"][key]["type"],
                             "object" if kind is dict else "string", key)
        with open(os.path.join(self.tmp, "timeseries.csv"), "w") as f:
            f.write("t,dt\n0,0.1\n1,x\n")
        with self.assertRaisesRegex(lsmio.LsmIOError, "line 3"):
            lsmio.load_timeseries(self.tmp)


class Report(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="lsm-report-")

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def outdir(self, name, summ, csv=False, h5=False):
        d = os.path.join(self.tmp, name)
        os.makedirs(d)
        if summ is not None:
            write_json(os.path.join(d, "summary.json"), summ)
        if csv:
            write_csv(os.path.join(d, "timeseries.csv"), timeseries())
        if h5:
            write_h5(os.path.join(d, "timeseries.h5"), timeseries())
        return d

    def report(self, *args):
        return subprocess.run([PYTHON, REPORT, *args], capture_output=True, text=True,
                              timeout=120, env=ENV)

    def check_report(self, p, rdir, scenario="synthetic_fault"):
        self.assertEqual(p.returncode, 0, p.stderr)
        svgs = tuple(n[:-4] + ".svg" for n in PNGS)
        expected = [os.path.join(rdir, n) for n in PNGS + svgs + ("index.html",)]
        self.assertEqual(sorted(p.stdout.split()), sorted(expected))
        for f in expected[:len(PNGS)]:
            with open(f, "rb") as fh:
                self.assertEqual(fh.read(8), PNG_MAGIC, f)
        for f in expected[len(PNGS):-1]:  # vector copies for papers
            with open(f, encoding="utf-8") as fh:
                self.assertIn("<svg", fh.read(4096), f)
        with open(expected[-1], encoding="utf-8") as f:
            page = f.read()
        self.assertIn("data:image/png;base64", page)
        self.assertEqual(page.count("src='data:image/png;base64,"), 6)
        self.assertIn(scenario, page)
        # Self-contained: every src is a data URI, no links to other files or the network.
        self.assertEqual(re.findall(r"""(?:src|href)=['"](?!data:)""", page), [])
        self.assertNotIn("http://", page.replace("http://www.w3.org", ""))
        return page

    def test_same_scenario_rules_built_in(self):
        a = summary()
        b = copy.deepcopy(a)
        b["run"]["wall_seconds"] = a["run"]["wall_seconds"] * 3 + 1  # the invocation: ignored
        b["run"]["threads"] = 2
        with tempfile.TemporaryDirectory() as d:
            pa, pb = os.path.join(d, "a.json"), os.path.join(d, "b.json")
            for p, v in ((pa, a), (pb, b)):
                with open(p, "w") as f:
                    json.dump(v, f)
            r = subprocess.run([PYTHON, os.path.join(ROOT, "analysis", "compare_summaries.py"),
                                pa, pb], capture_output=True, text=True, env=ENV)
            self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
            b["energy"]["max_error"] = a["energy"]["max_error"] * (1 + 1e-15)  # physics: exact
            with open(pb, "w") as f:
                json.dump(b, f)
            r = subprocess.run([PYTHON, os.path.join(ROOT, "analysis", "compare_summaries.py"),
                                pa, pb], capture_output=True, text=True, env=ENV)
            self.assertEqual(r.returncode, 1, r.stdout + r.stderr)
            self.assertIn("energy.max_error", r.stdout)

    def test_energy_error_curve_stays_under_the_summary_maximum(self):
        # The plot and energy.max_error normalised differently (each sample by the scale so far,
        # the summary by the run's): the curve rose above its "max error" line.
        sys.path.insert(0, os.path.join(ROOT, "analysis"))
        import report as report_module
        w = np.linspace(0.0, 10.0, 101)          # |W_ext| grows: the scale so far grows
        imbalance = np.full_like(w, 1e-3)       # a constant imbalance
        e0 = 1.0
        ts = {"energy_error": imbalance / np.maximum(e0, w), "W_ext": w}
        s = {"energy": {"E0": e0, "max_error": 1e-3 / 10.0}}
        err = report_module.energy_error_on_summary_scale(ts, s)
        self.assertTrue(np.all(err <= s["energy"]["max_error"] * (1 + 1e-12)))
        self.assertAlmostEqual(float(err.max()), s["energy"]["max_error"], delta=1e-16)

    def test_report_from_csv(self):
        s = summary()
        try:
            import jsonschema
        except ImportError:
            jsonschema = None
        if jsonschema is not None:  # the synthetic summary is a valid summary.json
            with open(os.path.join(ROOT, "schemas", "summary.schema.json")) as f:
                jsonschema.validate(s, json.load(f))
        d = self.outdir("csv_run", s, csv=True)
        page = self.check_report(self.report(d), os.path.join(d, "report"))
        self.assertIn("synthetic &lt;warning&gt; for the test", page)
        self.assertIn("b" * 64, page)  # state_digest

    def test_report_with_time_in_seconds(self):
        # One model time unit is sqrt(9/8) r0 / Vp seconds (the model's P wave crosses
        # sqrt(9/8) r0 per unit, docs/MODEL.md): r0 = 1 mm in Eq. 92's 3 sqrt(3) km/s rock gives
        # 1.0607e-3 / 5196.15 = 2.041e-7 s.
        sys.path.insert(0, ANALYSIS)
        import report
        self.assertAlmostEqual(report.seconds_per_model_time(1e-3) / 2.0412e-7, 1.0, places=4)
        d = self.outdir("seconds_run", summary(), csv=True)
        page = self.check_report(self.report(d, "--particle-size", "0.001"),
                                 os.path.join(d, "report"))
        self.assertIn("1 model time unit = 2.041e-07 s", page)
        with open(os.path.join(d, "report", "mu_f.svg"), encoding="utf-8") as f:
            self.assertIn("t (s)", f.read())
        p = self.report(d, "--particle-size", "-1")
        self.assertEqual(p.returncode, 2)
        self.assertIn("must be positive", p.stderr)

    def test_report_from_h5_without_events(self):
        s = summary(events=0)
        s.pop("warnings")
        d = self.outdir("h5_run", s, h5=True)
        rdir = os.path.join(self.tmp, "elsewhere")
        page = self.check_report(self.report(d, "--out", rdir), rdir)
        self.assertIn("timeseries.h5", page)
        self.assertIn("no warnings", page)

    def test_report_errors(self):
        d = self.outdir("no_summary", None, csv=True)
        p = self.report(d)
        self.assertNotEqual(p.returncode, 0)
        self.assertIn("summary.json", p.stderr)
        d = self.outdir("no_timeseries", summary())
        p = self.report(d)
        self.assertNotEqual(p.returncode, 0)
        self.assertIn("time series", p.stderr)
        self.assertFalse(os.path.exists(os.path.join(d, "report")))


class RateState(unittest.TestCase):
    """analysis/rate_state.py on synthetic inputs made by the laws it fits."""

    def test_fit_recovers_a_b_dc_of_each_law(self):
        import rate_state
        rng = np.random.default_rng(19)
        a, b, dc, mu1, r = 0.012, 0.016, 0.5, 0.6, 10.0
        delta = np.linspace(0.0, 10.0, 2000)  # 20 D_c: the transient is over by the end
        noise = 5e-4  # ~ 1/8 of the step's direct effect a ln r
        for which in ("aging", "slip"):
            mu = rate_state.law(delta, mu1, a, b, dc, r, which) + rng.normal(0, noise, delta.size)
            val, err = rate_state.fit_step(delta, mu, r, which, mu1)
            # Gaussian noise: each estimate within 5 of its standard errors (a failure
            # probability ~6e-7 per parameter), and those errors below a tenth of the value
            # (the data determine it: 2000 points, noise 1/8 of a ln r).
            for name, true in (("a", a), ("b", b), ("D_c", dc)):
                self.assertLess(abs(val[name] - true), 5 * err[name], (which, name, val, err))
                self.assertLess(err[name], 0.1 * true, (which, name, val, err))

    def test_fit_recovers_a_b_dc_through_a_machine_spring(self):
        import rate_state
        rng = np.random.default_rng(1919)
        a, b, dc, mu1, r = 0.012, 0.016, 0.5, 0.6, 10.0
        # k = K / sigma_n per r0: 12.5 times the critical k_c = (b - a) / D_c = 0.008 (stable
        # sliding, a damped transient); the spring stretches a ln r / k = 0.28 r0 before the
        # fault reaches V2, comparable to D_c, so the series is far from the rigid law's.
        k = 0.1
        ramp = 0.05  # the load point's ramp, r0 (a schedule_ramp)
        delta = np.linspace(0.0, 10.0, 2000)
        noise = 5e-4
        for which in ("aging", "slip"):
            clean = rate_state.law_spring(delta, mu1, a, b, dc, r, which, k, ramp)
            # The spring makes mu continuous at the step (no jump of a ln r = 0.028): it starts
            # at mu_ss1 and ends at the new steady state mu_ss1 + (a - b) ln r.
            self.assertAlmostEqual(clean[0], mu1, delta=1e-12)
            self.assertAlmostEqual(clean[-1], mu1 + (a - b) * math.log(r), delta=1e-6)
            mu = clean + rng.normal(0, noise, delta.size)
            val, err = rate_state.fit_step(delta, mu, r, which, mu1, k, ramp)
            # Gaussian noise of s.d. noise: to first order the least-squares estimates are
            # normal about the truth with the covariance noise^2 (J^T J)^-1 that curve_fit
            # reports (noise estimated from the residuals), so 5 standard errors fail with a
            # probability ~6e-7 per parameter; the errors are below a tenth of the values
            # (2000 points, noise 1/8 of a ln r: the data determine the three).
            for name, true in (("a", a), ("b", b), ("D_c", dc)):
                self.assertLess(abs(val[name] - true), 5 * err[name], (which, name, val, err))
                self.assertLess(err[name], 0.1 * true, (which, name, val, err))
            # The rigid law cannot stand in: fitted to the same series it misses a by more than
            # 5 of its own errors (it needs the jump of a ln r the spring smooths out).
            rv, re = rate_state.fit_step(delta, mu, r, which, mu1)
            self.assertGreater(abs(rv["a"] - a), 5 * re["a"], (which, rv, re))

    def test_cycle_means_of_a_stick_slip_series(self):
        import rate_state
        # Two segments of a stick-slip run: mu_f = m + A sin(2 pi t / P) with P the time of
        # 2 r0 of relative travel (3,929 t.u. at 0.00024 Vp, 393 at 0.0024), sampled every 10,
        # and a transient (+1) in each segment's first cycle that the means must leave out.
        A, m1, m2, c = 0.1, 1.0, 1.5, 2.0
        v1, v2 = (v * rate_state.VP_MODEL for v in (0.00024, 0.0024))
        p1, p2 = c / (2 * v1), c / (2 * v2)
        nx, fn = 128, 0.0024
        J = 0.2 * nx * fn * 2 * v1 * p1
        segs = [{"t_start": 0.0, "t_end": 14000.0, "plate_speed_vp": 0.00024, "mu_f_steady": 0},
                {"t_start": 14000.0, "t_end": 17200.0, "plate_speed_vp": 0.0024,
                 "mu_f_steady": 0}]
        rows = []
        for t in np.arange(0.0, 17200.0, 10.0):
            g, m, p = (segs[0], m1, p1) if t < 14000 else (segs[1], m2, p2)
            first = t < g["t_start"] + (g["t_end"] - g["t_start"]) % p + p
            # The contacts' heat: h (0.55 slow, 0.45 fast) per unit of relative travel and of
            # the normal force on the nx plate particles, at the segment's speed (a heat rate
            # constant in each segment, continuous at the step).
            e_h = 0.55 * nx * fn * 2 * v1 * (min(t, 14000.0)) + (
                0.45 * nx * fn * 2 * v2 * (t - 14000.0) if t >= 14000 else 0.0)
            # The viscous loss: half the heat, and in the slow segment a burst of J per cycle 3
            # t.u. before each cycle's end (the slips' ringing, at the same phase of every
            # cycle: between two samples that end one cycle and start the next), worth 0.2 per
            # travel.
            bursts = sum(1 for q in range(4) if t >= 14000.0 - q * p1 - 3.0)
            rows.append({"t": t, "mu_f": m + A * math.sin(2 * math.pi * t / p) + first,
                         "E_h": e_h, "E_v": 0.5 * e_h + J * bursts})
        model = {"rows": 64, "viscosity": 0.0, "normal_force": fn, "nx": nx}
        cm = rate_state.cycle_means(rows, segs, c, model)
        # The cycles tile the window, so each holds one burst: 0.2 per travel over a cycle
        # measured between samples, P to within one sample interval (10 / P relative).
        self.assertAlmostEqual(cm[0.0]["mu_v"][0], 0.5 * 0.55 + 0.2, delta=0.2 * 10 / p1 + 1e-9)
        self.assertEqual([cm[0.0]["mu"][2], cm[14000.0]["mu"][2]], [2, 7])  # floor(T/P) - 1
        # A whole cycle of the sine averages to 0; sampled at 10 t.u. its window's mean is off
        # by at most A x 10 / P (one sample's share), 2.5e-3 at the fast P.
        for t0, m, p, h in ((0.0, m1, p1, 0.55), (14000.0, m2, p2, 0.45)):
            self.assertAlmostEqual(cm[t0]["mu"][0], m, delta=A * 10 / p)
            # A linear heat gives h in every cycle: rounding only (E_h of order 1).
            self.assertAlmostEqual(cm[t0]["mu_h"][0], h, delta=1e-9)
            if t0 > 0:
                self.assertAlmostEqual(cm[t0]["mu_v"][0], 0.5 * h, delta=1e-9)
        s = {"model": model, "schedule": {"segments": segs}}
        st = rate_state.velocity_steps(s, cm)[0]
        self.assertAlmostEqual(st["a_minus_b"], (m2 - m1) / math.log(10),
                               delta=2 * A * 10 / p2 / math.log(10))
        self.assertAlmostEqual(st["a_minus_b_heat"], -0.1 / math.log(10), delta=1e-9)

    def test_command_line_fit_takes_the_machine_from_the_summary(self):
        import rate_state
        # A run directory as lsm-runner writes it: a step 0.00024 -> 0.0024 Vp at t 4000 behind
        # a machine of K = 30 MPa/r0 at 150 MPa (k = 0.2 per r0), mu_f made by the aging law
        # through that spring without noise, sampled every 10 t.u.
        a, b, dc, mu1, K, sigma = 0.012, 0.016, 1.0, 0.6, 30.0, 150.0
        v2 = 0.0024 * rate_state.VP_MODEL
        t = np.arange(0.0, 8000.0, 10.0)
        late = t >= 4000
        mu = np.full(t.shape, mu1)
        mu[late] = rate_state.law_spring(2 * v2 * (t[late] - 4000), mu1, a, b, dc, 10.0,
                                         "aging", K / sigma)
        seg = lambda i, t0, t1, v: {"index": i, "t_start": t0, "t_end": t1,  # noqa: E731
                                    "plate_speed_vp": v, "sigma_n_mpa": sigma,
                                    "mu_f_steady": mu1, "mu_f_peak": mu1,
                                    "mu_f_peak_late": mu1}
        summary = {"model": {"rows": 128, "nx": 128, "viscosity": 0.0, "sigma_n_mpa": sigma,
                             "normal_force": 0.0024, "gouge": {"rows": 32}},
                   "machine": {"stiffness_mpa_per_r0": K},
                   "schedule": {"ramp": 0.0, "segments": [seg(0, 0.0, 4000.0, 0.00024),
                                                          seg(1, 4000.0, 8000.0, 0.0024)]}}
        d = tempfile.mkdtemp(prefix="lsm-rsf-")
        self.addCleanup(shutil.rmtree, d)
        # (the sections above over a whole summary's: the script reads only a summary)
        write_json(os.path.join(d, "summary.json"), {**globals()["summary"](), **summary})
        write_csv(os.path.join(d, "timeseries.csv"), {"t": t, "mu_f": mu})
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            self.assertEqual(rate_state.main([d, "--fit", "0", "--json"]), 0)
        f = json.loads(out.getvalue())["fit"]
        self.assertEqual(f["K_mpa_per_r0"], K)
        self.assertAlmostEqual(f["k_per_r0"], K / sigma, delta=1e-15)
        # No noise: the fit returns the law's parameters to the integration's tolerance
        # (rtol 1e-9 on a transient of 20 D_c; 1e-5 relative leaves room for curve_fit's stop).
        for name, true in (("a", a), ("b", b), ("D_c", dc)):
            self.assertAlmostEqual(f["values"][name], true, delta=1e-5 * true, msg=name)
        # Told the machine is rigid, the fit takes the closed form and misses a by far more
        # than the spring fit's tolerance (100 times it; measured: ~1e4 times).
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            rate_state.main([d, "--fit", "0", "--json", "--stiffness", "rigid"])
        f = json.loads(out.getvalue())["fit"]
        self.assertEqual(f["K_mpa_per_r0"], "rigid")
        self.assertGreater(abs(f["values"]["a"] - a), 100 * 1e-5 * a)

    def test_stiff_spring_approaches_the_rigid_law(self):
        import rate_state
        a, b, dc, mu1, r = 0.012, 0.016, 0.5, 0.6, 10.0
        delta = np.linspace(0.0, 10.0, 2001)
        for which in ("aging", "slip"):
            rigid = rate_state.law(delta, mu1, a, b, dc, r, which)
            stiff = rate_state.law_spring(delta, mu1, a, b, dc, r, which, 1e4)
            # k = 1e4 per r0: the spring lags the load point by at most a ln r / k = 2.8e-6 r0,
            # and mu's slope is at most b ln r / D_c = 0.074 per r0, so from delta = 0.005 on
            # (past the spring's rise) the two differ by ~2e-7; bound 1e-5.
            late = delta >= 0.005
            self.assertLess(float(np.max(np.abs(stiff[late] - rigid[late]))), 1e-5, which)
            self.assertAlmostEqual(stiff[0], mu1, delta=1e-12)  # no jump, however stiff

    def test_stiffness_from_the_summary(self):
        import rate_state
        model = {"rows": 64, "normal_force": 0.004811252243246881, "sigma_n_mpa": 300.0,
                 "gouge": {"rows": 0}}
        k, K = rate_state.machine_stiffness({"model": model}, 300.0)
        self.assertEqual((k, K), (math.inf, math.inf))  # no machine section: rigid
        s = {"model": model, "machine": {"stiffness_mpa_per_r0": 600.0}}
        k, K = rate_state.machine_stiffness(s, 300.0)
        self.assertEqual((k, K), (2.0, 600.0))  # K / sigma_n, per r0
        # In series with the blocks (502.9 MPa/r0: 1/124 per plate particle per r0, Eq. 92).
        kb = (1 / 124) * 300.0 / model["normal_force"]
        k, K = rate_state.machine_stiffness(s, 300.0, with_blocks=True)
        self.assertAlmostEqual(K, 1 / (1 / 600.0 + 1 / kb), places=9)
        k, K = rate_state.machine_stiffness(s, 300.0, override="rigid")
        self.assertEqual(K, math.inf)

    def test_steps_and_holds_from_the_summary(self):
        import rate_state
        # A synthetic schedule section: mu_ss = mu0 + (a-b) ln V + drag(V), peaks after holds
        # mu_p + beta log10(hold), the drag of 31 free rows per block (rows 64, nu 0.064).
        model = {"rows": 64, "viscosity": 0.064, "normal_force": 0.004811, "plate_speed": 0.0,
                 "gouge": {"rows": 0}}
        k = 31 * 0.064 * math.sqrt(9 / 8) / 0.004811
        amb, beta, mu_p = -0.04, 0.007, 2.47
        seg = lambda t0, t1, v, steady, peak, late=None: {  # noqa: E731
            "t_start": t0, "t_end": t1, "plate_speed_vp": v, "mu_f_steady": steady,
            "mu_f_peak": peak, "mu_f_peak_late": peak if late is None else late}
        mu_ss = lambda v: 1.7 + amb * math.log(v / 0.00024) + k * v  # noqa: E731
        segs = [seg(0, 100, 0.00024, mu_ss(0.00024), 2.63, mu_p),
                seg(100, 200, 0.0024, mu_ss(0.0024), 3.4),
                seg(200, 300, 0.00024, mu_ss(0.00024), 2.6, mu_p),
                seg(300, 310, 0.0, None, None),
                seg(310, 400, 0.00024, mu_ss(0.00024), mu_p + beta, mu_p),
                seg(400, 1400, 0.0, None, None),
                seg(1400, 1500, 0.00024, mu_ss(0.00024), mu_p + 3 * beta, mu_p)]
        s = {"model": model, "schedule": {"ramp": 0, "segments": segs}}
        steps = rate_state.velocity_steps(s)
        self.assertEqual(len(steps), 2)
        for st in steps:  # a few roundings of numbers of order 1 (2^-52 each), over ln 10
            self.assertAlmostEqual(st["a_minus_b_without_drag"], amb, delta=1e-13)
        hs = rate_state.holds(s)
        self.assertEqual([h["hold"] for h in hs], [10, 1000])
        got, _ = rate_state.healing_rate(hs)
        self.assertAlmostEqual(got, beta, delta=1e-13)


class EventStats(unittest.TestCase):
    """analysis/event_stats.py: the tail fit recovers a known exponent and refuses catalogues
    that cannot support one."""

    def test_recovers_the_exponent_of_a_power_law_sample(self):
        # 2,000 sizes drawn by the inverse CDF of a density ~ S^-2.5 above 1 (seeded). The
        # maximum-likelihood alpha has standard error (alpha - 1)/sqrt(n) = 0.034: the fit must
        # land within 3 of them, and S_min near the true lower edge.
        rng = np.random.default_rng(7)
        alpha = 2.5
        sizes = list(1.0 * (1.0 - rng.random(2000)) ** (-1.0 / (alpha - 1.0)))
        t = event_stats.fit_tail(sizes)
        self.assertTrue(t["supported"], t["reason"])
        self.assertLess(abs(t["alpha"] - alpha), 3.0 * (alpha - 1.0) / math.sqrt(t["n_tail"]))
        self.assertLess(t["s_min"], 2.0)
        self.assertGreater(t["decades"], 1.0)

    def test_two_sizes_do_not_support_a_power_law(self):
        # The E4 catalogue's shape: drops alternating 1.26 and 0.17, 30 events: too few, and
        # less than a decade.
        sizes = [1.26, 0.17] * 15
        t = event_stats.fit_tail(sizes)
        self.assertFalse(t["supported"])
        self.assertIn("events in the tail", t["reason"])

    def test_report_of_a_summary(self):
        summary = {"events": {"list": [
            {"stress_drop": 1.0, "heat": 1.0, "heat_theoretical": 2.0, "rolling_share": 0.1},
            {"stress_drop": 0.1, "heat": 0.5, "heat_theoretical": 1.0, "rolling_share": 0.3}]}}
        r = event_stats.catalogue_report(summary)
        self.assertEqual(r["count"], 2)
        self.assertAlmostEqual(r["decades"], 1.0, places=12)
        self.assertAlmostEqual(r["events_heat_over_theory"], 0.5, places=12)
        self.assertAlmostEqual(r["rolling_share_mean"], 0.2, places=12)


class StiffnessSweep(unittest.TestCase):
    """analysis/stiffness_sweep.py: the blocks' stiffness, the springs in series, the drops."""

    MODEL = {"rows": 64, "normal_force": 0.004811252243246881, "sigma_n_mpa": 300.0}

    def test_block_stiffness_of_the_flat_fault(self):
        import stiffness_sweep
        # Two blocks of 32 rows: 2 x 31 row spacings sqrt(3)/2 of lattice of shear modulus
        # sqrt(3)/4 (2D triangular lattice, k = r0 = 1): 1/124 per plate particle per r0.
        self.assertAlmostEqual(stiffness_sweep.block_stiffness(self.MODEL), 1 / 124, places=15)
        # In MPa/r0 by Eq. 92 (300 MPa -> 0.004811 per edge particle, MODEL.md's check value).
        kb = stiffness_sweep.block_stiffness(self.MODEL) / stiffness_sweep.per_mpa(self.MODEL)
        self.assertAlmostEqual(kb, 502.9, delta=0.1)

    def summary(self, machine):
        ev = [{"t_start": t, "t_end": t + 100, "slip": 1.0, "stress_drop_mpa": 400.0,
               "mu_peak": 2.5} for t in (1000.0, 3000.0, 5000.0)]
        s = {"model": self.MODEL, "events": {"list": ev}, "mu_f": {"mean": 1.8, "std": 0.5},
             "energy": {"max_error": 1e-5}}
        if machine is not None:
            s["machine"] = {"stiffness_mpa_per_r0": machine}
        return s

    def test_springs_in_series_and_the_static_drop(self):
        import stiffness_sweep
        kb = stiffness_sweep.block_stiffness(self.MODEL) / stiffness_sweep.per_mpa(self.MODEL)
        # mu_f 2.4 before each event, 1.9 after it: a static drop of 0.5 sigma_n = 150 MPa.
        t = [0.0, 999.0, 1101.0, 2999.0, 3101.0, 4999.0, 5101.0]
        mu = [0.0, 2.4, 1.9, 2.4, 1.9, 2.4, 1.9]
        r = stiffness_sweep.case_row(self.summary(kb), (t, mu))  # K = k_block: half of each
        self.assertAlmostEqual(r["k_eff_mpa_per_r0"], kb / 2, places=9)
        self.assertAlmostEqual(r["predicted_drop_mpa"], kb / 2, places=9)  # slip 1 r0
        self.assertAlmostEqual(r["static_drop_mpa"], 150.0, places=9)
        self.assertEqual(r["events"], 3)
        self.assertAlmostEqual(r["recurrence"], 2000.0, places=9)  # the events after the first
        rigid = stiffness_sweep.case_row(self.summary(None), (t, mu))
        self.assertEqual(rigid["K_mpa_per_r0"], "rigid")
        self.assertAlmostEqual(rigid["k_eff_mpa_per_r0"], kb, places=9)


class FaultHeat(unittest.TestCase):
    """analysis/fault_heat.py on a synthetic run whose faces slip at 2V (the synthetic time
    series' fault_slip): one upper particle resting on two lower ones (a triangle of the
    lattice, pairs at +-60 degrees) sliding at u with vertical speed vz, optionally a stuck pair
    elsewhere (static, at rest) and snapshots with the faces apart (no pair); every figure is
    then a closed form (tolerance: rounding)."""

    H = math.sqrt(3.0) / 2.0
    MU, NX, PLATE_NORMAL = 0.5, 4, 0.3
    V = summary()["model"]["plate_speed"]
    L = 0.02 + 0.05  # the two sliding pairs' mu N_p

    def run_dir(self, u, vz, limits=(0.02, 0.05), stuck=False, lower_first=False, apart=(),
                seam=False):
        import h5py
        d = tempfile.mkdtemp(prefix="lsm-fault-heat-")
        self.addCleanup(shutil.rmtree, d, True)
        s = summary()
        s["model"].update({"mu": self.MU, "nx": self.NX})
        write_json(os.path.join(d, "summary.json"), s)
        cols = timeseries()
        cols["plate_normal"] = np.full(len(cols["t"]), self.PLATE_NORMAL)
        write_csv(os.path.join(d, "timeseries.csv"), cols)
        os.mkdir(os.path.join(d, "snapshots"))
        # particles: 0 upper, 1 and 2 below it; 3 upper and 4 lower, touching and at rest
        P = np.array([[0.5, self.H, 0], [0, 0, 0], [1, 0, 0], [5.5, self.H, 0], [5.5, 0.0, 0]])
        if seam:  # the same triangle across the periodic seam (length nx = 4): x shifted by 3.5
            P[:3, 0] = (P[:3, 0] + 3.5) % self.NX
        V = np.zeros((5, 3))
        V[0, 0], V[0, 1] = u, vz
        cells = np.array([[1, 0] if lower_first else [0, 1], [0, 2], [3, 4]][:3 if stuck else 2],
                         dtype=np.int32)  # lower_first: a pair that names its lower particle first
        lim = np.array([limits[0], limits[1], 0.04][:len(cells)])
        e = (P[cells[:, 0], :2] - P[cells[:, 1], :2])
        e[:, 0] -= self.NX * np.round(e[:, 0] / self.NX)
        e /= np.hypot(e[:, 0], e[:, 1])[:, None]
        w = (V[cells[:, 0], 0] - V[cells[:, 1], 0]) * -e[:, 1] + \
            (V[cells[:, 0], 1] - V[cells[:, 1], 1]) * e[:, 0]
        F = -lim * np.sign(w)  # Coulomb: the dynamic value against the slip
        F[2:] = 0.01  # the stuck pair: any value within its limit, no slip
        state = np.array([0, 0, 1][:len(cells)], dtype=np.uint8)
        for k, t in enumerate((10.0, 11.0, 12.0)):
            n = 0 if k in apart else len(cells)
            with h5py.File(os.path.join(d, "snapshots", f"snap_{k:09d}.h5"), "w") as h:
                h.attrs["time"] = t
                h["positions"], h["velocity"] = P, V
                # the drawing leaves out a pair across the seam; /contacts holds every pair
                drawn = np.abs(P[cells[:n, 0], 0] - P[cells[:n, 1], 0]) < 0.5 * self.NX
                h.create_dataset("contact_cells", data=cells[:n][drawn].reshape(-1, 2))
                h["contact_friction_force"] = F[:n][drawn]
                h["contact_friction_limit"], h["contact_state"] = lim[:n][drawn], state[:n][drawn]
                if seam:  # (the other cases keep the older layout: no /contacts)
                    h.create_dataset("contacts/pairs", data=cells[:n].reshape(n, 2))
                    h["contacts/friction_force"], h["contacts/friction_limit"] = F[:n], lim[:n]
                    h["contacts/state"] = state[:n]
        return d, w

    def figures(self, d):
        import fault_heat
        out = os.path.join(d, "figures.json")
        with contextlib.redirect_stdout(io.StringIO()):
            self.assertEqual(fault_heat.main([d, "--snapshots", "--json", out]), 0)
        with open(out) as f:
            return json.load(f)[d]

    def geometric(self):
        # each sliding pair's rigid slip is 2V |t_x| = 2V sqrt(3)/2; theory counts mu N 2V,
        # N = nx * plate normal
        return self.L * self.H / (self.MU * self.NX * self.PLATE_NORMAL)

    def test_rigid_sliding_is_the_geometric_factor_alone(self):
        d, _ = self.run_dir(2 * self.V, 0.0)
        f = self.figures(d)["snapshots"]
        self.assertAlmostEqual(f["geometric"], self.geometric(), delta=1e-12)
        self.assertAlmostEqual(f["heat_per_slip"], self.geometric(), delta=1e-12)
        for key, value in (("local", 1.0), ("local_x_part", 1.0), ("local_z_part", 0.0),
                           ("backward_heat_share", 0.0), ("heat_over_sliding_load_slip", 1.0),
                           ("pair_slip_over_fault_slip", 1.0), ("sliding_fraction", 1.0)):
            self.assertAlmostEqual(f[key], value, delta=1e-12, msg=key)
        self.assertEqual(f["slipping_snapshots"], 3)
        self.assertEqual(f["snapshots_without_contacts"], 0)

    def test_a_pair_across_the_periodic_seam_counts(self):
        # The rigid sliding case moved across the seam: one of its two pairs is not drawn, so
        # the figures from the drawn pairs alone came out at about half.
        d, _ = self.run_dir(2 * self.V, 0.0, seam=True)
        f = self.figures(d)["snapshots"]
        self.assertAlmostEqual(f["geometric"], self.geometric(), delta=1e-12)
        self.assertAlmostEqual(f["heat_per_slip"], self.geometric(), delta=1e-12)
        self.assertAlmostEqual(f["local"], 1.0, delta=1e-12)

    def test_a_stuck_pair_makes_the_sliding_ones_slip_faster_than_the_faces(self):
        # the faces at 2V: the sliding pairs at 3V and the stuck one at 0 have that mean
        d, _ = self.run_dir(3 * self.V, 0.0, stuck=True)
        f = self.figures(d)["snapshots"]
        self.assertAlmostEqual(f["geometric"], self.geometric(), delta=1e-12)  # sliding pairs
        self.assertAlmostEqual(f["local"], 1.5, delta=1e-12)
        self.assertAlmostEqual(f["local_x_part"], 1.5, delta=1e-12)
        self.assertAlmostEqual(f["local_z_part"], 0.0, delta=1e-12)
        self.assertAlmostEqual(f["pair_slip_over_fault_slip"], 1.0, delta=1e-12)
        self.assertAlmostEqual(f["sliding_fraction"], 2 / 3, delta=1e-15)

    def test_vertical_motion_adds_slip_at_the_more_loaded_pair(self):
        u, vz, (l1, l2) = 2 * self.V, 1e-4, (0.02, 0.05)
        d, w = self.run_dir(u, vz, (l1, l2), lower_first=True)
        f = self.figures(d)["snapshots"]
        # |w| = u sqrt(3)/2 -+ vz/2 at the pairs to the lower left and lower right
        self.assertAlmostEqual(abs(w[0]), u * self.H - 0.5 * vz, delta=1e-18)
        extra = 0.5 * vz * (l2 - l1) / ((l1 + l2) * u * self.H)
        self.assertAlmostEqual(f["local"], 1.0 + extra, delta=1e-12)
        self.assertAlmostEqual(f["local_x_part"], 1.0, delta=1e-12)
        self.assertAlmostEqual(f["local_z_part"], extra, delta=1e-12)
        self.assertAlmostEqual(f["heat_per_slip"], f["geometric"] * f["local"], delta=1e-12)

    def test_a_pair_slipping_back_is_counted(self):
        u, vz, (l1, l2) = 2 * self.V, 2e-3, (0.02, 0.05)  # vz/2 > u sqrt(3)/2: pair 1 slips back
        d, w = self.run_dir(u, vz, (l1, l2), lower_first=True)
        f = self.figures(d)["snapshots"]
        back = l1 * abs(w[0]) / (l1 * abs(w[0]) + l2 * abs(w[1]))
        self.assertAlmostEqual(f["backward_heat_share"], back, delta=1e-12)
        self.assertAlmostEqual(f["local_x_part"] + f["local_z_part"],
                               f["local"] * (1.0 - 2.0 * back), delta=1e-12)

    def test_faces_apart_slip_without_heat(self):
        d, _ = self.run_dir(2 * self.V, 0.0, apart=(1,))  # the middle one of 3 equal gaps
        f = self.figures(d)["snapshots"]
        self.assertEqual(f["snapshots_without_contacts"], 1)
        self.assertAlmostEqual(f["heat_per_slip"], 2 / 3 * self.geometric(), delta=1e-12)
        self.assertAlmostEqual(f["local"], 1.0, delta=1e-12)
        self.assertAlmostEqual(f["pair_slip_over_fault_slip"], 2 / 3, delta=1e-12)

    def test_window_figures_from_the_time_series(self):
        d, _ = self.run_dir(2 * self.V, 0.0)
        f = self.figures(d)["window"]
        cols, s = timeseries(), summary()
        t = cols["t"]
        i0, i1 = np.searchsorted(t, 1100.0), np.searchsorted(t, 3900.0)
        N = self.NX * self.PLATE_NORMAL
        slip = cols["fault_slip"][i1] - cols["fault_slip"][i0]
        self.assertAlmostEqual(f["slip_over_2VT"], 1.0, delta=1e-12)  # fault_slip = 2 V t
        self.assertAlmostEqual(f["heat_per_slip"],
                               (cols["E_h"][i1] - cols["E_h"][i0]) / (self.MU * N * slip),
                               delta=1e-12)
        ev = [e for e in s["events"]["list"] if 1100.0 <= e["t_start"] <= 3900.0]
        self.assertEqual(f["events"], len(ev))
        self.assertAlmostEqual(f["event_slip_share"], sum(e["slip"] for e in ev) / slip,
                               delta=1e-12)

    def test_missing_snapshots_is_an_error(self):
        import fault_heat
        d, _ = self.run_dir(2 * self.V, 0.0)
        shutil.rmtree(os.path.join(d, "snapshots"))
        err = io.StringIO()
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            self.assertEqual(fault_heat.main([d, "--snapshots"]), 2)
        self.assertIn("fewer than two snapshots", err.getvalue())
        s = summary()  # a summary without the model's nx
        write_json(os.path.join(d, "summary.json"), s)
        err = io.StringIO()
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            self.assertEqual(fault_heat.main([d]), 2)
        self.assertIn("'nx'", err.getvalue())


class BadInput(unittest.TestCase):
    """Each script given what is not its input: exit 2 and a one-line error, no traceback, no
    figure or table that looks like a result (an adversarial pass found tracebacks, "events: 0"
    from {"foo": 1}, and a full report of it)."""

    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="lsm-bad-")
        self.notsummary = os.path.join(self.tmp, "notsummary")
        os.makedirs(self.notsummary)
        write_json(os.path.join(self.notsummary, "summary.json"), {"foo": 1})
        self.empty = os.path.join(self.tmp, "empty")
        os.makedirs(self.empty)
        # A mu sweep, finished: not a machine-stiffness sweep.
        self.musweep = os.path.join(self.tmp, "musweep")
        os.makedirs(os.path.join(self.musweep, "case_000"))
        write_json(os.path.join(self.musweep, "sweep_index.json"), {"format": "lsm-sweep-index/1",
                   "cases": [{"name": "case_000", "dir": "case_000", "index": 0,
                              "values": {"material.mu": 0.3}, "status": "completed"}]})
        write_json(os.path.join(self.musweep, "case_000", "summary.json"), summary())

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def refused(self, script, *args):
        r = subprocess.run([PYTHON, os.path.join(ANALYSIS, script), *args], capture_output=True,
                           text=True, cwd=self.tmp)
        self.assertEqual(r.returncode, 2, f"{script} {args}: {r.stdout}{r.stderr}")
        self.assertNotIn("Traceback", r.stderr, script)
        self.assertTrue(r.stderr.strip(), script)  # says why
        return r.stderr

    def test_scripts_refuse_what_is_not_their_input(self):
        self.assertIn("not an lsm-runner summary",
                      self.refused("event_stats.py", os.path.join(self.notsummary, "summary.json")))
        self.assertIn("not an lsm-runner summary", self.refused("report.py", self.notsummary))
        self.assertFalse(os.path.exists(os.path.join(self.notsummary, "report")))
        self.refused("rate_state.py", self.empty)
        self.refused("rate_state.py", os.path.join(self.tmp, "missing"))
        self.assertIn("not a validation table", self.refused(
            "check_validation.py", os.path.join(self.notsummary, "summary.json")))
        self.refused("check_validation.py", os.path.join(self.tmp, "missing.json"))
        self.refused("stiffness_sweep.py", self.empty)
        self.assertIn("not a machine-stiffness sweep",
                      self.refused("stiffness_sweep.py", self.musweep))
        self.refused("gouge_validation.py", "--e4", self.notsummary)


class ThreadScaling(unittest.TestCase):
    """bench/thread_scaling.py's summary: each set's 2-thread / 1-thread ratio, grouped by the
    round trip the probe measured after it (below the threshold: the fast regime)."""

    @staticmethod
    def one_set(psps1, psps2, round_trip):
        return {"threads1": {"psps": psps1}, "threads2": {"psps": psps2},
                "probe": {"round_trip_ns": round_trip}}

    def test_sets_are_grouped_by_their_round_trip(self):
        sets = [self.one_set(100.0, 170.0, 130.0), self.one_set(100.0, 150.0, 160.0),
                self.one_set(100.0, 180.0, 249.0), self.one_set(100.0, 90.0, 480.0),
                self.one_set(200.0, 160.0, 250.0)]
        s = thread_scaling.summarise(sets, 250.0)
        self.assertEqual(s["fast"]["sets"], 3)  # 130, 160, 249 ns: below the threshold
        self.assertEqual(s["slow"]["sets"], 2)  # 480 ns, and 250 ns (not below)
        self.assertEqual(s["all"]["sets"], 5)
        self.assertEqual(s["fast"]["median_ratio"], 1.7)  # of 1.7, 1.5, 1.8
        self.assertEqual(s["fast"]["min_ratio"], 1.5)
        self.assertEqual(s["fast"]["max_ratio"], 1.8)
        # an even count: the mean of the middle two
        self.assertEqual(s["slow"]["median_ratio"], (0.9 + 0.8) / 2)
        self.assertEqual(s["all"]["median_ratio"], 1.5)

    def test_a_regime_without_sets_has_no_median(self):
        s = thread_scaling.summarise([self.one_set(100.0, 120.0, 500.0)], 250.0)
        self.assertEqual(s["fast"], {"sets": 0, "median_ratio": None, "min_ratio": None,
                                     "max_ratio": None})
        self.assertEqual(s["slow"]["median_ratio"], 1.2)


if __name__ == "__main__":
    unittest.main(verbosity=2)
