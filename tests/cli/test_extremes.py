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
        # At mu 3.2 the fault never slips: the unbreakable blocks take all of the plates' travel
        # as shear, 2 V t / height ~ 0.33 at t = 500. Sheared for the whole 1,500 units (~1.0)
        # the lattice folds until a particle passes its plate row (test_lattice_collapse_...).
        for mu, duration in (("0", "1500"), ("0.01", "1500"), ("3.2", "500")):
            s = self.stable(f"mu{mu}", f"material.mu={mu}", f"time.duration={duration}")
            self.assertEqual(s["friction"]["unconverged_solves"], 0)
        self.assertEqual(s["friction"]["solves"] > 0, True)

    def collapsed(self, name, *sets):
        """A run whose lattice gives way between the plates: exit 3 naming it, no summary. The
        energy ledger cannot see this (the load's work on a plate in free flight is booked as
        W_ext), so before the plate checks such runs reported "completed"."""
        rc, err, out = self.run_case(name, *sets)
        self.assertEqual(rc, 3, f"{name}: {err}")
        self.assertRegex(err, r"numerical failure at step \d+, t = [0-9.]+: ")
        self.assertRegex(err, r"(beyond a plate row|has passed the bottom plate|plate's speed)")
        self.assertIn("the lattice between the plates gave way", err)
        self.assertFalse(os.path.exists(os.path.join(out, "summary.json")))
        return err

    def test_lattice_collapse_is_stopped(self):
        # Sheared to ~1.0 (mu 3.2 for 1,500 units, above): the old runner said "completed" with
        # the top plate below the bottom one at the end.
        self.collapsed("mu3.2_long", "material.mu=3.2")
        # 30,000 MPa: F_n = 0.48 per plate particle, a uniaxial strain of 37 % (F_n / C11):
        # the plates are pushed through their blocks within ~10 time units. Warned up front.
        self.collapsed("sn30000", "loading.sigma_n_mpa=30000", "time.duration=200")
        p = subprocess.run([RUNNER, os.path.join(SRC, "scenarios", "flat_fault.yaml"), "--check",
                            "--set", "loading.sigma_n_mpa=30000"], capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn("warning: loading.sigma_n_mpa: the normal load F_n = 0.481125", p.stderr)
        self.assertIn("compresses the lattice by 37 % along z", p.stderr)

    def test_normal_load_eq92_cannot_give_is_refused(self):
        # Eq. 92's F_n = 9/(4 sqrt 3) sigma_n / (rho Vp^2): keys each in range, a force that is
        # not finite and positive (Vp^2 overflows), or a strain above the lattice's height.
        for name, key, sets in (("vp_huge", "loading.vp_km_s", ["loading.vp_km_s=1e300"]),
                                ("rho_tiny", "loading.sigma_n_mpa", ["loading.rho_kg_m3=1e-300"]),
                                ("sn_1e5", "loading.sigma_n_mpa", ["loading.sigma_n_mpa=100000"])):
            rc, err, out = self.run_case(name, *sets)
            self.assertEqual(rc, 2, f"{name}: {err}")
            self.assertRegex(err, r":\d+:\d+: " + key.replace(".", r"\.") + ": ", name)
            self.assertFalse(os.path.exists(os.path.join(out, "summary.json")), name)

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
            self.assertEqual(f.attrs["format"], b"lsm-checkpoint")  # fixed-length: bytes
            failed_step = int(err.split("at step ")[1].split(",")[0])
            self.assertLess(int(f.attrs["step"]), failed_step)
        # Without the explicit switch the same dt is refused up front (exit 2).
        rc, err, _ = self.run_case("dt0.83_refused", "time.policy=fixed", "time.dt=0.83")
        self.assertEqual(rc, 2, err)
        self.assertIn("2/sqrt(6)", err)


if __name__ == "__main__":
    RUNNER, SRC = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    unittest.main(argv=[sys.argv[0], "-v"])
