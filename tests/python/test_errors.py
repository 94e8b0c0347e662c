"""Errors: the CLI's messages and positions, and its exit codes' meanings as exception classes."""
import glob
import os
import re

import pytest

import lsm
from conftest import FLAT, SRC, cli, set_args

BAD = sorted(glob.glob(os.path.join(SRC, "tests", "data", "bad_scenarios", "*.yaml")))


def header(path, field):
    """A bad scenario's '# field: value' header line (tests/data/bad_scenarios)."""
    with open(path, "rb") as f:
        for line in f.read().decode("utf-8", "replace").splitlines():
            m = re.match(r"# %s: (.*)$" % field, line)
            if m:
                return m.group(1)
    return None


def refusal(path, overrides=None):
    """What the runner's loader raises, via Simulation (which checks what a run checks)."""
    with pytest.raises(lsm.InputError) as e:
        lsm.Simulation(lsm.load_scenario(path, overrides=overrides))
    return e.value


def test_every_bad_scenario_raises_with_its_position():
    assert len(BAD) >= 25
    for path in BAD:
        e = refusal(path)
        assert e.exit_code == 2
        at, key, expect = header(path, "at"), header(path, "key"), header(path, "expect")
        if isinstance(e, lsm.ScenarioError):
            assert e.file == path
            assert str(e).startswith(f"{path}:{e.line}:{e.column}: ")
            if at:  # "none": no position applies (line and column 0)
                assert f"{e.line}:{e.column}" == ("0:0" if at == "none" else at), (path, str(e))
            if key:
                assert e.key_path == key, (path, str(e))
        if expect:
            assert expect in str(e), (path, str(e))


def test_messages_are_the_clis(tmp_path):
    # The CLI prints "lsm-runner: error: <message>" (runner/main.cpp); the exception's str() is
    # <message>, for a sample of the refusals (each kind of check: syntax, type, range, key).
    for name in ("overflowing_number.yaml", "boolean_words_for_integer.yaml",
                 "control_character.yaml", "absurd_lattice_size.yaml"):
        path = os.path.join(SRC, "tests", "data", "bad_scenarios", name)
        rc, err = cli(path, "--quiet", "--out", str(tmp_path / "o"), check=False)
        assert rc == 2
        assert err.strip() == "lsm-runner: error: " + str(refusal(path)), name


def test_override_errors_name_the_override():
    with pytest.raises(lsm.ScenarioError) as e:
        lsm.load_scenario(FLAT, overrides={"material.mu": "abc"})
    assert (e.value.file, e.value.line, e.value.column) == ("--set material.mu=abc", 1, 13)
    assert e.value.key_path == "material.mu"
    with pytest.raises(lsm.ScenarioError, match="did you mean 'mu'"):
        lsm.load_scenario(FLAT, overrides=["material.mux=1"])


def test_dict_errors_point_into_the_written_text():
    d = {"name": "x", "geometry": {"nx": 16, "block_rows": 6}, "material": {"mu": "much"}}
    with pytest.raises(lsm.ScenarioError) as e:
        lsm.scenario_from_dict(d, name="my dict")
    err = e.value
    assert err.file == "my dict" and err.key_path == "material.mu"
    # The position is that of the value in the YAML the dict was written as.
    text = lsm.scenario_from_dict({**d, "material": {"mu": 0.5}}).text
    line = text.splitlines()[err.line - 1]
    assert line.strip().startswith("mu:") and err.column == line.index("mu:") + 5
    with pytest.raises(TypeError, match="material.mu"):
        lsm.scenario_from_dict({"name": "x", "material": {"mu": object()}})
    loop = {"name": "x"}
    loop["material"] = loop  # contains itself: refused, not recursed into forever
    with pytest.raises(ValueError, match="nested deeper"):
        lsm.scenario_from_dict(loop)
    with pytest.raises(lsm.ScenarioError, match="finite"):
        lsm.scenario_from_dict({"name": "x", "material": {"mu": float("inf")}})


def test_numerical_failure_is_exit_3s(tmp_path, small):
    # Above the lattice's step limit 2/sqrt(6) = 0.8165 (docs/MODEL.md) the run blows up.
    bad = {**small, "time.policy": "fixed", "time.dt": 0.83, "time.allow_unstable_dt": True}
    rc, err = cli(FLAT, "--quiet", "--out", str(tmp_path / "cli"), *set_args(bad), check=False)
    assert rc == 3
    sim = lsm.Simulation(lsm.load_scenario(FLAT, overrides=bad))
    with pytest.raises(lsm.NumericalError) as e:
        sim.run()
    assert e.value.exit_code == 3
    assert re.search(r"numerical failure at step \d+, t = [0-9.]+: ", str(e.value))
    assert str(e.value) in err  # the same failure at the same step
    # The failed step left the State halfway (time advanced, step count not): later steps
    # moved time on while the step count stayed, and the State kept changing. Now refused.
    time, digest = sim.time, sim.state_digest()
    for _ in range(2):
        with pytest.raises(lsm.NumericalError, match="takes no more steps"):
            sim.step(5)
    assert (sim.time, sim.state_digest()) == (time, digest)
    with pytest.raises(lsm.NumericalError):
        lsm.run(FLAT, out=str(tmp_path / "py"), overrides=bad)
    assert not os.path.exists(tmp_path / "py" / "summary.json")
    # Without the switch the step is refused up front, like the CLI's exit 2.
    with pytest.raises(lsm.ScenarioError, match="2/sqrt"):
        lsm.Simulation(lsm.load_scenario(FLAT, overrides={**bad, "time.allow_unstable_dt": False}))


def test_arguments_python_would_refuse_are_refused(tmp_path):
    import numpy as np
    # An __index__ that raises (a numpy array's) left its exception set behind a ScenarioError
    # about "<NULL>", or a SystemError.
    with pytest.raises(TypeError, match="material.mu: a ndarray is not a number"):
        lsm.load_scenario(FLAT, overrides={"material.mu": np.array([0.5, 0.6])})
    with pytest.raises(TypeError, match="material.mu: a ndarray is not a number"):
        lsm.scenario_from_dict({"name": "a", "material": {"mu": np.array([0.5, 0.6])}})
    # A key that is not a str, nested: RuntimeError ("Unable to cast"), the internal-error class.
    with pytest.raises(TypeError, match="keys are strings, not int"):
        lsm.scenario_from_dict({"name": "a", "material": {1: 2}})
    # bytes paths were read as "b'...'"; a NUL cut the path short and used another file.
    assert lsm.load_scenario(os.fsencode(FLAT)).sha256 == lsm.load_scenario(FLAT).sha256
    with pytest.raises(ValueError, match="embedded null byte"):
        lsm.load_scenario(FLAT + "\0junk")
    with pytest.raises(ValueError, match="embedded null byte"):
        lsm.run(FLAT, out=str(tmp_path / "nul") + "\0/evil")
    # A missing checkpoint was "no valid checksum file (incomplete write)".
    with pytest.raises(lsm.CheckpointError, match="no such file"):
        lsm.open_checkpoint(str(tmp_path / "missing.h5"))
    with pytest.raises(lsm.CheckpointError, match="is a directory"):
        lsm.open_checkpoint(str(tmp_path))
    # A sweep's scenario built its base run, which is none of the sweep's cases.
    with pytest.raises(lsm.ScenarioError, match="the scenario is a sweep"):
        lsm.Simulation(lsm.load_scenario(os.path.join(SRC, "scenarios", "mu_sweep.yaml")))


def test_objects_made_by_new_alone_are_refused_until_initialised(small):
    # Cls.__new__(Cls) without __init__ handed the methods raw storage: attribute reads crashed
    # the interpreter (or returned garbage).
    sc = lsm.load_scenario(FLAT, overrides=small)
    for cls, attrs in ((lsm.Simulation, ("step", "time", "x", "threads", "scenario")),
                       (lsm.Scenario, ("name", "sha256", "resolved"))):
        o = cls.__new__(cls)
        for name in attrs:
            with pytest.raises(TypeError, match="never initialised"):
                getattr(o, name)
        with pytest.raises(TypeError, match="never initialised"):
            repr(o)
    o = lsm.Simulation.__new__(lsm.Simulation)
    o.__init__(sc)  # built late, then usable
    o.step(2)
    assert o.steps == 2


def test_a_simulation_of_none_is_a_type_error():
    # None reached the C++ side as an empty scenario pointer: a segmentation fault.
    with pytest.raises(TypeError, match="not None"):
        lsm.Simulation(None)


def test_output_failure_is_exit_4s(tmp_path, small):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc, _ = cli(FLAT, "--quiet", "--out", str(blocker), *set_args(small), check=False)
    assert rc == 4
    with pytest.raises(lsm.OutputError) as e:
        lsm.run(FLAT, out=blocker, overrides=small)
    assert e.value.exit_code == 4 and isinstance(e.value, OSError)


def test_a_sweep_runs_one_case(tmp_path):
    sweep = os.path.join(SRC, "scenarios", "mu_sweep.yaml")
    small = {"geometry.nx": 16, "geometry.block_rows": 6, "time.duration": 50,
             "output.snapshot_interval": 0}
    with pytest.raises(lsm.ScenarioError, match="sweep_case"):
        lsm.run(sweep, out=tmp_path / "s", overrides=small)
    s = lsm.run(sweep, out=tmp_path / "s", overrides=small, sweep_case=1)
    assert s["sweep_case"]["index"] == 1 and os.path.exists(tmp_path / "s" / "case_001" / "summary.json")
    with pytest.raises(lsm.ScenarioError, match="sweep has"):
        lsm.run(sweep, out=tmp_path / "s", overrides=small, sweep_case=10 ** 6)
