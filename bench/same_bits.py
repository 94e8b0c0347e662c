#!/usr/bin/python3
"""Checks that a changed lsm-runner produces the same bits as a reference one.

    /usr/bin/python3 bench/same_bits.py REFERENCE_RUNNER [NEW_RUNNER]

Runs both on a set of short scenarios that reach every code path a speed change touches
(each friction method, fixed and adaptive steps with redone steps, breaking and unbreakable
bonds, nu = 0, 1 and 2 threads) and compares the final state digest (SHA-256 of every State
field) of each. The golden tests allow 1e-9 relative; this check allows nothing.
Exit code 0 when every digest agrees.

    /usr/bin/python3 bench/same_bits.py --common-fields REFERENCE_RUNNER [NEW_RUNNER]

For a change of the State layout (a field added: every digest differs): compares instead the
final checkpoints' /state fields that both runners write, byte for byte, and lists the fields
only one of them has.
"""
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SMALL = ["geometry.nx=16", "geometry.block_rows=6", "loading.plate_speed_vp=0.003",
         "time.duration=400", "output.snapshot_interval=0", "checkpoint.every_model_time=0"]
FULL = ["time.duration=300", "output.snapshot_interval=0", "checkpoint.every_model_time=0",
        "loading.plate_speed_vp=0.003"]
CASES = {
    "lsm_fixed_breaking": SMALL + ["time.policy=fixed", "time.dt=0.1",
                                   "material.r_break.block=1.03", "loading.sigma_n_mpa=1470"],
    "lsm_adaptive": SMALL + ["time.policy=adaptive", "material.r_break.block=unbreakable"],
    "cundall_fixed": SMALL + ["friction.method=cundall", "time.policy=fixed", "time.dt=0.1"],
    "iterative_fixed": SMALL + ["friction.method=iterative", "time.policy=fixed", "time.dt=0.1"],
    "none_symmetric": SMALL + ["friction.method=none", "loading.normal_load_mode=symmetric",
                               "time.policy=fixed", "time.dt=0.2"],
    "lsm_nu0_breaking": SMALL + ["time.policy=fixed", "time.dt=0.1", "material.viscosity=0",
                                 "material.r_break.block=1.03", "loading.sigma_n_mpa=1470"],
    "full_lsm_fixed": FULL + ["time.policy=fixed", "time.dt=0.1"],
    "full_lsm_adaptive_breaking": FULL + ["material.r_break.block=1.02",
                                          "loading.sigma_n_mpa=1470"],
    # above parallel_min_items() (src/lsm/parallel.hpp): the loops really run on 2 threads
    "large_lsm_fixed": ["geometry.nx=256", "geometry.block_rows=128", "time.duration=30",
                        "time.policy=fixed", "time.dt=0.1", "output.snapshot_interval=0",
                        "checkpoint.every_model_time=0", "material.r_break.block=1.0001"],
    # the 128 x 128 gouge: ~5,000 touching pairs, above parallel_min_pairs(), so the friction
    # solve's passes and the contact list run on 2 threads too
    "gouge_lsm": ["time.duration=100", "output.snapshot_interval=0",
                  "checkpoint.every_model_time=0"],
}
SCENARIO = {"gouge_lsm": "gouge.yaml"}  # the others: flat_fault.yaml


_TUNES = {}


def tunes_threads(runner):
    """Whether the runner picks threads or one thread while running (--no-thread-tuning)."""
    if runner not in _TUNES:
        text = subprocess.run([runner, "--help"], capture_output=True, text=True).stdout
        _TUNES[runner] = "--no-thread-tuning" in text
    return _TUNES[runner]


def digest(runner, name, sets, threads, out):
    scenario = os.path.join(ROOT, "scenarios", SCENARIO.get(name, "flat_fault.yaml"))
    cmd = [runner, scenario, "--quiet", "--threads", str(threads), "--out", out]
    if threads > 1 and tunes_threads(runner):
        cmd.append("--no-thread-tuning")  # the loops above the thresholds on 2 threads throughout
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)["state_digest"]


def state_fields(out):
    """The /state datasets of the run's last checkpoint, as bytes by name."""
    import glob
    import h5py
    last = sorted(glob.glob(os.path.join(out, "checkpoints", "ckpt_*.h5")))[-1]
    with h5py.File(last, "r") as f:
        return {name: f["state"][name][()].tobytes() for name in f["state"]}


def common_fields(ref_out, new_out):
    """'same' when every /state field both checkpoints hold agrees byte for byte."""
    a, b = state_fields(ref_out), state_fields(new_out)
    differ = sorted(k for k in a.keys() & b.keys() if a[k] != b[k])
    only = sorted(a.keys() ^ b.keys())
    note = " (only in one: %s)" % ", ".join(only) if only else ""
    return ("same" if not differ else "DIFFERENT: " + ", ".join(differ)) + note, bool(differ)


def main():
    import argparse
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("reference", help="the reference lsm-runner")
    ap.add_argument("new", nargs="?", default=os.path.join(ROOT, "build", "lsm-runner"),
                    help="the changed lsm-runner (default: this checkout's build)")
    ap.add_argument("--common-fields", action="store_true",
                    help="compare the checkpoints' common State fields instead of the digests")
    a = ap.parse_args()
    fields, ref, new = a.common_fields, a.reference, a.new
    for path in (ref, new):
        if not (os.path.isfile(path) and os.access(path, os.X_OK)):
            ap.error(f"{path}: not an executable lsm-runner")
    bad = 0
    with tempfile.TemporaryDirectory() as tmp:
        for name, sets in CASES.items():
            a = digest(ref, name, sets, 1, os.path.join(tmp, name + ".ref"))
            row = [name, a[:16]]
            for threads in (1, 2):
                out = os.path.join(tmp, "%s.%d" % (name, threads))
                b = digest(new, name, sets, threads, out)
                if fields:
                    verdict, differs = common_fields(os.path.join(tmp, name + ".ref"), out)
                    row.append(verdict)
                    bad += differs
                else:
                    row.append("same" if a == b else "DIFFERENT")
                    bad += a != b
            print("%-28s %s  1 thread: %-9s 2 threads: %s" % tuple(row))
    what = "common State fields" if fields else "digests"
    print(("all %s agree" % what) if not bad else "%d runs differ (%s)" % (bad, what))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
