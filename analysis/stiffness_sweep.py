#!/usr/bin/python3
"""Figures of a machine-stiffness sweep (scenarios/stiffness_sweep.yaml; docs/VALIDATION.md §8).

    /usr/bin/python3 analysis/stiffness_sweep.py SWEEP_DIR [--json]

For each case (SWEEP_DIR/case_NNN/summary.json), in the order of sweep_index.json: the machine
stiffness K (MPa/r0; "rigid" for the prescribed plate), the two blocks' own shear stiffness
k_block and the stiffness the fault is loaded with, k_eff = 1/(1/K + 1/k_block) (docs/MODEL.md,
"Machine stiffness"), the slip events (count; slip, stress drop and recurrence of those after
the first, the first being the loading from rest), the drop a spring of k_eff unloading over the
mean slip predicts, k_eff x slip, and mu_f's mean and standard deviation.

Two stress drops: the catalogue's (mu_peak - mu_trough, the extremes of mu_f during the event:
the plates feel the blocks' ringing and, through the artificial viscosity on the absolute
velocity, the drag of the slipping block), and the static one, sigma_n times mu_f at the last
sample before the event's start minus mu_f at the first sample after its end (the event ends
when the fault slip rate is below V and |v|max <= 2V: the ringing is over), from timeseries.csv.

k_block: a shear displacement of one plate against the other strains both blocks, h =
2 (block_rows - 1) sqrt(3)/2 r0 of bonded triangular lattice, of shear modulus sqrt(3)/4 k
in 2D, so k_block = (sqrt(3)/4) / h = 1 / (4 (block_rows - 1)) force per plate particle per
r0, converted to MPa/r0 by Eq. 92 as sigma_n (model.normal_force per model.sigma_n_mpa).
"""
import argparse
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import lsmio  # noqa: E402


STIFFNESS_KEY = "loading.machine_stiffness_mpa_per_r0"


def block_stiffness(model):
    """The two blocks' shear stiffness in series, model units (force per plate particle per r0)."""
    gouge = model.get("gouge", {}).get("rows", 0)
    block_rows = (model["rows"] - gouge) // 2
    return 1.0 / (4.0 * (block_rows - 1))


def per_mpa(model):
    """Model force per plate particle for 1 MPa (Eq. 92: linear in the stress)."""
    return model["normal_force"] / model["sigma_n_mpa"]


def series_mu(run_dir):
    """(t, mu_f) of a run's samples, from timeseries.csv."""
    import csv
    t, mu = [], []
    with open(os.path.join(run_dir, "timeseries.csv")) as f:
        for r in csv.DictReader(f):
            t.append(float(r["t"]))
            mu.append(float(r["mu_f"]))
    return t, mu


def static_drops(events, t, mu, sigma_n):
    """sigma_n (mu_f before each event - mu_f after it), MPa: the samples around it."""
    import bisect
    out = []
    for e in events:
        i = bisect.bisect_left(t, e["t_start"]) - 1
        j = bisect.bisect_right(t, e["t_end"])
        if i >= 0 and j < len(t):
            out.append(sigma_n * (mu[i] - mu[j]))
    return out


def case_row(s, series=None):
    """One case's figures from its summary (and its (t, mu_f) series for the static drop)."""
    m = s["model"]
    kb = block_stiffness(m) / per_mpa(m)  # MPa/r0
    machine = s.get("machine")
    K = machine["stiffness_mpa_per_r0"] if machine else math.inf
    k_eff = 1.0 / (1.0 / K + 1.0 / kb)
    events = s["events"]["list"]
    later = events[1:]
    mean = (lambda xs: sum(xs) / len(xs) if xs else None)
    slip = mean([e["slip"] for e in later])
    starts = [e["t_start"] for e in later]
    static = static_drops(later, *series, m["sigma_n_mpa"]) if series else []
    return {
        "K_mpa_per_r0": K if machine else "rigid",
        "k_block_mpa_per_r0": kb,
        "k_eff_mpa_per_r0": k_eff,
        "events": len(events),
        "first_event_t": events[0]["t_start"] if events else None,
        "slip": slip,
        "stress_drop_mpa": mean([e["stress_drop_mpa"] for e in later]),
        "stress_drop_min_mpa": min([e["stress_drop_mpa"] for e in later], default=None),
        "stress_drop_max_mpa": max([e["stress_drop_mpa"] for e in later], default=None),
        "static_drop_mpa": mean(static),
        "predicted_drop_mpa": k_eff * slip if slip is not None else None,
        "recurrence": (starts[-1] - starts[0]) / (len(starts) - 1) if len(starts) > 1 else None,
        "mu_f_mean": s["mu_f"]["mean"],
        "mu_f_std": s["mu_f"]["std"],
        "mu_peak": mean([e["mu_peak"] for e in later]),
        "energy_max_error": s["energy"]["max_error"],
        "stick_slip": len(later) > 0,
    }


def cases(sweep_dir, partial=False):
    """The rows of a machine-stiffness sweep's finished cases. LsmIOError if the directory is not
    one, or (unless `partial`) if a case has no summary of its own scenario."""
    index, finished, left_out = lsmio.load_sweep(sweep_dir)
    if not all(STIFFNESS_KEY in c["values"] for c in index["cases"]):
        raise lsmio.LsmIOError(f"{sweep_dir}/sweep_index.json: not a machine-stiffness sweep "
                               f"({STIFFNESS_KEY} is not swept in every case)")
    if left_out and not partial:
        raise lsmio.LsmIOError(lsmio.unfinished_sweep(left_out, len(index["cases"])))
    for m in left_out:
        print(f"stiffness_sweep.py: warning: left out {m}", file=sys.stderr)
    return [case_row(s, series_mu(os.path.join(sweep_dir, c["dir"]))) for c, s in finished]


def fmt(v, spec):
    return "-" if v is None else (v if isinstance(v, str) else format(v, spec))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", help="the sweep's output directory (sweep_index.json)")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    ap.add_argument("--partial", action="store_true",
                    help="the finished cases alone when others are missing")
    args = ap.parse_args(argv)
    try:
        rows = cases(args.sweep, args.partial)
    except (lsmio.LsmIOError, KeyError, TypeError) as e:
        # (KeyError, TypeError: a summary without the figures a stiffness sweep's summary has)
        print(f"stiffness_sweep.py: error: {e}", file=sys.stderr)
        return 2
    if not rows:
        print("stiffness_sweep.py: error: no finished case", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print("%9s %8s %6s %8s %7s %9s %9s %9s %8s %7s %7s %8s" % (
        "K MPa/r0", "k_eff", "events", "first t", "slip", "drop MPa", "static", "k_eff*sl",
        "recur", "mu mean", "mu std", "E error"))
    for r in rows:
        print("%9s %8s %6d %8s %7s %9s %9s %9s %8s %7s %7s %8s" % (
            fmt(r["K_mpa_per_r0"], ".0f"), fmt(r["k_eff_mpa_per_r0"], ".1f"), r["events"],
            fmt(r["first_event_t"], ".0f"), fmt(r["slip"], ".3f"), fmt(r["stress_drop_mpa"], ".1f"),
            fmt(r["static_drop_mpa"], ".1f"), fmt(r["predicted_drop_mpa"], ".1f"),
            fmt(r["recurrence"], ".0f"),
            fmt(r["mu_f_mean"], ".3f"), fmt(r["mu_f_std"], ".3f"),
            fmt(r["energy_max_error"], ".2g")))
    if rows:
        print("k_block (the two blocks in series) = %.1f MPa/r0" % rows[0]["k_block_mpa_per_r0"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
