"""docs/PYTHON.md's examples run as written: each ```python block in turn, as its own script,
from a directory laid out like the repository root (its scenarios/), in the order they appear
(the third reads what the second wrote)."""
import os
import re
import subprocess
import sys

from conftest import SRC


def blocks():
    with open(os.path.join(SRC, "docs", "PYTHON.md")) as f:
        return re.findall(r"^```python\n(.*?)^```$", f.read(), flags=re.S | re.M)


def test_the_examples_run_as_written(tmp_path):
    examples = blocks()
    assert len(examples) == 3
    os.symlink(os.path.join(SRC, "scenarios"), tmp_path / "scenarios")
    env = dict(os.environ, MPLBACKEND="Agg")
    for k, code in enumerate(examples, 1):
        p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, text=True,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, timeout=120)
        assert p.returncode == 0, f"example {k}:\n{p.stderr}"
        assert p.stdout.strip(), f"example {k} printed nothing"
    # What the examples say they make.
    assert (tmp_path / "runs" / "scan" / "mu_h.png").is_file()
    for mu in (0.2, 0.4, 0.8):
        assert (tmp_path / "runs" / "scan" / f"mu_{mu}" / "summary.json").is_file()
