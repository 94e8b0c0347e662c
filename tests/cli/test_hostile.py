#!/usr/bin/python3
"""Hostile and careless use (issue: nothing silently wrong, nothing lost). Each class of failure
found by trying to break the runner has a test here: inputs that made it spin, files planted
where it reads or writes, values pasted into a job script, sweeps whose results were reported
for other values, checkpoints lost or shadowed, and figures that were wrong after a resume.
Scenario files live in tests/data/hostile/. Full disks are in test_output_failures.py.

    /usr/bin/python3 tests/cli/test_hostile.py RUNNER SOURCE_DIR
"""
import glob
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import unittest

import h5py

RUNNER = SRC = None


def data(name):
    return os.path.join(SRC, "tests", "data", "hostile", name)


def run(*args, cwd=None, timeout=300, **kw):
    return subprocess.run([RUNNER, *args], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout, **kw)


def text(path):
    with open(path) as f:
        return f.read()


def summary(out):
    return json.loads(text(os.path.join(out, "summary.json")))


def resolved_of_newest_checkpoint(out):
    newest = sorted(glob.glob(os.path.join(out, "checkpoints", "ckpt_*.h5")))[-1]
    with h5py.File(newest, "r") as f:
        return json.loads(bytes(f["scenario_resolved"][()]))  # a byte dataset (format 5)


class Hostile(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="lsm-hostile-")

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def finished_run(self, name="run", *sets):
        out = os.path.join(self.tmp, name)
        p = run(data("tiny.yaml"), "--out", out, "--quiet", *sets)
        self.assertEqual(p.returncode, 0, p.stderr)
        return out

    # --- spinning -------------------------------------------------------------------------
    def test_cadences_below_a_step_are_refused_at_once(self):
        # Each spun for ever (checkpoint after step 1, snapshots before it), ignoring SIGTERM.
        for key in ("checkpoint.every_model_time", "output.snapshot_interval"):
            out = os.path.join(self.tmp, key)
            p = run(data("tiny.yaml"), "--out", out, "--set", key + "=1e-300", timeout=30)
            self.assertEqual(p.returncode, 2, p.stderr)
            self.assertIn(key + ": 1e-300 is shorter than the smallest step", p.stderr)
            self.assertFalse(os.path.exists(out), key)
        # A sample interval below the step means a sample after every step: it runs.
        out = os.path.join(self.tmp, "every_step")
        p = run(data("tiny.yaml"), "--out", out, "--quiet", "--set", "output.sample_interval=1e-300",
                "--set", "time.duration=20", timeout=60)
        self.assertEqual(p.returncode, 0, p.stderr)
        with open(os.path.join(out, "timeseries.csv")) as f:
            self.assertEqual(len(f.readlines()), 1 + 200)  # header, then each of the 200 steps

    def test_fifo_at_a_checksum_name_does_not_block_resume(self):
        out = self.finished_run()
        cks = sorted(glob.glob(os.path.join(out, "checkpoints", "ckpt_*.h5")))
        self.assertGreaterEqual(len(cks), 2)
        os.remove(cks[-1] + ".sha256")
        os.mkfifo(cks[-1] + ".sha256")
        os.remove(os.path.join(out, "summary.json"))
        p = run(data("tiny.yaml"), "--out", out, "--resume", timeout=60)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn("is not a regular file", p.stderr)
        self.assertIn("trying an older one", p.stderr)

    # --- writes outside the output directory ----------------------------------------------
    def test_names_that_lead_out_of_runs_are_refused(self):
        for name in ("..", ".", ".hidden"):
            cwd = os.path.join(self.tmp, "cwd" + str(len(name)))
            os.makedirs(os.path.join(cwd, "runs"))
            p = run(data("tiny.yaml"), "--set", "name=" + name, cwd=cwd)
            self.assertEqual(p.returncode, 2, p.stderr)
            self.assertIn("does not match the pattern", p.stderr)
            self.assertEqual(sorted(os.listdir(cwd)), ["runs"], name)
            self.assertEqual(os.listdir(os.path.join(cwd, "runs")), [], name)

    def test_links_planted_in_the_output_directory_are_not_followed(self):
        outside = os.path.join(self.tmp, "outside")
        os.mkdir(outside)
        for planted in (".lsm-runner.lock", "checkpoints", "snapshots"):
            out = os.path.join(self.tmp, "planted_" + planted.strip("."))
            os.mkdir(out)
            target = os.path.join(outside, planted.strip(".") + "_target")
            os.symlink(target, os.path.join(out, planted))
            p = run(data("tiny.yaml"), "--out", out, "--set", "output.snapshot_interval=100")
            self.assertEqual(p.returncode, 4, planted + ": " + p.stderr)
            self.assertIn("symbolic link", p.stderr)
            self.assertFalse(os.path.lexists(target), planted)
            self.assertFalse(os.path.exists(os.path.join(out, "summary.json")))

    # --- values pasted into a script ------------------------------------------------------
    def fake_srun(self):
        """A directory with an `srun` that records its arguments (one per line) instead."""
        bindir = os.path.join(self.tmp, "bin")
        os.makedirs(bindir, exist_ok=True)
        with open(os.path.join(bindir, "srun"), "w") as f:
            f.write('#!/bin/bash\nprintf "%s\\n" "$@" > "$SRUN_ARGS"\n')
        os.chmod(os.path.join(bindir, "srun"), 0o755)
        return bindir

    def test_slurm_script_quotes_every_value_and_path(self):
        out = os.path.join(self.tmp, "slurm")
        job = os.path.join(self.tmp, "job.sh")
        evil = "description=x'; touch PWNED; echo '$(touch PWNED2)`touch PWNED3`"
        p = run(data("sweep_string_values.yaml"), "--out", out, "--emit-slurm", job,
                "--set", evil)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertFalse(os.path.exists(os.path.join(out, "case_000")))  # nothing ran
        self.assertTrue(os.path.isdir(out))  # Slurm opens --output there before the job starts
        self.assertEqual(json.loads(text(os.path.join(out, "sweep_index.json")))["cases"][1]
                         ["values"], {"description": "'quoted'"})
        args = os.path.join(self.tmp, "args.txt")
        env = dict(os.environ, PATH=self.fake_srun() + ":" + os.environ["PATH"],
                   SLURM_ARRAY_TASK_ID="1", SRUN_ARGS=args)
        r = subprocess.run(["bash", job], cwd=self.tmp, env=env, capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual([f for f in os.listdir(self.tmp) if f.startswith("PWNED")], [])
        got = text(args).split("\n")[:-1]
        self.assertEqual(got[got.index("--set") + 1], evil)
        self.assertEqual(got[got.index("--sweep-case") + 1], "1")
        # An --out the #SBATCH lines cannot carry is refused, not broken.
        p = run(data("sweep_string_values.yaml"), "--out", os.path.join(self.tmp, "a b"),
                "--emit-slurm", job)
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("--emit-slurm", p.stderr)

    def test_slurm_script_for_a_scenario_without_sweep_runs_nothing_now(self):
        out = os.path.join(self.tmp, "single")
        job = os.path.join(self.tmp, "single.sh")
        p = run(data("tiny.yaml"), "--out", out, "--emit-slurm", job)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertEqual(os.listdir(out), [])  # ran nothing
        script = text(job)
        self.assertNotIn("--array", script)
        self.assertNotIn("--sweep-case", script)
        self.assertIn("--resume", script)

    # --- sweeps ---------------------------------------------------------------------------
    def test_case_count_overflow_is_refused(self):
        out = os.path.join(self.tmp, "overflow")
        p = run(data("sweep_case_count_overflow.yaml"), "--out", out, timeout=60)
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("more than 100000 cases", p.stderr)
        self.assertFalse(os.path.exists(out))

    def test_swept_strings_arrive_as_written(self):
        out = os.path.join(self.tmp, "strings")
        p = run(data("sweep_string_values.yaml"), "--out", out, "--quiet", "-j", "1")
        self.assertEqual(p.returncode, 0, p.stderr)
        got = [resolved_of_newest_checkpoint(os.path.join(out, c))["description"]
               for c in ("case_000", "case_001")]
        self.assertEqual(got, ["a: b", "'quoted'"])

    def test_rerun_with_changed_values_is_never_reported_done(self):
        sc = os.path.join(self.tmp, "sw.yaml")
        with open(sc, "w") as f:
            f.write(text(data("sweep_string_values.yaml")).replace(
                "key: description", "key: material.mu").replace('["a: b", "\'quoted\'"]',
                                                                 "[0.1, 0.2]"))
        out = os.path.join(self.tmp, "sw")
        self.assertEqual(run(sc, "--out", out, "--quiet").returncode, 0)
        # A changed field that may not change on resume: the cases are refused, not "done".
        p = run(sc, "--out", out, "--quiet", "--set", "loading.sigma_n_mpa=250")
        self.assertNotEqual(p.returncode, 0, p.stderr)
        self.assertIn("belongs to another scenario", p.stderr)
        idx = json.loads(text(os.path.join(out, "sweep_index.json")))
        self.assertTrue(all(c["status"] != "completed" for c in idx["cases"]), idx)
        # The old results are kept, and the analysis does not pair them with the new values.
        self.assertEqual(summary(os.path.join(out, "case_000"))["model"]["sigma_n_mpa"], 300)
        # A resume-safe change (a longer duration) continues each case to the new end.
        p = run(sc, "--out", out, "--quiet", "--set", "time.duration=200")
        self.assertEqual(p.returncode, 0, p.stderr)
        for c in ("case_000", "case_001"):
            s = summary(os.path.join(out, c))
            self.assertAlmostEqual(s["run"]["model_time"], 200, delta=0.05)
            self.assertEqual(s["run"]["resumes"], 1)
        # A swept value changed: that case is refused, never shown beside the old result.
        changed = text(sc).replace("[0.1, 0.2]", "[0.1, 0.15]")
        with open(sc, "w") as f:
            f.write(changed)
        p = run(sc, "--out", out, "--quiet", "--set", "time.duration=200")
        self.assertNotEqual(p.returncode, 0, p.stderr)
        st = {c["name"]: c["status"] for c in json.loads(text(os.path.join(out, "sweep_index.json")))["cases"]}
        self.assertEqual(st["case_000"], "completed")
        self.assertNotEqual(st["case_001"], "completed")
        self.assertEqual(summary(os.path.join(out, "case_001"))["model"]["mu"], 0.2)
        plots = [sys.executable, os.path.join(SRC, "analysis", "sweep_plots.py"), out,
                 "--fields", "mu_f.mean", "--out", os.path.join(self.tmp, "plots")]
        # Not silently a sweep of one case fewer: an error naming it, and nothing written...
        r = subprocess.run(plots, capture_output=True, text=True)
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertIn("1 of 2 cases are not this sweep's finished results", r.stderr)
        self.assertIn("case_001: its summary is of other values", r.stderr)
        self.assertFalse(os.path.exists(os.path.join(self.tmp, "plots")))
        # ... unless asked for the finished cases alone.
        r = subprocess.run(plots + ["--partial"], capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        table = text(os.path.join(self.tmp, "plots", "sweep_table.csv"))
        self.assertNotIn("case_001", table)
        self.assertIn("warning: left out case_001: its summary is of other values", r.stderr)

    # --- checkpoints lost or shadowed -----------------------------------------------------
    def test_fresh_run_beside_foreign_or_unfinished_checkpoints_is_refused(self):
        out = self.finished_run()
        before = sorted(os.listdir(os.path.join(out, "checkpoints")))
        p = run(data("tiny.yaml"), "--out", out, "--set", "material.mu=0.5")
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("belongs to another scenario (material.mu", p.stderr)
        self.assertEqual(sorted(os.listdir(os.path.join(out, "checkpoints"))), before)
        self.assertTrue(os.path.exists(os.path.join(out, "summary.json")))
        os.remove(os.path.join(out, "summary.json"))  # as an interrupted run leaves it
        p = run(data("tiny.yaml"), "--out", out)
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("unfinished run of this scenario", p.stderr)
        self.assertEqual(sorted(os.listdir(os.path.join(out, "checkpoints"))), before)
        # ... which --resume continues.
        self.assertEqual(run(data("tiny.yaml"), "--out", out, "--resume").returncode, 0)
        # A finished run's checkpoints are superseded by a fresh run of the same scenario.
        p = run(data("tiny.yaml"), "--out", out, "--quiet")
        self.assertEqual(p.returncode, 0, p.stderr)

    def test_refused_resume_keeps_the_summary_and_one_rule_for_another_scenario(self):
        out = self.finished_run()
        s0 = text(os.path.join(out, "summary.json"))
        for change in ("material.mu=0.5", "geometry.nx=20"):
            p = run(data("tiny.yaml"), "--out", out, "--resume", "--set", change)
            self.assertEqual(p.returncode, 2, change + ": " + p.stderr)
            self.assertIn("belongs to another scenario (" + change.split("=")[0], p.stderr)
            self.assertEqual(text(os.path.join(out, "summary.json")), s0, change)

    def test_orphaned_temporaries_are_removed_at_the_next_start(self):
        out = self.finished_run()
        orphans = [os.path.join(out, "checkpoints", "ckpt_000000000999.h5.tmp.4242"),
                   os.path.join(out, "summary.json.tmp.77")]
        for o in orphans:
            with open(o, "wb") as f:
                f.write(b"\0" * 4096)  # what a writer killed mid-write leaves
        p = run(data("tiny.yaml"), "--out", out, "--resume", "--set", "time.duration=300")
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertEqual([o for o in orphans if os.path.exists(o)], [])
        self.assertEqual(glob.glob(os.path.join(out, "**", "*.tmp.*"), recursive=True), [])

    # --- determinism of the files themselves ----------------------------------------------
    def test_the_same_run_writes_the_same_checkpoint_bytes(self):
        # Observables' padding bytes were indeterminate, and HDF5 stamped every object with the
        # wall clock, so two identical runs wrote different checkpoint files (and progress
        # digests) around the same State. The pause puts the runs in different seconds.
        a = self.finished_run("a")
        time.sleep(1.1)
        b = self.finished_run("b")
        names = sorted(os.listdir(os.path.join(a, "checkpoints")))
        self.assertEqual(names, sorted(os.listdir(os.path.join(b, "checkpoints"))))
        for n in names:
            with open(os.path.join(a, "checkpoints", n), "rb") as fa, \
                    open(os.path.join(b, "checkpoints", n), "rb") as fb:
                self.assertEqual(fa.read(), fb.read(), n)

    # --- wrong figures and late refusals --------------------------------------------------
    def test_rate_after_resume_is_of_this_invocation(self):
        out = self.finished_run()
        p = run(data("tiny.yaml"), "--out", out, "--resume", "--set", "time.duration=400")
        self.assertEqual(p.returncode, 0, p.stderr)
        s = summary(out)
        r = s["run"]
        self.assertGreater(r["resumed_from_step"], 0)
        # Exact: the figure is this invocation's steps times particles over its wall time.
        self.assertEqual(r["particle_steps_per_second"],
                         (r["steps"] - r["resumed_from_step"]) * s["model"]["particles"]
                         / r["wall_seconds"])

    def test_resume_of_a_completed_run_leaves_it_as_it_is(self):
        out = self.finished_run()
        s0 = text(os.path.join(out, "summary.json"))
        p = run(data("tiny.yaml"), "--out", out, "--resume")
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn("completed run of this scenario", p.stderr)
        self.assertEqual(text(os.path.join(out, "summary.json")), s0)

    def test_lattice_too_large_for_the_memory_limit_is_refused_up_front(self):
        out = os.path.join(self.tmp, "huge")
        limit = 2 << 30  # 2 GiB of address space; the lattice needs about 10.6 GB

        def cap():
            resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

        p = run(data("tiny.yaml"), "--out", out, "--set", "geometry.nx=65536",
                "--set", "geometry.block_rows=128", preexec_fn=cap, timeout=60)
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertRegex(p.stderr, r"needs about 10\.\d+ GB of memory \(16777216 particles")
        self.assertIn("ulimit -v", p.stderr)
        self.assertFalse(os.path.exists(out))
        # The time series too: 1e9 samples of a tiny lattice (about 500 GB), one per step.
        p = run(data("tiny.yaml"), "--out", out, "--set", "time.duration=1e8",
                "--set", "output.sample_interval=1e-300", preexec_fn=cap, timeout=60)
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("output.sample_interval: the run needs about", p.stderr)
        self.assertFalse(os.path.exists(out))


if __name__ == "__main__":
    RUNNER, SRC = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    unittest.main(argv=[sys.argv[0], "-v"])
