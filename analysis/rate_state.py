#!/usr/bin/python3
"""Rate-and-state figures of a loading-schedule run (loading.schedule; docs/VALIDATION.md §8).

    /usr/bin/python3 analysis/rate_state.py RUN_DIR            # tables from summary.json
    /usr/bin/python3 analysis/rate_state.py RUN_DIR --fit 1 --law aging --plot step.png

From the summary's schedule.segments:
  - velocity steps (consecutive sliding segments of different |V|): the steady-state step
    a - b = (mu_ss2 - mu_ss1) / ln(V2/V1), and the same after removing the artificial viscosity's
    drag on the dragged blocks, (rows per block - 1) nu |V| / F_n per plate particle (Eq. 9 acts
    on the absolute velocity; MODEL.md, "Lattice and plates");
  - holds (a segment of V = 0 between two sliding ones): delta mu = the peak mu_f of the slide
    after the hold minus the peak before it (from the event catalogue's slips on both sides
    where there are, else from the samples), and the healing rate beta = d(delta
    mu)/d(log10 hold) by least squares (two holds or more).
With --fit K: the mu_f series of velocity step K (the K-th boundary between sliding segments,
0-based) from timeseries.csv, fitted with scipy's curve_fit by the rate-and-state law of a rigid
machine (V jumps to V2 and stays; a machine spring, loading.machine_stiffness_mpa_per_r0, is not
in the fit), in terms of the plates' relative displacement delta = 2 |V2| (t - t_step) (r0):
  aging law (Dieterich): mu = mu_ss2 + b ln(1 + (r - 1) exp(-delta / D_c)),
  slip law (Ruina):      mu = mu_ss2 + b ln(r) exp(-delta / D_c),
with r = V2/V1, mu_ss2 = mu_ss1 + (a - b) ln r and mu_ss1 the steady mu_f of the segment before
(the series from the step on fixes only mu_ss1 + a ln r); a, b, D_c with their standard errors
(the covariance's diagonal, scaled by the residuals).
"""
import argparse
import csv
import json
import math
import os
import sys

import numpy as np


def load_summary(path):
    p = os.path.join(path, "summary.json") if os.path.isdir(path) else path
    with open(p) as f:
        return json.load(f)


def sliding(g):
    return g["plate_speed_vp"] != 0 and g["mu_f_steady"] is not None


VP_MODEL = math.sqrt(9 / 8)  # the model P-wave speed, r0 per time unit (k = M = r0 = 1)


def drag_per_speed(model):
    """mu_f of the viscous drag per unit |V| (fraction of Vp): (block rows - 1) nu Vp / F_n."""
    gouge = model.get("gouge", {}).get("rows", 0)
    free_rows = (model["rows"] - gouge) / 2 - 1
    return free_rows * model["viscosity"] * VP_MODEL / model["normal_force"]


def velocity_steps(s):
    segs = s["schedule"]["segments"]
    k_drag = drag_per_speed(s["model"])
    out = []
    for g1, g2 in zip(segs, segs[1:]):
        if not (sliding(g1) and sliding(g2)):
            continue
        v1, v2 = abs(g1["plate_speed_vp"]), abs(g2["plate_speed_vp"])
        if v1 == v2:
            continue
        ln = math.log(v2 / v1)
        dmu = g2["mu_f_steady"] - g1["mu_f_steady"]
        drag = k_drag * (v2 - v1)
        out.append({"t_step": g2["t_start"], "v1": v1, "v2": v2, "mu_ss1": g1["mu_f_steady"],
                    "mu_ss2": g2["mu_f_steady"], "a_minus_b": dmu / ln, "drag": drag,
                    "a_minus_b_without_drag": (dmu - drag) / ln})
    return out


def holds(s):
    segs = s["schedule"]["segments"]
    out = []
    for before, hold, after in zip(segs, segs[1:], segs[2:]):
        if hold["plate_speed_vp"] != 0 or not (sliding(before) and sliding(after)):
            continue
        duration = hold["t_end"] - hold["t_start"]
        # From the step-level event catalogue where it has a slip on both sides: the peak of
        # the last slip before the hold and of the first after it. Otherwise from the samples
        # (one sample interval of resolution): the peak over the last half of the slide before
        # (its steady cycles, not its first loading) and the peak of the slide after.
        ev = s.get("events", {}).get("list", [])
        prior = [e for e in ev if before["t_start"] <= e["t_start"] < hold["t_start"]]
        later = [e for e in ev if after["t_start"] <= e["t_start"] < after["t_end"]]
        if prior and later:
            p0, p1, src = prior[-1]["mu_peak"], later[0]["mu_peak"], "events"
        else:
            p0, p1, src = before["mu_f_peak_late"], after["mu_f_peak"], "samples"
        out.append({"hold": duration, "peak_before": p0, "peak_after": p1,
                    "delta_mu": p1 - p0, "from": src})
    return out


def healing_rate(hs):
    """beta = d(delta mu)/d(log10 hold) by least squares, and its standard error."""
    if len(hs) < 2:
        return None, None
    x = np.log10([h["hold"] for h in hs])
    y = np.array([h["delta_mu"] for h in hs])
    A = np.vstack([x, np.ones_like(x)]).T
    coef, res, _, _ = np.linalg.lstsq(A, y, rcond=None)
    dof = len(x) - 2
    if dof <= 0:
        return float(coef[0]), None
    s2 = float(np.sum((A @ coef - y) ** 2)) / dof
    cov = s2 * np.linalg.inv(A.T @ A)
    return float(coef[0]), math.sqrt(cov[0, 0])


def law(delta, mu_ss1, a, b, dc, r, which):
    mu_ss2 = mu_ss1 + (a - b) * np.log(r)
    if which == "aging":
        return mu_ss2 + b * np.log1p((r - 1.0) * np.exp(-delta / dc))
    return mu_ss2 + b * np.log(r) * np.exp(-delta / dc)


def fit_step(delta, mu, r, which, mu_ss1):
    """Fits a, b, D_c of a rigid-machine velocity step of ratio r from mu_ss1, the steady mu_f
    before it (a series that starts at the step fixes only mu_ss1 + a ln r, not both); returns
    the values and their standard errors."""
    from scipy.optimize import curve_fit
    delta = np.asarray(delta, float)
    mu = np.asarray(mu, float)
    ln_r = math.log(r)
    direct = (float(mu[0]) - mu_ss1) / ln_r  # a, from the jump at the step
    tail = float(np.mean(mu[len(mu) // 2:]))
    guess = [direct, direct - (tail - mu_ss1) / ln_r, max(float(delta[-1]) / 10, 1e-9)]
    f = lambda d, a, b, dc: law(d, mu_ss1, a, b, dc, r, which)  # noqa: E731
    p, cov = curve_fit(f, delta, mu, p0=guess, maxfev=20000)
    err = np.sqrt(np.diag(cov))
    names = ["a", "b", "D_c"]
    return {n: float(v) for n, v in zip(names, p)}, {n: float(e) for n, e in zip(names, err)}


def step_series(run_dir, s, k):
    steps = velocity_steps(s)
    st = steps[k]
    with open(os.path.join(run_dir, "timeseries.csv")) as f:
        rows = [{c: float(v) for c, v in row.items()} for row in csv.DictReader(f)]
    segs = s["schedule"]["segments"]
    end = next(g["t_end"] for g in segs if g["t_start"] == st["t_step"])
    v2 = st["v2"] * VP_MODEL
    pts = [(2 * v2 * (r["t"] - st["t_step"]), r["mu_f"]) for r in rows
           if st["t_step"] <= r["t"] < end]
    return st, np.array([p[0] for p in pts]), np.array([p[1] for p in pts])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", help="a run directory (summary.json, timeseries.csv) or a summary")
    ap.add_argument("--fit", type=int, help="fit velocity step K (0-based) of the series")
    ap.add_argument("--law", choices=["aging", "slip"], default="aging")
    ap.add_argument("--plot", help="PNG of the fitted step (with --fit)")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    a = ap.parse_args(argv)
    s = load_summary(a.run)
    if "schedule" not in s:
        print("rate_state.py: the run has no loading.schedule (summary.schedule)", file=sys.stderr)
        return 2
    vs, hs = velocity_steps(s), holds(s)
    beta, beta_err = healing_rate(hs)
    result = {"velocity_steps": vs, "holds": hs, "beta": beta, "beta_err": beta_err}
    if a.fit is not None:
        st, delta, mu = step_series(a.run, s, a.fit)
        val, err = fit_step(delta, mu, st["v2"] / st["v1"], a.law, st["mu_ss1"])
        result["fit"] = {"step": a.fit, "law": a.law, "values": val, "errors": err}
        if a.plot:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
            fig, ax = plt.subplots(figsize=(6, 4))
            ax.plot(delta, mu, ".", ms=2, label="lsm")
            ax.plot(delta, law(delta, st["mu_ss1"], val["a"], val["b"], val["D_c"],
                               st["v2"] / st["v1"], a.law), label=f"{a.law} law fit")
            ax.set_xlabel("relative plate displacement since the step (r0)")
            ax.set_ylabel("mu_f (Eq. 95)")
            ax.legend()
            fig.tight_layout()
            fig.savefig(a.plot, dpi=120)
    if a.json:
        print(json.dumps(result, indent=2))
        return 0
    print("velocity steps (steady state, mean over each segment's last half):")
    for v in vs:
        print(f"  t {v['t_step']:.0f}: V/Vp {v['v1']:g} -> {v['v2']:g}: mu_ss {v['mu_ss1']:.4f} -> "
              f"{v['mu_ss2']:.4f}, a-b {v['a_minus_b']:+.4f}; viscous drag {v['drag']:+.4f}, "
              f"a-b without it {v['a_minus_b_without_drag']:+.4f}")
    print("holds (peak mu_f of the slide after minus the slide before):")
    for h in hs:
        print(f"  hold {h['hold']:g}: peak {h['peak_before']:.5f} -> {h['peak_after']:.5f}, "
              f"delta mu {h['delta_mu']:+.2e} (from the {h['from']})")
    if beta is not None:
        print(f"  healing rate beta = {beta:+.2e} per decade" +
              (f" +- {beta_err:.1e}" if beta_err is not None else ""))
    if "fit" in result:
        f = result["fit"]
        print(f"fit of step {f['step']} ({f['law']} law, rigid machine): " + ", ".join(
            f"{n} {f['values'][n]:.4g} +- {f['errors'][n]:.2g}" for n in f["values"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
