"""lsm: the Lattice Solid Model with intrinsic friction (Place & Mora 1999) from Python.

The same loader, lattice builder, stepper, checkpoint reader and run as lsm-runner (one
implementation, the same bits; docs/PYTHON.md):

    sc = lsm.load_scenario("scenarios/flat_fault.yaml", overrides={"time.duration": 500})
    sim = lsm.Simulation(sc)           # the lattice, as lsm-runner builds it
    sim.run(until=100)                 # or sim.step(n), sim.run(every=10, callback=f)
    sim.x, sim.vz, sim.broken          # read-only numpy views of the State (no copy)
    sim.state_digest()                 # summary.json's state_digest after the same steps
    summary = lsm.run(sc, out="runs/x")  # lsm-runner's run and outputs; the summary as a dict
    ck = lsm.open_checkpoint("runs/x/checkpoints/ckpt_000000001234.h5")

Errors are the classes of lsm.errors, one per lsm-runner exit code (ScenarioError: 2, with
file, line, column and key_path; NumericalError: 3; OutputError: 4; Interrupted: 5).
"""
import types

from . import errors
from .errors import (CheckpointError, Error, InputError, Interrupted, NumericalError,
                     OutputError, ScenarioError)
from ._lsm import (KIND_BOTTOM_PLATE, KIND_FREE, KIND_TOP_PLATE, REGION_GOUGE,
                   REGION_LOWER_BLOCK, REGION_UPPER_BLOCK, SERIES_COLUMNS, Scenario, Simulation,
                   __version__, load_scenario, run, scenario_from_dict)
from . import _lsm


class Checkpoint(types.SimpleNamespace):
    """What lsm.open_checkpoint returns.

    path, state_digest, scenario (an lsm.Scenario), scenario_sha256, code_version;
    observables (dict, of the step that led to the State);
    state: dict of the State's fields (step, time, x, z, vx, vz, bond_broken, heat as numpy
        arrays; pairs {key, state, accel, shear}; friction, dt and ledger as dicts);
    progress: dict of the runner's progress (series {column: array}, next_sample, events
        [dict per slip event], resumes, resumed_from_step, warnings)."""


def open_checkpoint(path):
    """A checkpoint's State, scenario and progress, as lsm-runner --resume reads them (the
    file's checksum first, then format, versions and digests; lsm.CheckpointError if any fails)."""
    return Checkpoint(**_lsm.open_checkpoint(path))


Simulation.positions = property(lambda self: (self.x, self.z),
                                doc="(x, z): read-only views of the positions (x wrapped into "
                                    "[0, length_x) on a periodic lattice)")
Simulation.velocities = property(lambda self: (self.vx, self.vz),
                                 doc="(vx, vz): read-only views of the velocities")

__all__ = ["Checkpoint", "CheckpointError", "Error", "InputError", "Interrupted",
           "NumericalError", "OutputError", "Scenario", "ScenarioError", "Simulation",
           "SERIES_COLUMNS", "KIND_FREE", "KIND_TOP_PLATE", "KIND_BOTTOM_PLATE",
           "REGION_LOWER_BLOCK", "REGION_GOUGE", "REGION_UPPER_BLOCK", "errors",
           "load_scenario", "open_checkpoint", "run", "scenario_from_dict", "__version__"]
