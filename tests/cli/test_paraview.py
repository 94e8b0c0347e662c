#!/usr/bin/python3
"""ParaView opens the snapshots: a short flat-fault run's snapshots.xdmf (particles),
snapshot_bonds.xdmf (bonds as line cells) and snapshot_contacts.xdmf (contacts as line cells)
are each read with ParaView's own Xdmf3 reader (`simple.Xdmf3ReaderS`) under `pvpython`, the
pipeline is updated at the last snapshot, and every file must give points and cells.

    /usr/bin/python3 tests/cli/test_paraview.py RUNNER SOURCE_DIR   (or: cd build && ctest -L paraview)

Where pvpython is not on PATH (Debian: apt-get install paraview) it prints why and exits 77,
which CTest reports as skipped.
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile

SKIP = 77  # CTest SKIP_RETURN_CODE
FILES = ("snapshots.xdmf", "snapshot_bonds.xdmf", "snapshot_contacts.xdmf")

# Run by pvpython: for each file, the number of points and cells the Xdmf3 reader produces at
# the file's last time step, as JSON on the last line of stdout.
PV_SCRIPT = r"""
import json, sys
from paraview import simple
# The reader's Python name (the "XDMF3 Reader (Spatial)" of the GUI); some releases spell it
# in capitals.
reader = getattr(simple, "Xdmf3ReaderS", None) or getattr(simple, "XDMF3ReaderS")
counts = {}
for path in sys.argv[1:]:
    r = reader(FileName=[path])
    tv = r.TimestepValues  # a list, a single number for one step, or empty
    times = list(tv) if hasattr(tv, "__len__") else [float(tv)]
    times = times or [0.0]
    r.UpdatePipeline(time=times[-1])
    info = r.GetDataInformation()
    counts[path] = {"points": info.GetNumberOfPoints(), "cells": info.GetNumberOfCells(),
                    "steps": len(times)}
    simple.Delete(r)
print(json.dumps(counts))
"""


def main():
    runner, src = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    pvpython = shutil.which("pvpython")
    if pvpython is None:
        print("test_paraview: SKIPPED: pvpython not found on PATH (Debian: apt-get install paraview)")
        return SKIP
    tmp = tempfile.mkdtemp(prefix="lsm-paraview-")
    try:
        out = os.path.join(tmp, "run")
        # The flat fault of test_cli.py's contact test: at 300 MPa the faces interlock within
        # the P-wave crossing time of 16 rows (~15 time units), so the snapshots at t = 100,
        # 200, 300 hold particles, intact bonds and contacts.
        p = subprocess.run([runner, os.path.join(src, "scenarios", "flat_fault.yaml"), "--out", out,
                            "--quiet", "--set", "geometry.nx=16", "--set", "geometry.block_rows=8",
                            "--set", "time.duration=300", "--set", "output.snapshot_interval=100"],
                           capture_output=True, text=True, timeout=600)
        if p.returncode != 0:
            print(f"test_paraview: FAILED: the run failed: {p.stderr}", file=sys.stderr)
            return 1
        script = os.path.join(tmp, "read.py")
        with open(script, "w") as f:
            f.write(PV_SCRIPT)
        paths = [os.path.join(out, n) for n in FILES]
        p = subprocess.run([pvpython, "--force-offscreen-rendering", script, *paths],
                           capture_output=True, text=True, timeout=600)
        if p.returncode != 0 or not p.stdout.strip():
            print(f"test_paraview: FAILED: pvpython exited {p.returncode}: {p.stderr}", file=sys.stderr)
            return 1
        counts = json.loads(p.stdout.strip().splitlines()[-1])
        failed = False
        for path in paths:
            c = counts[path]
            print(f"test_paraview: {os.path.basename(path)}: {c['points']} points, "
                  f"{c['cells']} cells, {c['steps']} time steps")
            # Empty cells were the reader's failure mode (a view empty unless "Point Gaussian").
            if c["points"] <= 0 or c["cells"] <= 0:
                failed = True
        if failed:
            print("test_paraview: FAILED: a file gave no points or no cells", file=sys.stderr)
            return 1
        print("test_paraview: OK")
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
