#!/usr/bin/python3
"""Stability at the extremes of every parameter (issue 4): short runs of a small flat fault
driven fast enough to slip. Stable cases must finish with finite numbers and an energy error
within the paper's 1 % (Appendix: "in all three methods, the total energy remains constant
to within 1 %"); unstable ones must stop with exit code 3, a message naming step, time and
cause, and the last good checkpoint intact.

    /usr/bin/python3 tests/cli/test_extremes.py RUNNER SOURCE_DIR
"""
import glob
import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

RUNNER = SRC = None
BASE = ["--quiet", "--set", "geometry.nx=16", "--set", "geometry.block_rows=6",
        "--set", "loading.plate_speed_vp=0.003", "--set", "time.duration=1500",
        "--set", "material.r_break.block=unbreakable"]


class Extremes(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="lsm-extremes-")

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def run_case(self, name, *sets):
        out = os.path.join(self.tmp, name)
        args = [RUNNER, os.path.join(SRC, "scenarios", "flat_fault.yaml"), "--out", out, *BASE]
        for s in sets:
            args += ["--set", s]
        p = subprocess.run(args, capture_output=True, text=True, timeout=600)
        return p.returncode, p.stderr, out

    def stable(self, name, *sets, bound=1e-2):
        rc, err, out = self.run_case(name, *sets)
        self.assertEqual(rc, 0, f"{name}: {err}")
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        print(f"[measured] {name}: energy error {s['energy']['max_error']:.3g}, eps_h {s['heat']['eps_h']:.3g}, "
              f"unconverged {s['friction']['unconverged_solves']}, events {s['events']['count']}", flush=True)
        self.assertLess(s["energy"]["max_error"], bound, name)
        return s

    def test_mu_extremes(self):
        for mu in ("0", "0.01", "3.2"):
            s = self.stable(f"mu{mu}", f"material.mu={mu}")
            self.assertEqual(s["friction"]["unconverged_solves"], 0)
        self.assertEqual(s["friction"]["solves"] > 0, True)

    def test_sigma_n_extremes(self):
        for sn in ("1", "25", "1470", "5000"):
            self.stable(f"sn{sn}", f"loading.sigma_n_mpa={sn}")

    def test_r_break_extremes(self):
        for rb in ("1.01", "1.5"):
            self.stable(f"rb{rb}", f"material.r_break.block={rb}")

    def test_cundall_stiff_spring_with_and_without_eq38(self):
        # With the bound: dt = 0.05 < 2 * 2c sqrt(M/(2 K_s)) = 0.0566 for K_s = 100, c = 0.2.
        self.stable("ks100_bounded", "friction.method=cundall", "friction.cundall.ks=100",
                    "time.policy=fixed", "time.dt=0.05")
        # Without it (dt = 0.2): warned and counted; it must either finish or stop cleanly.
        rc, err, out = self.run_case("ks100_unbounded", "friction.method=cundall", "friction.cundall.ks=100",
                                     "time.policy=fixed", "time.dt=0.2")
        self.assertIn(rc, (0, 3), err)
        self.assertIn("Eq. 38", err + (open(os.path.join(out, "summary.json")).read() if rc == 0 else ""))
        if rc == 3:
            self.assertIn("numerical failure at step", err)

    def test_dt_just_below_and_above_the_lattice_limit(self):
        # Just below 2/sqrt(6) = 0.8165 the lattice is stable, but the Verlet energy band
        # (w dt/2)^2 / (1 - (w dt/2)^2) of the top mode w = sqrt(6) is ~60: no 1 % promise,
        # only finite numbers within the blow-up limits.
        rc, err, out = self.run_case("dt0.81", "time.policy=fixed", "time.dt=0.81", "time.allow_unstable_dt=true")
        self.assertEqual(rc, 0, err)
        # Just above: the run must blow up, stop with exit 3 and keep the last checkpoint.
        rc, err, out = self.run_case("dt0.83", "time.policy=fixed", "time.dt=0.83", "time.allow_unstable_dt=true",
                                     "checkpoint.every_model_time=50")
        self.assertEqual(rc, 3, err)
        self.assertRegex(err, r"numerical failure at step \d+, t = [0-9.]+: ")
        self.assertFalse(os.path.exists(os.path.join(out, "summary.json")))
        ck = sorted(glob.glob(os.path.join(out, "checkpoints", "ckpt_*.h5")))
        self.assertTrue(ck, "a checkpoint from before the blow-up must remain")
        import h5py
        with h5py.File(ck[-1]) as f:
            self.assertEqual(f.attrs["format"], "lsm-checkpoint")
            failed_step = int(err.split("at step ")[1].split(",")[0])
            self.assertLess(int(f.attrs["step"]), failed_step)
        # Without the explicit switch the same dt is refused up front (exit 2).
        rc, err, _ = self.run_case("dt0.83_refused", "time.policy=fixed", "time.dt=0.83")
        self.assertEqual(rc, 2, err)
        self.assertIn("2/sqrt(6)", err)


if __name__ == "__main__":
    RUNNER, SRC = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    unittest.main(argv=[sys.argv[0], "-v"])
