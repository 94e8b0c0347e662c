#!/usr/bin/python3
"""Plots of a sweep's summaries against its swept parameter(s).

    /usr/bin/python3 analysis/sweep_plots.py SWEEP_DIR [--fields mu_f.mean,heat.mu_h] [--out DIR]

Reads SWEEP_DIR/sweep_index.json and each case's summary.json; for every numeric swept key
plots the chosen summary fields against it (one PNG per key, default SWEEP_DIR/plots/) and
writes sweep_table.csv. Defaults: mean mu_f and mu_h (Fig. 11/12 style); for K_s sweeps
pass --fields heat.eps_h,run.wall_seconds (Figs. 22-23 style).

Every case of the index must have finished with a summary of its own scenario (the index's
sha256, the summary's scenario.sha256): a case missing, unfinished or run for another scenario
is an error (exit 2), unless --partial, which plots the others and says how many are left out."""
import argparse
import csv
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import lsmio  # noqa: E402


# Readable names of the usual swept keys and plotted fields (others are shown as they are).
LABELS = {
    "material.mu": "intrinsic friction μ",
    "material.viscosity": "viscosity ν",
    "loading.sigma_n_mpa": "normal stress σ_n (MPa)",
    "loading.plate_speed_vp": "plate speed (Vp)",
    "mu_f.mean": "mean μ_f (Eq. 95)",
    "heat.mu_h": "μ_h from heat (Eq. 97)",
    "events.count": "slip events",
    "events.stress_drop_mean": "mean friction drop Δμ_f",
    "energy.max_error": "max energy error",
}


def get(d, path):
    for k in path.split("."):
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sweep_dir")
    ap.add_argument("--fields", default="mu_f.mean,heat.mu_h")
    ap.add_argument("--out")
    ap.add_argument("--partial", action="store_true",
                    help="plot the finished cases of this scenario when others are missing")
    a = ap.parse_args()

    def fail(msg):
        print(f"sweep_plots.py: error: {msg}", file=sys.stderr)
        return 2

    try:
        idx, finished, left_out = lsmio.load_sweep(a.sweep_dir)
    except lsmio.LsmIOError as e:
        return fail(e)
    cases = idx["cases"]
    if left_out and not a.partial:
        return fail(lsmio.unfinished_sweep(left_out, len(cases)))
    for why in left_out:
        print(f"sweep_plots.py: warning: left out {why}", file=sys.stderr)
    fields = a.fields.split(",")
    rows = [{**c["values"], **{f: get(s, f) for f in fields}, "case": c["name"]}
            for c, s in finished]
    if not rows:
        return fail("no finished case")
    out = a.out or os.path.join(a.sweep_dir, "plots")
    os.makedirs(out, exist_ok=True)
    keys = list(cases[0]["values"].keys())
    with open(os.path.join(out, "sweep_table.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["case"] + keys + fields)
        w.writeheader()
        w.writerows(rows)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    for k in keys:
        xs = [r[k] for r in rows]
        if not all(isinstance(x, (int, float)) for x in xs):
            continue
        fig, ax = plt.subplots(figsize=(5, 4))
        for f in fields:
            pts = sorted((x, r[f]) for x, r in zip(xs, rows) if isinstance(r[f], (int, float)))
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=LABELS.get(f, f))
        if k == "material.mu":
            ax.plot([min(xs), max(xs)], [min(xs), max(xs)], "k--", lw=0.8,
                    label="μ (intrinsic, Eq. 10)")
        ax.set_xlabel(LABELS.get(k, k))
        ax.set_ylabel(LABELS.get(fields[0], fields[0]) if len(fields) == 1 else "value")
        ax.legend()
        ax.set_title(f"{idx.get('scenario', '?')}: {len(rows)} cases"
                     + (f" ({len(left_out)} of {len(cases)} left out)" if left_out else ""))
        fig.tight_layout()
        path = os.path.join(out, f"{k}.png")
        fig.savefig(path, dpi=300)
        fig.savefig(os.path.join(out, f"{k}.svg"), metadata={"Date": None})
        print("wrote", path)
    print("wrote", os.path.join(out, "sweep_table.csv"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
