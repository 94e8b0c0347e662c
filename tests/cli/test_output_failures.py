#!/usr/bin/python3
"""Output failures (issue: reliability): a disk that fills up during a run, and an output
directory the user may not write. The run must stop with exit 4 and a clear message, leave no
summary.json, keep its newest complete checkpoint valid, and a resume from what it left must
end exactly where an uninterrupted run ends.

The full disk is real: a 4 MiB tmpfs mounted for the test (as root directly, otherwise in a
user+mount namespace with `unshare -rm`). Where neither is possible the test says so and
fails, rather than passing without having tried.

    /usr/bin/python3 tests/cli/test_output_failures.py RUNNER SOURCE_DIR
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
# A small flat fault with snapshots every 50 time units (~200 KB each): 4 MiB fill up within
# the first ~1,000 time units, while checkpoints (every 100) keep being written.
BASE = ["--quiet", "--set", "geometry.nx=32", "--set", "geometry.block_rows=16",
        "--set", "loading.plate_speed_vp=0.003", "--set", "time.duration=3000",
        "--set", "checkpoint.every_model_time=100", "--set", "checkpoint.keep=2",
        "--set", "output.snapshot_interval=50"]


def scenario():
    return os.path.join(SRC, "scenarios", "flat_fault.yaml")


def digest(out):
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)["state_digest"]


# The default flat fault with snapshots off (the reproduction): 600 KiB hold two of its
# ~210 KB checkpoints, so the disk fills while HDF5 data of the third is written. libhdf5 1.10
# then crashed at exit (SIGSEGV, rc 139) after its failed flush, before HDF5 files were built
# in memory.
CHECKPOINT_FILL = ["--quiet", "--set", "time.duration=3000",
                   "--set", "checkpoint.every_model_time=300",
                   "--set", "output.snapshot_interval=0"]


def small_fs_command(mountpoint, argv, size):
    """argv run with a tmpfs of `size` at mountpoint: the shell line and how it is wrapped."""
    line = ("mount -t tmpfs -o size=%s lsmtest %s && %s; rc=$?; cp -a %s/. %s.saved 2>/dev/null; "
            "umount %s; exit $rc" % (size, mountpoint, " ".join("'%s'" % a for a in argv),
                                     mountpoint, mountpoint, mountpoint))
    if os.geteuid() == 0:
        return ["sh", "-c", line]
    return ["unshare", "-rm", "sh", "-c", line]


class DiskFull(unittest.TestCase):
    def check_full_disk(self, args, size):
        """Exit 4, nothing that looks like a result, no partial file, and the newest complete
        checkpoint resumes on a roomy disk to the end of an uninterrupted run, bit for bit."""
        tmp = tempfile.mkdtemp(prefix="lsm-diskfull-")
        try:
            mnt = os.path.join(tmp, "small")
            os.mkdir(mnt)
            out = os.path.join(mnt, "run")
            p = subprocess.run(small_fs_command(mnt, [RUNNER, scenario(), "--out", out, *args],
                                                size),
                               capture_output=True, text=True, timeout=600)
            if "mount" in p.stderr and "permission denied" in p.stderr.lower():
                self.fail("cannot mount a small tmpfs here (neither root nor unshare -rm): "
                          + p.stderr.strip())
            saved = mnt + ".saved"
            self.assertEqual(p.returncode, 4, p.stderr)
            self.assertRegex(p.stderr, r"(No space left on device|cannot write)")
            self.assertNotIn("H5", p.stderr)  # no HDF5 noise: a plain write error
            # Nothing that looks like a result.
            self.assertFalse(os.path.exists(os.path.join(saved, "run", "summary.json")))
            cks = sorted(glob.glob(os.path.join(saved, "run", "checkpoints", "ckpt_*.h5")))
            self.assertTrue(cks, "no checkpoint survived: " + p.stderr)
            # No temporary (partial) file is left to be mistaken for a checkpoint.
            self.assertEqual(glob.glob(os.path.join(saved, "run", "**", "*.tmp*"),
                                       recursive=True), [])
            # Resume on a roomy disk from what the full one kept: the same end as a run that was
            # never interrupted (bit for bit: the state digest).
            resumed = os.path.join(tmp, "resumed")
            shutil.copytree(os.path.join(saved, "run"), resumed)
            shutil.rmtree(os.path.join(resumed, "snapshots"), ignore_errors=True)
            r = subprocess.run([RUNNER, scenario(), "--out", resumed, "--resume", *args],
                               capture_output=True, text=True, timeout=600)
            self.assertEqual(r.returncode, 0, r.stderr)
            ref = os.path.join(tmp, "ref")
            q = subprocess.run([RUNNER, scenario(), "--out", ref, *args],
                               capture_output=True, text=True, timeout=600)
            self.assertEqual(q.returncode, 0, q.stderr)
            self.assertEqual(digest(resumed), digest(ref))
            with open(os.path.join(resumed, "summary.json")) as f:
                self.assertGreater(json.load(f)["run"]["resumed_from_step"], 0)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)

    def test_full_disk_during_snapshots_stops_with_exit_4_and_a_resumable_checkpoint(self):
        self.check_full_disk(BASE, "4m")

    def test_full_disk_during_a_checkpoint_write_stops_with_exit_4_not_a_crash(self):
        self.check_full_disk(CHECKPOINT_FILL, "600k")


class NotWritable(unittest.TestCase):
    def test_unwritable_output_directory_is_exit_4_as_an_ordinary_user(self):
        tmp = tempfile.mkdtemp(prefix="lsm-ro-")
        try:
            ro = os.path.join(tmp, "readonly")
            os.mkdir(ro)
            os.chmod(ro, 0o555)
            os.chmod(tmp, 0o755)
            argv = [RUNNER, scenario(), "--out", os.path.join(ro, "run"), *BASE]
            if os.geteuid() == 0:
                # root ignores permissions: run as the unprivileged user nobody.
                argv = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", *argv]
            p = subprocess.run(argv, capture_output=True, text=True, timeout=120)
            self.assertEqual(p.returncode, 4, p.stderr)
            self.assertIn("cannot create output directory", p.stderr)
            self.assertEqual(os.listdir(ro), [])
            # An existing but unwritable output directory.
            os.chmod(ro, 0o755)
            os.mkdir(os.path.join(ro, "run"))
            os.chmod(os.path.join(ro, "run"), 0o555)
            os.chmod(ro, 0o555)
            p = subprocess.run(argv, capture_output=True, text=True, timeout=120)
            self.assertEqual(p.returncode, 4, p.stderr)
            self.assertIn("not writable", p.stderr)
            self.assertEqual(os.listdir(os.path.join(ro, "run")), [])
        finally:
            for d, _, _ in os.walk(tmp):
                os.chmod(d, 0o755)
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    RUNNER, SRC = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    unittest.main(argv=sys.argv[:1], verbosity=2)
