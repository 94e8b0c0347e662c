#!/usr/bin/python3
"""Shared readers for lsm-runner output directories.

An output directory holds ``summary.json`` (schemas/summary.schema.json) and the time
series, either ``timeseries.h5`` (one 1-D dataset per column under the group
``/timeseries``) or ``timeseries.csv`` (a header line of column names, then one row per
sample). When both exist the HDF5 file is read.

    import lsmio
    summary = lsmio.load_summary(outdir)
    ts = lsmio.load_timeseries(outdir)   # Timeseries: ts["t"], ts.columns, ts.source
    for path in lsmio.snapshot_files(outdir):   # snapshots/snap_*.h5, in time order
        snap = lsmio.read_snapshot(path)         # every dataset (or keys=...), and snap["time"]

Every failure to find or parse an input raises LsmIOError with a message naming the file.
Standard library + numpy (+ h5py, imported only when an .h5 file is read).
"""
import csv
import json
import os

import numpy as np

SUMMARY_NAME = "summary.json"
TIMESERIES_H5 = "timeseries.h5"
TIMESERIES_CSV = "timeseries.csv"
TIMESERIES_GROUP = "timeseries"

# The columns lsm-runner writes, in its order.
COLUMNS = ("t", "dt", "mu_f", "plate_normal", "plate_shear", "E_ke", "E_p", "E_f", "E_v",
           "E_h", "E_h_neg", "W_ext", "E_th", "energy_error", "vmax", "top_z", "bottom_z",
           "contacts", "bonds_broken", "fault_slip", "grain_slip_heat", "grain_centre_heat")


SUMMARY_FORMAT = "lsm-summary/1"
SUMMARY_SECTIONS = {"scenario": dict, "model": dict, "dt": dict, "run": dict, "energy": dict,
                    "heat": dict, "mu_f": dict, "bonds": dict, "friction": dict, "events": dict,
                    "state_digest": str}


# The directory above analysis/: the repository, or PREFIX/share/lsm for an installed copy
# (whose runner is PREFIX/bin/lsm-runner).
HOME = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def default_runner():
    """This checkout's build/lsm-runner, else the installed one beside these scripts, else
    lsm-runner on PATH (the name alone if none is found: the caller says so)."""
    import shutil
    for path in (os.path.join(HOME, "build", "lsm-runner"),
                 os.path.join(os.path.dirname(os.path.dirname(HOME)), "bin", "lsm-runner")):
        if os.access(path, os.X_OK):
            return path
    return shutil.which("lsm-runner") or "lsm-runner"


def shipped_scenario(name):
    """A scenario shipped with lsm (scenarios/NAME), in the checkout or the installed copy."""
    return os.path.join(HOME, "scenarios", name)


class LsmIOError(Exception):
    """An input file is missing or cannot be read."""


def load_json(path):
    """Parses the JSON file at path; LsmIOError if it is missing or not valid JSON."""
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except FileNotFoundError:
        raise LsmIOError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise LsmIOError(f"{path}: is a directory, not a file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise LsmIOError(f"{path}: cannot read: {e}") from None
    except json.JSONDecodeError as e:
        raise LsmIOError(f"{path}: not valid JSON: {e}") from None


def load_summary(outdir):
    """The run's summary.json as a dict."""
    if not os.path.isdir(outdir):
        raise LsmIOError(f"{outdir}: not a directory")
    path = os.path.join(outdir, SUMMARY_NAME)
    if not os.path.exists(path):
        raise LsmIOError(f"{outdir}: no {SUMMARY_NAME} (is this an lsm-runner output directory?)")
    return load_summary_file(path)


def load_summary_file(path):
    """A summary.json given by its path, or by its run's directory; LsmIOError unless it is an
    lsm-runner summary (its format and required sections)."""
    if os.path.isdir(path):
        return load_summary(path)
    s = load_json(path)
    if not isinstance(s, dict):
        raise LsmIOError(f"{path}: expected a JSON object at the top level")
    # The schema's required sections and their kinds (schemas/summary.schema.json; a unit test
    # keeps the two equal): a file without them is not a summary to draw figures from.
    if s.get("format") != SUMMARY_FORMAT:
        raise LsmIOError(f"{path}: not an lsm-runner summary (format {s.get('format')!r}, "
                         f"expected {SUMMARY_FORMAT!r})")
    for key, kind in SUMMARY_SECTIONS.items():
        if not isinstance(s.get(key), kind):
            raise LsmIOError(f"{path}: not an lsm-runner summary ('{key}' is "
                             f"{type(s.get(key)).__name__ if key in s else 'missing'}, expected "
                             f"{'an object' if kind is dict else 'a string'})")
    return s


def load_sweep(sweep_dir):
    """A sweep's index and its cases: (index, finished, left_out). finished: (case, summary) of
    every case whose summary is of its own values and scenario (the index's sha256, the
    summary's scenario.sha256); left_out: why each other case is not (missing, unfinished, or a
    result of another sweep's values, durations or --set). LsmIOError if it is not a sweep."""
    path = os.path.join(sweep_dir, "sweep_index.json")
    index = load_json(path)
    cases = index.get("cases") if isinstance(index, dict) else None
    if not isinstance(cases, list) or not cases or not all(
            isinstance(c, dict) and isinstance(c.get("name"), str) and
            isinstance(c.get("dir"), str) and isinstance(c.get("values"), dict) for c in cases):
        raise LsmIOError(f"{path}: not an lsm-runner sweep index (expected a list of cases "
                         "with name, dir and values)")
    finished, left_out = [], []
    for c in cases:
        run = os.path.join(sweep_dir, c["dir"])
        if not os.path.exists(os.path.join(run, SUMMARY_NAME)):
            left_out.append(f"{c['name']}: no summary (status {c.get('status', '?')})")
            continue
        s = load_summary(run)
        values = (s.get("sweep_case") or {}).get("values", c["values"])
        if values != c["values"]:
            left_out.append(f"{c['name']}: its summary is of other values ({values}, index "
                            f"{c['values']})")
        elif "sha256" in c and s["scenario"].get("sha256") != c["sha256"]:
            left_out.append(f"{c['name']}: its summary is of another scenario (sha256 "
                            f"{str(s['scenario'].get('sha256'))[:12]}…, index {c['sha256'][:12]}…)")
        else:
            finished.append((c, s))
    return index, finished, left_out


def unfinished_sweep(left_out, total):
    """The error for a sweep whose cases are not all its finished results."""
    return (f"{len(left_out)} of {total} cases are not this sweep's finished results (run the "
            "sweep again to finish them, or give --partial):\n  " + "\n  ".join(left_out))


class Timeseries:
    """Columns of a time series as float64 numpy arrays of equal length.

    ``ts[name]`` is a column, ``name in ts`` tests for one, ``ts.columns`` lists them in
    file order, ``len(ts)`` is the number of samples, ``ts.source`` the file read and
    ``ts.notes`` remarks made while reading (e.g. columns of unequal length)."""

    def __init__(self, data, source, notes=None):
        self.data = data
        self.source = source
        self.notes = list(notes or [])

    @property
    def columns(self):
        return list(self.data)

    def __getitem__(self, name):
        return self.data[name]

    def __contains__(self, name):
        return name in self.data

    def __len__(self):
        return len(next(iter(self.data.values()))) if self.data else 0

    def get(self, name, default=None):
        return self.data.get(name, default)


def find_timeseries(outdir):
    """Path of the time series to read: timeseries.h5 if present, else timeseries.csv."""
    for name in (TIMESERIES_H5, TIMESERIES_CSV):
        p = os.path.join(outdir, name)
        if os.path.isfile(p):
            return p
    raise LsmIOError(f"{outdir}: no time series ({TIMESERIES_H5} or {TIMESERIES_CSV})")


def _equalize(data, source):
    notes = []
    lengths = {len(v) for v in data.values()}
    if len(lengths) > 1:
        n = min(lengths)
        notes.append(f"{os.path.basename(source)}: columns of unequal length "
                     f"({min(lengths)}..{max(lengths)}); truncated to {n} samples")
        data = {k: v[:n] for k, v in data.items()}
    return data, notes


def read_csv(path):
    """Reads a timeseries.csv: header of names, then numeric rows."""
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as e:
        raise LsmIOError(f"{path}: cannot read: {e}") from None
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows:
        raise LsmIOError(f"{path}: empty file (no header)")
    header = [c.strip() for c in rows[0]]
    if len(set(header)) != len(header) or any(not c for c in header):
        raise LsmIOError(f"{path}: bad header line {rows[0]!r}")
    values = np.empty((len(rows) - 1, len(header)))
    for i, r in enumerate(rows[1:]):
        if len(r) != len(header):
            raise LsmIOError(f"{path}: line {i + 2} has {len(r)} fields, header has {len(header)}")
        try:
            values[i] = [float(c) for c in r]
        except ValueError:
            raise LsmIOError(f"{path}: line {i + 2}: non-numeric value in {r!r}") from None
    data = {name: values[:, j].copy() for j, name in enumerate(header)}
    return Timeseries(data, path)


def read_h5(path):
    """Reads a timeseries.h5: 1-D datasets under /timeseries (or at the root if absent)."""
    try:
        import h5py
    except ImportError:
        raise LsmIOError(f"{path}: h5py is needed to read HDF5 (use /usr/bin/python3)") from None
    try:
        with h5py.File(path, "r") as f:
            group = f[TIMESERIES_GROUP] if TIMESERIES_GROUP in f else f
            if not isinstance(group, h5py.Group):
                raise LsmIOError(f"{path}: /{TIMESERIES_GROUP} is not a group")
            data = {}
            for name, obj in group.items():
                if isinstance(obj, h5py.Dataset) and obj.ndim == 1 and obj.dtype.kind in "fiub":
                    data[name] = np.asarray(obj[()], dtype=np.float64)
    except LsmIOError:
        raise
    except (OSError, KeyError, ValueError) as e:
        raise LsmIOError(f"{path}: cannot read HDF5: {e}") from None
    if not data:
        raise LsmIOError(f"{path}: no 1-D numeric datasets under /{TIMESERIES_GROUP}")
    order = [c for c in COLUMNS if c in data] + sorted(c for c in data if c not in COLUMNS)
    data = {c: data[c] for c in order}
    data, notes = _equalize(data, path)
    return Timeseries(data, path, notes)


def load_timeseries(outdir, require=("t",)):
    """The run's time series (h5 preferred over csv); LsmIOError if missing, unreadable,
    empty, or lacking a column in ``require``."""
    if not os.path.isdir(outdir):
        raise LsmIOError(f"{outdir}: not a directory")
    path = find_timeseries(outdir)
    ts = read_h5(path) if path.endswith(".h5") else read_csv(path)
    missing = [c for c in require if c not in ts]
    if missing:
        raise LsmIOError(f"{path}: missing column(s) {', '.join(missing)}")
    if len(ts) == 0:
        raise LsmIOError(f"{path}: no samples")
    return ts


def snapshot_files(outdir):
    """The run's snapshot files (snapshots/snap_<index>.h5), in time order."""
    import glob
    return sorted(glob.glob(os.path.join(outdir, "snapshots", "snap_*.h5")))


def read_snapshot(path, keys=None):
    """The datasets of one snapshot file (every one, or those named in keys) as numpy arrays,
    and its model time as "time"."""
    try:
        import h5py
    except ImportError:
        raise LsmIOError(f"{path}: h5py is needed to read HDF5 (use /usr/bin/python3)") from None
    try:
        with h5py.File(path, "r") as f:
            out = {k: f[k][()] for k in (f.keys() if keys is None else keys)}
            out["time"] = float(f.attrs["time"])
    except (OSError, KeyError, ValueError) as e:
        raise LsmIOError(f"{path}: cannot read the snapshot: {e}") from None
    return out
