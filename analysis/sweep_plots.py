#!/usr/bin/python3
"""Plots of a sweep's summaries against its swept parameter(s).

    /usr/bin/python3 analysis/sweep_plots.py SWEEP_DIR [--fields mu_f.mean,heat.mu_h] [--out DIR]

Reads SWEEP_DIR/sweep_index.json and each case's summary.json; for every numeric swept key
plots the chosen summary fields against it (one PNG per key, default SWEEP_DIR/plots/) and
writes sweep_table.csv. Defaults: mean mu_f and mu_h (Fig. 11/12 style); for K_s sweeps
pass --fields heat.eps_h,run.wall_seconds (Figs. 22-23 style)."""
import argparse
import csv
import json
import os
import sys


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
    a = ap.parse_args()
    try:
        idx = json.load(open(os.path.join(a.sweep_dir, "sweep_index.json")))
    except (OSError, ValueError) as e:
        print(f"sweep_plots.py: error: {e}", file=sys.stderr)
        return 2
    fields = a.fields.split(",")
    out = a.out or os.path.join(a.sweep_dir, "plots")
    os.makedirs(out, exist_ok=True)
    rows = []
    for c in idx["cases"]:
        p = os.path.join(a.sweep_dir, c["dir"], "summary.json")
        if not os.path.exists(p):
            continue
        s = json.load(open(p))
        # The values a result was computed with are the ones its own summary echoes: the index
        # holds the values of the current sweep, which a case left unfinished may not have run.
        values = s.get("sweep_case", {}).get("values", c["values"])
        if values != c["values"]:
            print(f"sweep_plots.py: {c['name']}: its summary is of other values "
                  f"({values}, index {c['values']}); left out", file=sys.stderr)
            continue
        rows.append({**{k: v for k, v in values.items()}, **{f: get(s, f) for f in fields}, "case": c["name"]})
    if not rows:
        print("sweep_plots.py: error: no finished case", file=sys.stderr)
        return 2
    keys = list(idx["cases"][0]["values"].keys())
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
        ax.set_title(f"{idx['scenario']}: {len(rows)} cases")
        fig.tight_layout()
        path = os.path.join(out, f"{k}.png")
        fig.savefig(path, dpi=300)
        fig.savefig(os.path.join(out, f"{k}.svg"), metadata={"Date": None})
        print("wrote", path)
    print("wrote", os.path.join(out, "sweep_table.csv"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
