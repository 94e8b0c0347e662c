#!/usr/bin/python3
"""Sweeps: a two-case sweep runs its cases in parallel processes, writes an index listing
both, skips finished cases on a re-run, resumes interrupted ones bit for bit, and emits a
Slurm job-array script with the same layout.

    /usr/bin/python3 tests/cli/test_sweep.py RUNNER SOURCE_DIR
"""
import glob
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest

RUNNER = SRC = None
SCENARIO = """name: sweep_test
geometry: {nx: 32, block_rows: 16}
loading: {plate_speed_vp: 0.003}
friction: {method: lsm}
time: {policy: fixed, dt: 0.1, duration: %s}
checkpoint: {every_model_time: 300}
sweep:
  mode: cartesian
  over:
    - key: material.mu
      values: [0.3, 0.6]
"""


class Sweep(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="lsm-sweep-")

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def scenario(self, duration):
        p = os.path.join(self.tmp, f"sweep_{duration}.yaml")
        with open(p, "w") as f:
            f.write(SCENARIO % duration)
        return p

    def test_two_cases_in_parallel_index_and_skip(self):
        sc, out = self.scenario(600), os.path.join(self.tmp, "s")
        p = subprocess.run([RUNNER, sc, "--out", out, "-j", "2"], capture_output=True, text=True, timeout=600)
        self.assertEqual(p.returncode, 0, p.stderr)
        lines = [l for l in p.stderr.splitlines() if "sweep case_" in l]
        # Both started before either completed: they ran side by side.
        self.assertEqual([l.split()[-1] for l in lines[:2]], ["started", "started"], lines)
        idx = json.load(open(os.path.join(out, "sweep_index.json")))
        self.assertEqual([c["name"] for c in idx["cases"]], ["case_000", "case_001"])
        self.assertEqual([c["status"] for c in idx["cases"]], ["completed", "completed"])
        self.assertEqual([c["values"]["material.mu"] for c in idx["cases"]], [0.3, 0.6])
        for c in idx["cases"]:
            s = json.load(open(os.path.join(out, c["dir"], "summary.json")))
            self.assertEqual(s["model"]["mu"], c["values"]["material.mu"])
            self.assertEqual(s["sweep_case"]["name"], c["name"])
        p = subprocess.run([RUNNER, sc, "--out", out, "-j", "2"], capture_output=True, text=True, timeout=600)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertNotIn("started", p.stderr)  # finished cases are skipped

    def test_interrupted_sweep_resumes_bit_exact(self):
        sc, out = self.scenario(6000), os.path.join(self.tmp, "r")
        ref = os.path.join(self.tmp, "ref")
        subprocess.run([RUNNER, sc, "--out", ref, "-j", "2", "--quiet"], check=True, timeout=900)
        proc = subprocess.Popen([RUNNER, sc, "--out", out, "-j", "2", "--quiet"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        t0 = time.time()
        while len(glob.glob(os.path.join(out, "case_*", "checkpoints", "ckpt_*.h5"))) < 2:
            self.assertIsNone(proc.poll(), "sweep ended before it could be interrupted")
            self.assertLess(time.time() - t0, 300)
            time.sleep(0.05)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=300)
        self.assertEqual(proc.returncode, 5, err)
        idx = json.load(open(os.path.join(out, "sweep_index.json")))
        self.assertTrue(all(c["status"] != "completed" for c in idx["cases"]), idx)
        p = subprocess.run([RUNNER, sc, "--out", out, "-j", "2", "--quiet"], capture_output=True, text=True, timeout=900)
        self.assertEqual(p.returncode, 0, p.stderr)
        for name in ("case_000", "case_001"):
            a = json.load(open(os.path.join(ref, name, "summary.json")))
            b = json.load(open(os.path.join(out, name, "summary.json")))
            self.assertEqual(a["state_digest"], b["state_digest"], name)
            self.assertEqual(b["run"]["resumes"], 1, name)

    def test_a_second_sweep_is_refused_and_a_killed_sweep_leaves_no_case_running(self):
        # Without a lock on the sweep's directory a second sweep took the cases the first had
        # not started (its index said one sweep, a case's summary the other's). Without the
        # parent-death signal the cases of a SIGKILLed sweep ran on, unowned.
        sc, out = self.scenario(600000), os.path.join(self.tmp, "k")
        proc = subprocess.Popen([RUNNER, sc, "--out", out, "-j", "1", "--quiet"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        t0 = time.time()
        while not glob.glob(os.path.join(out, "case_000", "checkpoints", "ckpt_*.h5")):
            self.assertIsNone(proc.poll(), "sweep ended before it could be killed")
            self.assertLess(time.time() - t0, 300)
            time.sleep(0.05)
        r = subprocess.run([RUNNER, sc, "--out", out, "-j", "1", "--quiet", "--set",
                            "time.duration=700000"], capture_output=True, text=True, timeout=60)
        self.assertEqual(r.returncode, 4, r.stderr)
        self.assertIn("another lsm-runner is using", r.stderr)
        lock = os.path.join(out, "case_000", ".lsm-runner.lock")
        proc.kill()
        proc.communicate(timeout=60)
        # The case, told by SIGTERM, writes its checkpoint and lets go of its directory's lock.
        import fcntl
        t0 = time.time()
        while True:
            with open(lock) as f:
                try:
                    fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    self.assertLess(time.time() - t0, 60, "the case outlived its sweep")
                    time.sleep(0.05)

    def test_emit_slurm_refuses_an_empty_name_and_what_is_not_a_regular_file(self):
        sc = self.scenario(600)
        r = subprocess.run([RUNNER, sc, "--out", os.path.join(self.tmp, "e"), "--emit-slurm", ""],
                           capture_output=True, text=True, timeout=60)
        self.assertEqual(r.returncode, 2, r.stderr)  # (it ran the whole sweep instead)
        self.assertFalse(os.path.exists(os.path.join(self.tmp, "e", "case_000")))
        fifo, target = os.path.join(self.tmp, "fifo"), os.path.join(self.tmp, "target")
        os.mkfifo(fifo)
        open(target, "w").close()
        link = os.path.join(self.tmp, "link")
        os.symlink(target, link)
        for path in (fifo, link):  # replaced by the rename, not written through
            r = subprocess.run([RUNNER, sc, "--out", os.path.join(self.tmp, "e"), "--emit-slurm",
                                path], capture_output=True, text=True, timeout=60)
            self.assertEqual(r.returncode, 4, r.stderr)
            self.assertIn("is not a regular file", r.stderr)
        self.assertTrue(os.path.islink(link))

    def test_plots_refuse_a_case_missing_or_of_another_scenario(self):
        # sweep_plots.py dropped a missing case without a word, and plotted a case finished for
        # another scenario (same swept values, another duration) beside the others.
        sc, out = self.scenario(600), os.path.join(self.tmp, "p")
        subprocess.run([RUNNER, sc, "--out", out, "-j", "2", "--quiet"], check=True, timeout=600)
        plots = ["/usr/bin/python3", os.path.join(SRC, "analysis", "sweep_plots.py"), out,
                 "--fields", "mu_f.mean"]
        r = subprocess.run(plots, capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        shutil.rmtree(os.path.join(out, "case_001"))
        subprocess.run([RUNNER, sc, "--out", out, "--sweep-case", "1", "--quiet", "--set",
                        "time.duration=700"], check=True, timeout=600)
        os.remove(os.path.join(out, "case_000", "summary.json"))
        r = subprocess.run(plots, capture_output=True, text=True)
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertIn("2 of 2 cases are not this sweep's finished results", r.stderr)
        self.assertIn("case_000: no summary", r.stderr)
        self.assertIn("case_001: its summary is of another scenario", r.stderr)

    def test_emit_slurm(self):
        sc, out = self.scenario(600), os.path.join(self.tmp, "slurm")
        job = os.path.join(self.tmp, "job.sh")
        p = subprocess.run([RUNNER, sc, "--out", out, "--emit-slurm", job, "--threads", "2"],
                           capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stderr)
        text = open(job).read()
        self.assertIn("#SBATCH --array=0-1", text)
        self.assertIn("--sweep-case \"${SLURM_ARRAY_TASK_ID}\" --resume", text)
        self.assertIn("#SBATCH --cpus-per-task=2", text)
        self.assertFalse(os.path.exists(os.path.join(out, "case_000")))  # nothing ran
        # What one array task runs: a single case, in the sweep's layout.
        p = subprocess.run([RUNNER, sc, "--out", out, "--sweep-case", "1", "--quiet"], capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stderr)
        s = json.load(open(os.path.join(out, "case_001", "summary.json")))
        self.assertEqual(s["model"]["mu"], 0.6)
        p = subprocess.run([RUNNER, sc, "--out", out, "--sweep-case", "2"], capture_output=True, text=True)
        self.assertEqual(p.returncode, 2)

    def test_bad_case_is_refused_before_anything_runs(self):
        p = os.path.join(self.tmp, "bad.yaml")
        with open(p, "w") as f:
            f.write((SCENARIO % 600).replace("[0.3, 0.6]", "[0.3, -1]"))
        out = os.path.join(self.tmp, "bad")
        r = subprocess.run([RUNNER, p, "--out", out], capture_output=True, text=True)
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertIn("sweep case_001", r.stderr)
        self.assertIn("material.mu", r.stderr)
        # Located at the value in the file (line 11 of SCENARIO: "values: [0.3, -1]"), not at
        # the case's --set text.
        self.assertIn("bad.yaml:11:", r.stderr)
        self.assertIn("sweep.over[0].values[1]: ", r.stderr)
        self.assertFalse(os.path.exists(os.path.join(out, "case_000")))

    def refused(self, name, text):
        p = os.path.join(self.tmp, name + ".yaml")
        with open(p, "w") as f:
            f.write(text)
        out = os.path.join(self.tmp, name)
        r = subprocess.run([RUNNER, p, "--out", out], capture_output=True, text=True)
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertFalse(os.path.exists(os.path.join(out, "case_000")), name)
        return r.stderr

    def test_a_key_swept_twice_is_refused(self):
        # Each case took the last axis's value: the first axis's values never ran, in cases
        # the index listed as completed.
        err = self.refused("twice", (SCENARIO % 600) + "    - key: material.mu\n      values: [0.9]\n")
        self.assertIn("twice.yaml:12:", err)
        self.assertIn("sweep.over[1].key: 'material.mu' is already swept by sweep.over[0]", err)

    def test_a_range_beyond_doubles_and_an_unknown_swept_key_are_located(self):
        err = self.refused("span", (SCENARIO % 600).replace(
            "values: [0.3, 0.6]", "range: {from: -1e308, to: 1e308, count: 3}"))
        self.assertIn("span.yaml:11:", err)
        self.assertIn("sweep.over[0].range: ", err)
        err = self.refused("unknown", (SCENARIO % 600).replace("key: material.mu", "key: material.mux"))
        self.assertIn("unknown.yaml:10:", err)
        self.assertIn("sweep.over[0].key: ", err)
        self.assertIn("unknown key 'mux'", err)


if __name__ == "__main__":
    RUNNER, SRC = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    unittest.main(argv=[sys.argv[0], "-v"])
