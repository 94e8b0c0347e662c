"""lsm.Simulation: the same bits as lsm-runner, callbacks on their cadence, arrays as views."""
import gc
import os
import threading
import time

import numpy as np
import pytest

import lsm
from conftest import FLAT, cli, set_args, summary


def test_python_stepped_digest_is_the_cli_digest(tmp_path, small):
    out = str(tmp_path / "cli")
    cli(FLAT, "--quiet", "--out", out, *set_args(small))
    ref = summary(out)
    sim = lsm.Simulation(lsm.load_scenario(FLAT, overrides=small))
    assert sim.run() is True  # to time.duration, lsm-runner's stop rule
    assert sim.steps == ref["run"]["steps"]
    assert sim.time == ref["run"]["model_time"]
    assert sim.state_digest() == ref["state_digest"]
    # The same steps taken in pieces (step(n), run(until), callbacks, 2 threads) end alike:
    # nothing of the stepping lives outside the State.
    sim2 = lsm.Simulation(lsm.load_scenario(FLAT, overrides=small), threads=2)
    sim2.step(10)
    sim2.run(until=50.0)
    sim2.run(every=7.0, callback=lambda s: None)
    assert sim2.steps == ref["run"]["steps"]
    assert sim2.state_digest() == ref["state_digest"]


def test_dict_scenario_is_the_files(small):
    # scenario_from_dict of the file's resolved document resolves to the same document.
    sc = lsm.load_scenario(FLAT, overrides=small)
    sd = lsm.scenario_from_dict(sc.resolved)
    assert sd.sha256 == sc.sha256
    a, b = lsm.Simulation(sc), lsm.Simulation(sd)
    a.step(20)
    b.step(20)
    assert a.state_digest() == b.state_digest()


FIXED = {"time.policy": "fixed", "time.dt": 0.1}


def test_callback_cadence_and_stop(small):
    # Fixed dt = 0.1: the first step at or past each multiple of every = 1 is every 10th step
    # (the cadence's slack is 1e-6 dt, outputs.hpp; the time is a sum of 0.1's).
    sim = lsm.Simulation(lsm.load_scenario(FLAT, overrides={**small, **FIXED}))
    calls = []
    assert sim.run(until=10.0, every=1.0, callback=lambda s: calls.append((s.steps, s.time)))
    assert [c[0] for c in calls] == [10 * k for k in range(1, 11)]
    assert all(abs(t - k) < 1e-9 for (_, t), k in zip(calls, range(1, 11)))
    # A callback returning False stops the run right after the step it saw.
    sim = lsm.Simulation(lsm.load_scenario(FLAT, overrides={**small, **FIXED}))
    stopped = sim.run(until=100.0, every=0.5, callback=lambda s: s.time < 5.0 - 1e-9)
    assert stopped is False
    assert sim.steps == 50 and abs(sim.time - 5.0) < 1e-9
    # numpy's False stops too (a condition on an array), None goes on.
    sim = lsm.Simulation(lsm.load_scenario(FLAT, overrides={**small, **FIXED}))
    assert sim.run(until=3.0, callback=lambda s: None) and sim.steps == 30
    assert sim.run(until=10.0, callback=lambda s: np.float64(s.time) < 4.0 - 1e-9) is False
    assert sim.steps == 40
    # Without `every`, after every step; a condition on the observables.
    sim = lsm.Simulation(lsm.load_scenario(FLAT, overrides=small))
    sim.run(callback=lambda s: not s.observables["loaded"])
    assert sim.observables["loaded"]
    assert sim.time < small["time.duration"]


def test_callback_exception_propagates_and_the_simulation_goes_on(small):
    sim = lsm.Simulation(lsm.load_scenario(FLAT, overrides=small))

    def boom(s):
        raise KeyError("stop here")

    with pytest.raises(KeyError):
        sim.run(callback=boom)
    assert sim.steps == 1
    sim.step(2)
    assert sim.steps == 3


def test_shapes_kinds_and_views(small):
    sim = lsm.Simulation(lsm.load_scenario(FLAT, overrides=small))
    nx, rows = small["geometry.nx"], small["geometry.block_rows"]
    n = nx * 2 * rows  # two blocks of nx x block_rows (docs/MODEL.md, "Units and interactions")
    assert sim.n == n
    for a in (sim.x, sim.z, sim.vx, sim.vz, sim.heat, sim.kind, sim.grain, sim.region):
        assert a.shape == (n,)
    nb = sim.bonds.shape[0]
    assert sim.bonds.shape == (nb, 2) and sim.broken.shape == (nb,) and sim.bond_class.shape == (nb,)
    assert sim.broken.dtype == np.bool_ and not sim.broken.any()
    assert (sim.bonds[:, 0] < sim.bonds[:, 1]).all()  # Bond: i < j
    # Each row's particles bond to their row neighbours and to the rows above and below: per
    # block 3 nx bonds per row boundary crossed plus nx per row (periodic), none across the fault.
    assert nb == 2 * (nx * rows + 2 * nx * (rows - 1))
    assert (sim.kind == lsm.KIND_TOP_PLATE).sum() == nx
    assert (sim.kind == lsm.KIND_BOTTOM_PLATE).sum() == nx
    assert list(sim.top_plate) == list(np.flatnonzero(sim.kind == lsm.KIND_TOP_PLATE))
    assert sim.upper_face.shape == (nx,) and sim.lower_face.shape == (nx,)
    x, z = sim.positions
    before = x.copy()
    assert not x.flags.writeable
    with pytest.raises(ValueError):
        x[0] = 1.0
    sim.step(30)
    # Views, not copies: the array taken before the steps shows the State after them.
    assert np.shares_memory(x, sim.x) and x.ctypes.data == sim.x.ctypes.data
    assert np.array_equal(x, sim.x) and not np.array_equal(x, before)
    assert sim.velocities[1].ctypes.data == sim.vz.ctypes.data
    # Each half kick trades the velocity buffers with its start arrays (stepper.cpp, free_kick),
    # twice a step: after one step, an odd count, the view is still the State's own buffer.
    vx = sim.vx
    sim.step(1)
    assert vx.ctypes.data == sim.vx.ctypes.data and np.array_equal(vx, sim.vx)
    # Contacts: touching unbonded pairs, r < r0 = 1 by definition (workspace.hpp).
    c = sim.contacts
    assert len(c) == sim.observables["contacts"] > 0
    assert (c["r"] < 1.0).all() and (c["i"] < c["j"]).all()
    assert sim.contacts is c  # one copy per step, not per call
    # A view keeps its Simulation alive.
    del sim
    gc.collect()
    assert np.isfinite(x).all() and x.shape == (n,)


def test_ledger_and_observables(small):
    sim = lsm.Simulation(lsm.load_scenario(FLAT, overrides=small))
    sim.run()
    L, o = sim.ledger, sim.observables
    # The balance of docs/MODEL.md, "Energy ledger", E_ke + E_p + E_f + E_v + E_h - W_ext = E0,
    # within the run's own measured maximum imbalance.
    imbalance = o["E_ke"] + o["E_p"] + L["E_f"] + L["E_v"] + L["E_h"] - L["W_ext"] - L["E0"]
    assert abs(imbalance) <= L["max_abs_imbalance"] * (1 + 1e-12)
    assert L["W_ext"] == L["W_H"] + L["W_top"] + L["W_bottom"]
    assert o["time"] == sim.time


def test_gil_is_released_while_stepping(small):
    # A second Python thread runs while one thread steps: it finds the Simulation busy (and is
    # refused, rather than racing the step). The Simulation is busy only inside step()/run()'s
    # stepping (lsm_module.cpp, advance), so with the GIL held there no other thread could run
    # while it is busy: a single sighting shows the GIL released; sightings in three 10 ms slices
    # of the stepping show it released more than once.
    sim = lsm.Simulation(lsm.load_scenario(FLAT, overrides={**small, "time.duration": 5000}))
    seen, span = [], []
    started = threading.Event()

    def stepper():
        started.set()
        t0 = time.monotonic()
        sim.step(4000)
        span.extend([t0, time.monotonic()])

    t = threading.Thread(target=stepper)
    t.start()
    started.wait()
    while t.is_alive():
        try:
            sim.steps
        except RuntimeError as e:
            assert "stepping in another thread" in str(e)
            seen.append(time.monotonic())
    t.join()
    t0, t1 = span
    slices = max(1, int((t1 - t0) / 0.01))
    covered = {int((s - t0) / 0.01) for s in seen if t0 <= s < t1}
    assert len(covered) >= min(3, slices), (len(covered), slices)
    assert sim.steps == 4000


def test_a_callback_may_step(small):
    sim = lsm.Simulation(lsm.load_scenario(FLAT, overrides=small))
    sim.run(callback=lambda s: s.step(2) or False)
    assert sim.steps == 3


def test_threads_are_checked(small):
    sc = lsm.load_scenario(FLAT, overrides=small)
    with pytest.raises(lsm.InputError):
        lsm.Simulation(sc, threads=0)
    assert lsm.Simulation(sc, threads=2).threads == 2
