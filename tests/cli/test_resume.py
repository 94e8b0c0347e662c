#!/usr/bin/python3
"""Resume tests: interrupted (SIGTERM, SIGKILL) and resumed runs end in the same State digest
and the same summary (apart from invocation fields) as an uninterrupted run; a damaged newest
checkpoint falls back to an older one; a changed scenario is refused; a finished run extends;
a gouge resumed between samples keeps its grains' cumulative rotation and contact split bit for
bit (summary, time series, snapshots).

    /usr/bin/python3 tests/cli/test_resume.py RUNNER SOURCE_DIR
"""
import glob
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest

RUNNER = SRC = None
BASE = ["--quiet", "--set", "geometry.nx=32", "--set", "geometry.block_rows=16",
        "--set", "loading.plate_speed_vp=0.003", "--set", "time.duration=12000",
        "--set", "checkpoint.every_model_time=500", "--set", "checkpoint.keep=3"]


def runner(out, *extra, **kw):
    return subprocess.Popen([RUNNER, os.path.join(SRC, "scenarios", "flat_fault.yaml"), "--out", out,
                             *BASE, *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def finish(p):
    out, err = p.communicate(timeout=900)
    return p.returncode, err


def summary(out):
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


def checkpoints(out):
    return sorted(glob.glob(os.path.join(out, "checkpoints", "ckpt_*.h5")))


def wait_for_checkpoints(out, n, proc, limit=300):
    t0 = time.time()
    while len(checkpoints(out)) < n:
        if proc.poll() is not None or time.time() - t0 > limit:
            raise AssertionError("run ended before %d checkpoints" % n)
        time.sleep(0.02)


class Resume(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="lsm-resume-")
        cls.ref = os.path.join(cls.tmp, "ref")
        rc, err = finish(runner(cls.ref))
        assert rc == 0, err
        cls.ref_summary = summary(cls.ref)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def same_as_reference(self, out):
        s = summary(out)
        self.assertEqual(s["state_digest"], self.ref_summary["state_digest"])
        cmp = subprocess.run(["/usr/bin/python3", os.path.join(SRC, "analysis", "compare_summaries.py"),
                              os.path.join(self.ref, "summary.json"), os.path.join(out, "summary.json"),
                              os.path.join(SRC, "tests", "cli", "resume_tolerances.json")],
                             capture_output=True, text=True)
        self.assertEqual(cmp.returncode, 0, cmp.stdout + cmp.stderr)
        return s

    def test_sigterm_checkpoints_exits_5_and_resume_is_bit_exact(self):
        out = os.path.join(self.tmp, "term")
        p = runner(out)
        wait_for_checkpoints(out, 2, p)
        p.send_signal(signal.SIGTERM)
        rc, err = finish(p)
        self.assertEqual(rc, 5, err)
        self.assertIn("--resume", err)
        self.assertFalse(os.path.exists(os.path.join(out, "summary.json")))
        rc, err = finish(runner(out, "--resume"))
        self.assertEqual(rc, 0, err)
        s = self.same_as_reference(out)
        self.assertEqual(s["run"]["resumes"], 1)
        self.assertGreater(s["run"]["resumed_from_step"], 0)

    def test_sigkill_at_a_random_instant_then_resume_is_bit_exact(self):
        rng = random.Random(4)
        for trial in range(2):
            out = os.path.join(self.tmp, f"kill{trial}")
            p = runner(out)
            wait_for_checkpoints(out, 1, p)
            time.sleep(rng.uniform(0.0, 1.0))
            p.kill()
            p.communicate()
            # Whatever instant the kill hit, no temporary file carries a checkpoint's name.
            for c in checkpoints(out):
                self.assertNotIn(".tmp", c)
            rc, err = finish(runner(out, "--resume"))
            self.assertEqual(rc, 0, err)
            self.same_as_reference(out)

    def test_damaged_newest_checkpoint_falls_back_to_an_older_one(self):
        out = os.path.join(self.tmp, "damaged")
        p = runner(out)
        wait_for_checkpoints(out, 3, p)
        p.send_signal(signal.SIGTERM)
        self.assertEqual(finish(p)[0], 5)
        newest = checkpoints(out)[-1]
        with open(newest, "r+b") as f:
            f.truncate(os.path.getsize(newest) // 3)
        rc, err = finish(runner(out, "--resume"))
        self.assertEqual(rc, 0, err)
        self.assertIn("unusable", err)
        self.same_as_reference(out)

    def test_changed_scenario_is_refused_but_duration_may_grow(self):
        out = os.path.join(self.tmp, "change")
        shutil.copytree(self.ref, out)
        rc, err = finish(runner(out, "--resume", "--set", "material.mu=0.5"))
        self.assertEqual(rc, 2, err)
        self.assertIn("material.mu", err)
        # Extend the finished run: equals a run that went to the longer duration at once.
        rc, err = finish(runner(out, "--resume", "--set", "time.duration=14000"))
        self.assertEqual(rc, 0, err)
        longer = os.path.join(self.tmp, "longer")
        rc, err = finish(runner(longer, "--set", "time.duration=14000"))
        self.assertEqual(rc, 0, err)
        self.assertEqual(summary(out)["state_digest"], summary(longer)["state_digest"])

    def test_checkpoint_from_before_a_new_key_resumes_when_the_key_has_its_default(self):
        # A checkpoint written before a scenario key existed lacks it in its resolved
        # document; resuming treats it as the key's default (what the older program ran with)
        # and refuses once the key is set to anything else.
        import hashlib
        import h5py
        out = os.path.join(self.tmp, "newkey")
        shutil.copytree(self.ref, out)
        newest = checkpoints(out)[-1]
        import numpy as np
        with h5py.File(newest, "r+") as f:
            resolved = json.loads(bytes(f["scenario_resolved"][()]))  # a byte dataset (format 5)
            del resolved["geometry"]["seed"]
            del f["scenario_resolved"]
            f["scenario_resolved"] = np.frombuffer(json.dumps(resolved).encode(), dtype=np.uint8)
        with open(newest, "rb") as f:
            digest = hashlib.sha256(f.read()).hexdigest()
        with open(newest + ".sha256", "w") as f:
            f.write(digest + "\n")
        rc, err = finish(runner(out, "--resume", "--set", "geometry.seed=2"))
        self.assertEqual(rc, 2, err)
        self.assertIn("geometry.seed", err)
        rc, err = finish(runner(out, "--resume", "--set", "time.duration=12500"))
        self.assertEqual(rc, 0, err)
        self.assertGreater(summary(out)["run"]["resumed_from_step"], 0)

    def test_resume_with_a_duration_the_run_has_passed_is_refused(self):
        # The finished reference ends at t >= 12,000 with its last checkpoint there. Resumed
        # with 5,000 it said "completed" at t = 12,000 under a scenario hashed for 5,000.
        out = os.path.join(self.tmp, "shorter")
        shutil.copytree(self.ref, out)
        before = open(os.path.join(out, "summary.json")).read()
        rc, err = finish(runner(out, "--resume", "--set", "time.duration=5000"))
        self.assertEqual(rc, 2, err)
        self.assertRegex(err, r":1:\d+: time\.duration: 5000 is shorter than the run has already gone")
        self.assertEqual(open(os.path.join(out, "summary.json")).read(), before)  # untouched
        # The same duration (a checkpoint one step past it) and a longer one still resume.
        rc, err = finish(runner(out, "--resume", "--set", "time.duration=12500"))
        self.assertEqual(rc, 0, err)

    def test_a_fresh_run_leaves_nothing_of_an_earlier_run_beside_it(self):
        # A finished run's directory without its checkpoints, then a fresh run there that fails:
        # the old summary went, but its time series and snapshots stayed beside the failure.
        out = os.path.join(self.tmp, "stale")
        rc, err = finish(runner(out, "--set", "time.duration=600", "--set",
                                "output.snapshot_interval=100"))
        self.assertEqual(rc, 0, err)
        self.assertTrue(glob.glob(os.path.join(out, "snapshots", "snap_*.h5")))
        shutil.rmtree(os.path.join(out, "checkpoints"))
        rc, err = finish(runner(out, "--set", "time.duration=600", "--set", "time.policy=fixed",
                                "--set", "time.dt=0.83", "--set", "time.allow_unstable_dt=true"))
        self.assertEqual(rc, 3, err)  # blows up
        failed_at = float(err.split(", t = ")[1].split(":")[0])
        left = sorted(os.listdir(out))
        for name in ("summary.json", "timeseries.csv", "timeseries.h5"):
            self.assertNotIn(name, left)
        # Only the failed run's own snapshots (written up to its failure) remain, and its index
        # names only them.
        import h5py
        snaps = sorted(glob.glob(os.path.join(out, "snapshots", "snap_*.h5")))
        self.assertTrue(snaps)
        for f in snaps:
            with h5py.File(f) as h:
                self.assertLessEqual(float(h.attrs["time"]), failed_at, f)
        with open(os.path.join(out, "snapshots.xdmf")) as f:
            self.assertEqual(f.read().count("<Time "), len(snaps))

    def test_second_runner_on_the_same_directory_is_refused(self):
        out = os.path.join(self.tmp, "locked")
        p = runner(out)
        wait_for_checkpoints(out, 1, p)
        rc, err = finish(runner(out))
        self.assertEqual(rc, 4, err)
        self.assertIn("another lsm-runner", err)
        p.kill()
        p.communicate()


# The golden gouge (tests/golden/cases.json, gouge_grains): 24 x (5 + 6 + 5), driven fast so that
# its grains turn by more than pi within 355 time units (the whole-turn memory matters).
GOUGE = ["geometry.nx=24", "geometry.block_rows=5", "geometry.gouge.rows=6", "geometry.seed=3",
         "material.mu=0.42", "material.r_break.block=unbreakable",
         "material.r_break.between_grains=1.01", "material.r_break.gouge_block=unbreakable",
         "loading.sigma_n_mpa=150", "loading.plate_speed_vp=0.02", "time.policy=fixed",
         "time.dt=0.1", "time.duration=400", "checkpoint.every_model_time=100",
         "output.snapshot_interval=100"]


def flat_fault_with(sets, out, *extra):
    """lsm-runner on the flat fault with `sets` applied (--set each), quietly, to completion."""
    args = [RUNNER, os.path.join(SRC, "scenarios", "flat_fault.yaml"), "--out", out, "--quiet"]
    for s in sets:
        args += ["--set", s]
    return subprocess.run(args + list(extra), capture_output=True, text=True, timeout=600)


def gouge(out, *extra):
    return flat_fault_with(GOUGE, out, *extra)


class GougeResume(unittest.TestCase):
    def test_resumed_between_samples_keeps_the_grains_bit_exact(self):
        import h5py
        import numpy as np
        tmp = tempfile.mkdtemp(prefix="lsm-resume-gouge-")
        try:
            ref, res = os.path.join(tmp, "ref"), os.path.join(tmp, "res")
            r = gouge(ref)
            self.assertEqual(r.returncode, 0, r.stderr)
            # The first leg ends at 355, between the samples at 350 and 360 (interval 10), when
            # a grain has turned past pi: its angle has wrapped, the checkpoint's whole turns count.
            r = gouge(res, "--set", "time.duration=355")
            self.assertEqual(r.returncode, 0, r.stderr)
            with h5py.File(os.path.join(res, "snapshots", "snap_final.h5")) as f:
                self.assertGreater(np.nanmax(np.abs(np.asarray(f["grain_rotation"]))), np.pi)
            r = gouge(res, "--resume")
            self.assertEqual(r.returncode, 0, r.stderr)
            a, b = summary(ref), summary(res)
            import jsonschema
            with open(os.path.join(SRC, "schemas", "summary.schema.json")) as f:
                jsonschema.validate(a, json.load(f))  # the grains section is in the schema
            self.assertEqual(b["run"]["resumes"], 1)
            self.assertEqual(a["grains"], b["grains"])  # JSON doubles: 17 digits, bit for bit
            self.assertEqual(a["state_digest"], b["state_digest"])
            with open(os.path.join(ref, "timeseries.csv")) as f, \
                    open(os.path.join(res, "timeseries.csv")) as g:
                self.assertEqual(f.read(), g.read())
            for name in ("snap_000000002.h5", "snap_000000003.h5", "snap_000000004.h5"):
                pa, pb = (os.path.join(d, "snapshots", name) for d in (ref, res))
                with h5py.File(pa) as fa, h5py.File(pb) as fb:
                    for ds in ("grain_rotation", "grain_angular_velocity"):
                        self.assertEqual(np.asarray(fa[ds]).tobytes(), np.asarray(fb[ds]).tobytes(),
                                         name + ":" + ds)
                        self.assertTrue(np.isfinite(np.asarray(fa[ds])).any())
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


# A loading schedule (loading.schedule): a slide, a hold at a lower normal stress and reversed
# shear at twice the speed, ramped over 5 time units; the first leg ends inside the hold.
SCHEDULE = ["geometry.nx=16", "geometry.block_rows=6", "loading.plate_speed_vp=0.003",
            "output.snapshot_interval=0", "loading.schedule_ramp=5",
            "loading.schedule=[{duration: 100}, {duration: 100, plate_speed_vp: 0, sigma_n_mpa: 200},"
            " {duration: 100, plate_speed_vp: -0.006}]", "time.duration=300"]


def scheduled(out, *extra):
    return flat_fault_with(SCHEDULE, out, *extra)


class ScheduleResume(unittest.TestCase):
    def assert_refused_on_resume(self, out, key, value):
        """A resume of `out` (extended to 400 units) with `key` changed fails, naming the key."""
        r = scheduled(out, "--resume", "--set", "time.duration=400", "--set", f"{key}={value}")
        self.assertNotEqual(r.returncode, 0)
        self.assertIn(key, r.stderr)

    def test_resumed_inside_a_hold_crosses_the_next_boundary_bit_exact(self):
        tmp = tempfile.mkdtemp(prefix="lsm-resume-schedule-")
        try:
            ref, res = os.path.join(tmp, "ref"), os.path.join(tmp, "res")
            r = scheduled(ref)
            self.assertEqual(r.returncode, 0, r.stderr)
            r = scheduled(res, "--set", "time.duration=150")
            self.assertEqual(r.returncode, 0, r.stderr)
            r = scheduled(res, "--resume")
            self.assertEqual(r.returncode, 0, r.stderr)
            a, b = summary(ref), summary(res)
            self.assertEqual(b["run"]["resumes"], 1)
            self.assertGreater(b["run"]["resumed_from_step"], 0)
            self.assertEqual(a["state_digest"], b["state_digest"])
            self.assertEqual(a["schedule"], b["schedule"])  # JSON doubles: 17 digits
            self.assertEqual(a["events"], b["events"])
            # The schedule is part of the run: a changed one is refused on resume.
            self.assert_refused_on_resume(res, "loading.schedule", "[{duration: 100}]")
        finally:
            shutil.rmtree(tmp, ignore_errors=True)

    def test_with_a_machine_spring_resumed_inside_the_hold_is_bit_exact(self):
        # The same schedule with the top plate on a spring (loading.machine_stiffness_mpa_per_r0,
        # 1250 MPa/r0 = 0.02 per plate particle per r0: stretched by ~0.5 r0 by the fault's
        # shear): the spring's memory, the plate's unwrapped displacement, is in the checkpoint.
        tmp = tempfile.mkdtemp(prefix="lsm-resume-spring-")
        spring = ["--set", "loading.machine_stiffness_mpa_per_r0=1250"]
        try:
            ref, res = os.path.join(tmp, "ref"), os.path.join(tmp, "res")
            r = scheduled(ref, *spring)
            self.assertEqual(r.returncode, 0, r.stderr)
            r = scheduled(res, *spring, "--set", "time.duration=150")
            self.assertEqual(r.returncode, 0, r.stderr)
            r = scheduled(res, *spring, "--resume")
            self.assertEqual(r.returncode, 0, r.stderr)
            a, b = summary(ref), summary(res)
            self.assertEqual(b["run"]["resumes"], 1)
            self.assertEqual(a["state_digest"], b["state_digest"])
            self.assertEqual(a["machine"], b["machine"])
            self.assertGreater(abs(a["machine"]["extension"]), 0.01)  # the spring is loaded
            # The stiffness is part of the run: another one is refused on resume.
            self.assert_refused_on_resume(res, "loading.machine_stiffness_mpa_per_r0", "2500")
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    RUNNER, SRC = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    unittest.main(argv=[sys.argv[0], "-v"])
