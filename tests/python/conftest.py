"""Shared set-up of the Python module's tests (tests/CMakeLists.txt runs them with pytest):
PYTHONPATH holds build/python, LSM_RUNNER the lsm-runner they compare with, LSM_SOURCE_DIR the
source tree."""
import json
import os
import subprocess

import pytest

RUNNER = os.environ.get("LSM_RUNNER", "")
SRC = os.environ.get("LSM_SOURCE_DIR", os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))))
FLAT = os.path.join(SRC, "scenarios", "flat_fault.yaml")
# The flat fault made small: 2 x (32 x 8) particles, about 1,000 steps to t = 200 (0.1 s).
SMALL = {"geometry.nx": 32, "geometry.block_rows": 8, "time.duration": 200,
         "loading.plate_speed_vp": 0.003, "output.snapshot_interval": 0}


def set_args(overrides):
    """The overrides as lsm-runner's --set arguments."""
    args = []
    for k, v in overrides.items():
        args += ["--set", f"{k}={json.dumps(v) if not isinstance(v, str) else v}"]
    return args


def cli(*args, check=True):
    """lsm-runner with these arguments; (returncode, stderr)."""
    assert RUNNER, "LSM_RUNNER is not set"
    p = subprocess.run([RUNNER, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                       timeout=300)
    if check:
        assert p.returncode == 0, p.stderr
    return p.returncode, p.stderr


def summary(out):
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


@pytest.fixture
def small():
    return dict(SMALL)
