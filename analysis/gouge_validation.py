#!/usr/bin/python3
"""The paper's gouge experiments (docs/MODEL.md, E4-E6) from lsm-runner output directories.

    lsm-runner scenarios/gouge.yaml --out runs/val/E4_gouge                 # E4 (Figs. 13-14)
    lsm-runner scenarios/gouge_mu_sweep.yaml -j 2 --out runs/val/E5_sweep   # E5 (Fig. 15)
    lsm-runner scenarios/free_particle_gouge.yaml --out runs/val/E6_free    # E6 (Fig. 16)
    /usr/bin/python3 analysis/gouge_validation.py --e4 runs/val/E4_gouge \\
        --e5 runs/val/E5_sweep --e6 runs/val/E6_free --img docs/img --table runs/val/gouge.json

Writes, for whichever of the three is given:
  gouge_mu_f.png        E4: mu_f(t) with the detected slip events (Fig. 14)
  gouge_events.png      E4: event-size distribution (number of events with drop >= x)
  gouge_snapshot.png    E4: the gouge at the start and at the end, grains coloured
  gouge_heat_vs_mu.png  E5: heat generated against theory, E_h / E_th, for each mu (Fig. 15)
  free_gouge.png        E6: the lattice at the end, particles that lost every bond marked
and a JSON table of the figures quoted in docs/VALIDATION.md (also printed).
numpy, h5py and matplotlib from Debian (python3-numpy, python3-h5py, python3-matplotlib).
"""
import argparse
import glob
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import lsmio  # noqa: E402


def initial_bond_counts(snap, length_x):
    """Bonds each particle had when built: lattice neighbours (distance r0 at t = 0) in the
    same region (the blocks are not bonded to each other across the fault)."""
    pos = snap["positions"][:, :2]
    region = snap["region"] if "region" in snap else np.zeros(len(pos), dtype=np.uint8)
    counts = np.zeros(len(pos), dtype=int)
    rows = np.round(pos[:, 1] / (np.sqrt(3) / 2)).astype(int)
    by_row = {}
    for i, r in enumerate(rows):
        by_row.setdefault(r, []).append(i)
    for i, (x, r) in enumerate(zip(pos[:, 0], rows)):
        for rr in (r - 1, r, r + 1):
            for j in by_row.get(rr, []):
                if j == i:
                    continue
                dx = pos[j, 0] - x
                dx -= length_x * np.round(dx / length_x)
                dz = pos[j, 1] - pos[i, 1]
                if abs(np.hypot(dx, dz) - 1.0) < 1e-6 and region[i] == region[j]:
                    counts[i] += 1
    return counts


def run_figures(s):
    """The figures every gouge table quotes, from one summary."""
    h = s["heat"]
    return {
        "wall_seconds": s["process"]["wall_seconds"],
        "friction_share": s["process"].get("friction_share"),
        "events": s["events"]["count"],
        "mu_f_mean": s["mu_f"]["mean"],
        "mu_h": h["mu_h"],
        "mu_h_cycles": h["mu_h_cycles"],
        "E_h_over_E_th": h["E_h"] / h["E_th"] if h["E_th"] else None,
        "energy_max_error": s["energy"]["max_error"],
        "eps_h": h["eps_h"],
        "unconverged_solves": s["friction"]["unconverged_solves"],
    }


def heat_windows(ts, width):
    """E_h / E_th over successive windows of `width` model time (the paper: heat below theory
    "in some instances"): list of (t0, t1, ratio)."""
    t, eh, eth = ts["t"], ts["E_h"], ts["E_th"]
    out = []
    t0 = t[0]
    while t0 + width <= t[-1] + 1e-9:
        i0, i1 = np.searchsorted(t, t0), np.searchsorted(t, t0 + width)
        i1 = min(i1, len(t) - 1)
        d = eth[i1] - eth[i0]
        if d > 0:
            out.append((float(t[i0]), float(t[i1]), float((eh[i1] - eh[i0]) / d)))
        t0 += width
    return out


def fig_heat(ts, title, path):
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(ts["t"], ts["E_th"], "k--", lw=1, label="theory E_th = mu N 2V t")
    ax.plot(ts["t"], ts["E_h"], lw=1, label="heat E_h (Eq. 76)")
    ax.set_xlabel("model time")
    ax.set_ylabel("energy (model units)")
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def e4(outdir, img, table):
    import matplotlib.pyplot as plt
    s = lsmio.load_summary(outdir)
    ts = lsmio.load_timeseries(outdir)
    ev = s["events"]
    drops = np.array([e["stress_drop"] for e in ev["list"]])
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(ts["t"], ts["mu_f"], lw=0.7, color="tab:blue", label="observed mu_f (Eq. 95)")
    for e in ev["list"]:
        ax.axvspan(e["t_start"], e["t_end"], color="tab:red", alpha=0.25, lw=0)
    ax.axhline(s["model"]["mu"], color="k", ls="--", lw=0.8, label="intrinsic mu")
    ax.set_xlabel("model time")
    ax.set_ylabel("mu_f")
    ax.set_title(f"E4 gouge 128 x 128, mu {s['model']['mu']}, 150 MPa: "
                 f"{ev['count']} slip events (red)")
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(os.path.join(img, "gouge_mu_f.png"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 4))
    if len(drops):
        x = np.sort(drops)[::-1]
        ax.loglog(x, np.arange(1, len(x) + 1), "o-", ms=3)
    ax.set_xlabel("stress drop (drop of mu_f)")
    ax.set_ylabel("number of events with drop >= x")
    ax.set_title("E4 event sizes")
    fig.tight_layout()
    fig.savefig(os.path.join(img, "gouge_events.png"))
    plt.close(fig)

    snaps = lsmio.snapshot_files(outdir)
    if snaps:
        first, last = lsmio.read_snapshot(snaps[0]), lsmio.read_snapshot(snaps[-1])
        fig, axes = plt.subplots(1, 2, figsize=(12, 6.2), sharey=True)
        rng = np.random.default_rng(0)
        colours = rng.random((int(first["grain"].max()) + 2, 3)) * 0.8 + 0.2
        for ax, sn in zip(axes, (first, last)):
            g = sn["grain"]
            c = np.where((g >= 0)[:, None], colours[np.maximum(g, 0)], 0.75)
            ax.scatter(sn["positions"][:, 0], sn["positions"][:, 1], s=2.2, c=c, lw=0)
            ax.set_aspect("equal")
            ax.set_title(f"t = {sn['time']:.0f}")
            ax.set_xlabel("x / r0")
        axes[0].set_ylabel("z / r0")
        fig.suptitle("E4: blocks grey, grains in colours (Fig. 13)")
        fig.tight_layout()
        fig.savefig(os.path.join(img, "gouge_snapshot.png"), dpi=75)
        plt.close(fig)

    g = s["model"]["gouge"]
    fig_heat(ts, "E4: heat against theory", os.path.join(img, "gouge_heat.png"))
    win = heat_windows(ts, 5000.0)
    table["E4"] = {
        "heat_ratio_5000_windows": [round(w[2], 3) for w in win],
        "dir": outdir,
        "duration": s["run"]["model_time"],
        "steps": s["run"]["steps"],
        "particle_steps_per_second": s["run"]["particle_steps_per_second"],
        "grains": g["grains"],
        "grains_by_shape": {k: v["grains"] for k, v in g["shapes"].items()},
        "stress_drop_min": float(drops.min()) if len(drops) else None,
        "stress_drop_max": float(drops.max()) if len(drops) else None,
        "stress_drop_median": float(np.median(drops)) if len(drops) else None,
        "size_distribution": ev.get("size_distribution"),
        **run_figures(s),
        "friction": {k: s["friction"][k] for k in (
            "solves", "pairs_per_solve_mean", "contacts_per_particle_mean", "largest_system",
            "newton_iterations_mean", "newton_iterations_max", "state_iterations",
            "unconverged_solves", "primal_active_set_rescues", "projected_gauss_seidel_rescues",
            "max_kkt_residual", "max_slip_residual")},
    }


def e5(sweepdir, img, table):
    import matplotlib.pyplot as plt
    rows = []
    for case in sorted(glob.glob(os.path.join(sweepdir, "case_*"))):
        try:
            s = lsmio.load_summary(case)
        except lsmio.LsmIOError:
            continue
        rows.append({
            "mu": s["model"]["mu"],
            "E_h": s["heat"]["E_h"],
            "E_th": s["heat"]["E_th"],
            "pairs_per_solve_mean": s["friction"]["pairs_per_solve_mean"],
            **run_figures(s),
        })
    rows.sort(key=lambda r: r["mu"])
    table["E5"] = rows
    if not rows:
        return
    fig, ax = plt.subplots(figsize=(6, 4))
    mu = [r["mu"] for r in rows]
    ax.semilogx(mu, [r["E_h_over_E_th"] for r in rows], "o-", label="E_h / E_th (whole run)")
    ax.semilogx(mu, [r["mu_h"] / r["mu"] for r in rows], "s--", label="mu_h / mu (Eq. 97)")
    ax.axhline(1.0, color="k", lw=0.8, ls=":", label="theory")
    ax.axhline(0.1, color="tab:red", lw=0.8, ls=":", label="paper at mu 1.7: ~1/10")
    ax.set_xlabel("intrinsic mu")
    ax.set_ylabel("heat / theoretical heat")
    ax.set_title("E5: heat-flow paradox (Fig. 15)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(img, "gouge_heat_vs_mu.png"))
    plt.close(fig)


def e6(outdir, img, table):
    import matplotlib.pyplot as plt
    s = lsmio.load_summary(outdir)
    snaps = lsmio.snapshot_files(outdir)
    free_fraction = damaged_fraction = None
    if snaps:
        first, last = lsmio.read_snapshot(snaps[0]), lsmio.read_snapshot(snaps[-1])
        length_x = float(s["model"]["nx"])
        initial = initial_bond_counts(first, length_x)
        intact = initial - last["broken_bonds"].astype(int)
        free = (intact <= 0) & (last["kind"] == 0)
        damaged = (last["broken_bonds"] > 0) & ~free
        free_fraction = float(free.mean())
        damaged_fraction = float(damaged.mean())
        fig, ax = plt.subplots(figsize=(7, 7))
        pos = last["positions"]
        whole = ~free & ~damaged
        ax.scatter(pos[whole, 0], pos[whole, 1], s=2, c="0.75", lw=0, label="all bonds intact")
        ax.scatter(pos[damaged, 0], pos[damaged, 1], s=3, c="tab:orange", lw=0,
                   label=f"lost some bonds ({damaged.sum()})")
        ax.scatter(pos[free, 0], pos[free, 1], s=3, c="tab:red", lw=0,
                   label=f"lost every bond: free ({free.sum()})")
        ax.set_aspect("equal")
        ax.set_title(f"E6 free-particle gouge at t = {last['time']:.0f} (Fig. 16)")
        ax.legend(loc="upper right", markerscale=4)
        fig.tight_layout()
        fig.savefig(os.path.join(img, "free_gouge.png"), dpi=110)
        plt.close(fig)
    ts = lsmio.load_timeseries(outdir)
    fig_heat(ts, "E6: heat against theory (free-particle gouge)",
             os.path.join(img, "free_gouge_heat.png"))
    win = heat_windows(ts, 10000.0)
    table["E6"] = {
        "heat_ratio_10000_windows": [round(w[2], 3) for w in win],
        "dir": outdir,
        "duration": s["run"]["model_time"],
        "bonds_broken": s["bonds"]["broken"],
        "free_particle_fraction": free_fraction,
        "damaged_particle_fraction": damaged_fraction,
        **run_figures(s),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--e4", help="output directory of scenarios/gouge.yaml")
    ap.add_argument("--e5", help="output directory of scenarios/gouge_mu_sweep.yaml")
    ap.add_argument("--e6", help="output directory of scenarios/free_particle_gouge.yaml")
    ap.add_argument("--img", default="docs/img", help="where the PNGs go")
    ap.add_argument("--table", help="write the figures as JSON here")
    a = ap.parse_args(argv)
    if not (a.e4 or a.e5 or a.e6):
        ap.error("give at least one of --e4, --e5, --e6")
    import matplotlib
    matplotlib.use("Agg")
    os.makedirs(a.img, exist_ok=True)
    table = {}
    try:
        if a.e4:
            e4(a.e4, a.img, table)
        if a.e5:
            e5(a.e5, a.img, table)
        if a.e6:
            e6(a.e6, a.img, table)
    except lsmio.LsmIOError as e:
        print(f"gouge_validation: {e}", file=sys.stderr)
        return 2
    text = json.dumps(table, indent=2)
    print(text)
    if a.table:
        with open(a.table, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
