"""lsm.run and lsm.open_checkpoint: lsm-runner's outputs and checkpoints, both ways."""
import csv
import glob
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import lsm
from conftest import FLAT, SRC, cli, set_args, summary

# Checkpoints every 50 time units of the 200 (and the final one), all kept.
CKPT = {"checkpoint.every_model_time": 50, "checkpoint.keep": 10}


def files(out):
    """Every file a run left, relative to its directory."""
    return sorted(os.path.relpath(p, out) for p in glob.glob(os.path.join(out, "**"), recursive=True)
                  if os.path.isfile(p))


def same_summaries(a, b):
    """analysis/compare_summaries.py's same-scenario rules: exact but for the invocation's fields."""
    p = subprocess.run(["/usr/bin/python3", os.path.join(SRC, "analysis", "compare_summaries.py"),
                        os.path.join(a, "summary.json"), os.path.join(b, "summary.json")],
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert p.returncode == 0, p.stdout


def read(path):
    with open(path, "rb") as f:
        return f.read()


def test_run_writes_what_the_runner_writes(tmp_path, small):
    o = {**small, **CKPT, "output.snapshot_interval": 100}
    cli_out, py_out = str(tmp_path / "cli"), str(tmp_path / "py")
    cli(FLAT, "--quiet", "--out", cli_out, *set_args(o))
    s = lsm.run(FLAT, out=py_out, overrides=o)
    assert s == summary(py_out)  # the summary returned is the one written
    assert files(py_out) == files(cli_out)
    assert read(os.path.join(py_out, "timeseries.csv")) == read(os.path.join(cli_out, "timeseries.csv"))
    same_summaries(cli_out, py_out)
    assert s["state_digest"] == summary(cli_out)["state_digest"]


def test_cli_checkpoint_opens_in_python(tmp_path, small):
    out = str(tmp_path / "cli")
    cli(FLAT, "--quiet", "--out", out, *set_args({**small, **CKPT}))
    ref = summary(out)
    cks = sorted(glob.glob(os.path.join(out, "checkpoints", "ckpt_*.h5")))
    assert len(cks) == 4  # t = 50, 100, 150 and the end
    ck = lsm.open_checkpoint(cks[-1])
    assert ck.state_digest == ref["state_digest"]
    assert ck.state["step"] == ref["run"]["steps"]
    n = ref["model"]["particles"]
    for name in ("x", "z", "vx", "vz", "heat"):
        assert ck.state[name].shape == (n,) and ck.state[name].dtype == np.float64
    assert ck.state["bond_broken"].dtype == np.bool_
    assert ck.scenario.sha256 == ref["scenario"]["sha256"] == ck.scenario_sha256
    assert ck.state["ledger"]["E_h"] == ref["heat"]["E_h"]
    # The checkpointed series is the run's, but for a final sample the outputs add when the
    # last step was not a sampling step (run.cpp, write_final_outputs).
    with open(os.path.join(out, "timeseries.csv")) as f:
        rows = list(csv.DictReader(f))
    t = ck.progress["series"]["t"]
    assert list(t) == [float(r["t"]) for r in rows[:len(t)]] and len(rows) - len(t) in (0, 1)
    assert set(ck.progress["series"]) == set(lsm.SERIES_COLUMNS)
    # A middle checkpoint, continued in Python, ends where the CLI's run ended.
    sim = lsm.Simulation.from_checkpoint(cks[1])
    assert 100 <= sim.time < 101
    sim.run()
    assert sim.state_digest() == ref["state_digest"]


def test_checksum_is_verified_first(tmp_path, small):
    out = str(tmp_path / "cli")
    cli(FLAT, "--quiet", "--out", out, *set_args(small))
    ck = sorted(glob.glob(os.path.join(out, "checkpoints", "ckpt_*.h5")))[-1]
    data = bytearray(read(ck))
    data[len(data) // 2] ^= 0x01  # one bit of the middle of the file
    with open(ck, "wb") as f:
        f.write(data)
    with pytest.raises(lsm.CheckpointError, match="checksum mismatch") as e:
        lsm.open_checkpoint(ck)
    assert e.value.exit_code == 4
    os.remove(ck + ".sha256")
    with pytest.raises(lsm.CheckpointError, match="no valid checksum file"):
        lsm.open_checkpoint(ck)


def test_python_run_resumes_in_the_cli_bit_for_bit(tmp_path, small):
    ref, split = str(tmp_path / "ref"), str(tmp_path / "split")
    cli(FLAT, "--quiet", "--out", ref, *set_args({**small, **CKPT}))
    # Half the duration from Python, the rest by lsm-runner --resume (duration is resume-safe).
    half = lsm.run(lsm.load_scenario(FLAT, overrides={**small, **CKPT, "time.duration": 100}),
                   out=split)
    assert half["run"]["model_time"] < 101
    cli(FLAT, "--quiet", "--out", split, "--resume", *set_args({**small, **CKPT}))
    s = summary(split)
    assert s["run"]["resumes"] == 1
    assert s["state_digest"] == summary(ref)["state_digest"]
    assert read(os.path.join(split, "timeseries.csv")) == read(os.path.join(ref, "timeseries.csv"))
    # And the other way: the CLI's half resumed by lsm.run.
    other = str(tmp_path / "other")
    cli(FLAT, "--quiet", "--out", other, *set_args({**small, **CKPT, "time.duration": 100}))
    s = lsm.run(FLAT, out=other, resume=True, overrides={**small, **CKPT}, threads=2)
    assert s["state_digest"] == summary(ref)["state_digest"] and s["run"]["threads"] == 2
    # With two threads the run tuned its loops (runner/thread_tuner.hpp), the same bits either
    # way; tune_threads=False keeps the thresholds (every step under them).
    assert s["process"]["thread_tuning"]["enabled"]
    same_summaries(ref, other)
    kept = lsm.run(FLAT, out=str(tmp_path / "kept"), overrides={**small, **CKPT}, threads=2,
                   tune_threads=False)
    tuning = kept["process"]["thread_tuning"]
    assert not tuning["enabled"] and tuning["steps_on_threads"] == kept["run"]["steps"]
    assert kept["state_digest"] == summary(ref)["state_digest"]


INTERRUPTED = r"""
import os, signal, sys
import lsm
try:
    lsm.run(sys.argv[1], out=sys.argv[2], overrides=sys.argv[3:])  # "key=value" texts
except lsm.Interrupted as e:
    print("interrupted", e.exit_code, flush=True)
    # Python's own handler is back: SIGINT is a KeyboardInterrupt again.
    try:
        os.kill(os.getpid(), signal.SIGINT)
        signal.pause()
    except KeyboardInterrupt:
        print("KeyboardInterrupt", flush=True)
"""


def test_a_signal_stops_a_python_run_with_a_checkpoint_the_cli_resumes(tmp_path, small):
    # lsm-runner's rule (runner/main.cpp): SIGTERM finishes the step, checkpoints, stops (5).
    o = {**small, **CKPT, "time.duration": 1000, "checkpoint.every_model_time": 100}
    ref, split = str(tmp_path / "ref"), str(tmp_path / "split")
    p = subprocess.Popen([sys.executable, "-c", INTERRUPTED, FLAT, split, *set_args(o)[1::2]],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.time()
    while not glob.glob(os.path.join(split, "checkpoints", "ckpt_*.h5")):
        assert p.poll() is None and time.time() - t0 < 60, p.communicate()
        time.sleep(0.01)
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=60)
    assert out.split() == ["interrupted", "5", "KeyboardInterrupt"], err
    assert not os.path.exists(os.path.join(split, "summary.json"))
    cli(FLAT, "--quiet", "--out", split, "--resume", *set_args(o))
    cli(FLAT, "--quiet", "--out", ref, *set_args(o))
    assert summary(split)["run"]["resumes"] == 1
    assert summary(split)["state_digest"] == summary(ref)["state_digest"]
