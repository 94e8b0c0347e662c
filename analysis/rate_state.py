#!/usr/bin/python3
"""Rate-and-state figures of a loading-schedule run (loading.schedule; docs/VALIDATION.md §8).

    /usr/bin/python3 analysis/rate_state.py RUN_DIR            # tables from summary.json
    /usr/bin/python3 analysis/rate_state.py RUN_DIR --fit 1 --law aging --plot step.png
    /usr/bin/python3 analysis/rate_state.py RUN_DIR --cycle 2   # a periodic mu_f: whole cycles
    /usr/bin/python3 analysis/rate_state.py RUN_DIR --fit 0 --with-blocks --stiffness 300

From the summary's schedule.segments:
  - velocity steps (consecutive sliding segments of different |V|): the steady-state step
    a - b = (mu_ss2 - mu_ss1) / ln(V2/V1), and the same after removing the artificial viscosity's
    drag on the dragged blocks, (rows per block - 1) nu |V| / F_n per plate particle (Eq. 9 acts
    on the absolute velocity; MODEL.md, "Lattice and plates");
  - holds (a segment of V = 0 between two sliding ones): delta mu = the peak mu_f of the slide
    after the hold minus the peak before it (from the event catalogue's slips on both sides
    where there are, else from the samples), and the healing rate beta = d(delta
    mu)/d(log10 hold) by least squares (two holds or more).

The drag of a gouge layer's rows depends on how the layer shears: the figures take it sheared
uniformly (mean |v| of a row V/2) and give the bound of a layer slipping on one plane beside.
With --cycle C (r0 of relative plate travel; a run whose mu_f is periodic has that limit
cycle as its steady state): the steady mu_f of each sliding segment is the mean over its last
whole cycles (the first cycle left out as the transient), a - b with the standard error from the cycles' scatter;
the same cycles give the contacts' heat and the viscous loss per unit travel and normal force
(mu_h, mu_v) and a - b of the heat, which no viscous drag enters.
With --fit K: the mu_f series of velocity step K (the K-th boundary between sliding segments,
0-based) from timeseries.csv, fitted with scipy's curve_fit, in terms of the load point's
relative displacement delta = 2 |V2| (t - t_step) (r0). A rigid machine (no machine section
in the summary, or --stiffness rigid): V jumps to V2 and stays, the closed forms
  aging law (Dieterich): mu = mu_ss2 + b ln(1 + (r - 1) exp(-delta / D_c)),
  slip law (Ruina):      mu = mu_ss2 + b ln(r) exp(-delta / D_c),
with r = V2/V1, mu_ss2 = mu_ss1 + (a - b) ln r and mu_ss1 the steady mu_f of the segment before
(the series from the step on fixes only mu_ss1 + a ln r). A machine of stiffness K
(loading.machine_stiffness_mpa_per_r0, from the summary's machine section, or --stiffness):
the spring-slider d mu/dt = k (V_lp - V), k = K / sigma_n per r0 of relative displacement
(K in MPa/r0, sigma_n in MPa: Eq. 92 converts both alike), V the fault's slip rate and V_lp
the load point's (ramped as the schedule ramps it), integrated with the law's state equation
(law_spring); --with-blocks puts the blocks' shear stiffness in series with K (k_eff of
docs/MODEL.md, "Machine stiffness"; finite even behind a rigid machine). a, b, D_c with their
standard errors (the covariance's diagonal, scaled by the residuals).
"""
import argparse
import csv
import json
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import lsmio  # noqa: E402


def load_summary(path):
    return lsmio.load_summary_file(path)


def sliding(g):
    return g["plate_speed_vp"] != 0 and g["mu_f_steady"] is not None


VP_MODEL = math.sqrt(9 / 8)  # the model P-wave speed, r0 per time unit (k = M = r0 = 1)


def drag_per_speed(model, gouge_share=0.5):
    """mu_f of the viscous drag per unit |V| (fraction of Vp): (rows dragged per plate) nu Vp / F_n.
    Each block's free rows move with its plate; a gouge layer's rows move at speeds between
    -V and +V, and mu_f (Eq. 95, the two plates' mean) carries half of their summed |v| / V:
    gouge_share = mean |v| / V of a layer row, 1/2 for a layer sheared uniformly (a linear
    profile) and 1 for one that slips on a single plane (each row moves with a block)."""
    gouge = model.get("gouge", {}).get("rows", 0)
    free_rows = (model["rows"] - gouge) / 2 - 1 + gouge * gouge_share / 2
    return free_rows * model["viscosity"] * VP_MODEL / model["normal_force"]


def cycle_means(rows, segs, cycle, model=None):
    """Steady mu_f of each sliding segment of a stick-slip run: the mean over the last n whole
    cycles, a cycle being `cycle` r0 of relative plate travel (cycle / (2 |V| Vp) time units)
    and n = floor(duration / cycle time) - 1 (the first cycle is the transient), with the
    standard error of the mean from the scatter of the n cycles' means (None if n < 2).
    With the model (nx, normal_force) and E_h, E_v in the series, the same cycles also split
    the plates' work into the contacts' heat and the viscous loss, each per unit of relative
    plate travel and of normal force: mu_h = dE_h / (n_x F_n d(2Vt)) (Eq. 96's ratio) and
    mu_v = dE_v / (...), mu_f ~ mu_h + mu_v over whole cycles (the elastic energy returns).
    Returns {t_start: {"mu": (mean, stderr, n), "mu_h": (...), "mu_v": (...)}}; segments
    with no whole cycle after the first are left out."""
    out = {}
    t = np.array([r["t"] for r in rows])
    col = lambda c: np.array([r[c] for r in rows])  # noqa: E731
    mu = col("mu_f")
    parts = model is not None and rows and "E_h" in rows[0] and "E_v" in rows[0]
    if parts:
        e_h, e_v = col("E_h"), col("E_v")
    for g in segs:
        if not sliding(g):
            continue
        rel = 2 * abs(g["plate_speed_vp"]) * VP_MODEL  # relative plate speed, r0 per t.u.
        period = cycle / rel
        n = int(math.floor((g["t_end"] - g["t_start"]) / period)) - 1
        if n < 1:
            continue
        t0 = g["t_end"] - n * period
        means, hs, vs = [], [], []
        for i in range(n):
            m = (t >= t0 + i * period) & (t < t0 + (i + 1) * period)
            means.append(float(np.mean(mu[m])))
            if parts:  # increments from the cycle's first sample to the next cycle's first:
                # the cycles tile the window (a gap between them, at the same phase of every
                # cycle, would miss or weight the slips it held)
                j0, j1 = (min(int(np.searchsorted(t, t0 + q * period)), len(t) - 1)
                          for q in (i, i + 1))
                w = model["nx"] * model["normal_force"] * rel * (t[j1] - t[j0])
                hs.append(float(e_h[j1] - e_h[j0]) / w)
                vs.append(float(e_v[j1] - e_v[j0]) / w)

        def stat(x):
            se = float(np.std(x, ddof=1) / math.sqrt(n)) if n >= 2 else None
            return (float(np.mean(x)), se, n)
        out[g["t_start"]] = {"mu": stat(means)}
        if parts:
            out[g["t_start"]].update(mu_h=stat(hs), mu_v=stat(vs))
    return out


def velocity_steps(s, steady=None):
    """The steady-state steps of a schedule; `steady` ({t_start: (mean, stderr, n)}, from
    cycle_means) replaces the summary's mean over each segment's last half."""
    segs = s["schedule"]["segments"]
    model = s["model"]
    gouge = model.get("gouge", {}).get("rows", 0) > 0
    k_drag = drag_per_speed(model)
    k_loc = drag_per_speed(model, 1.0)
    out = []
    for g1, g2 in zip(segs, segs[1:]):
        if not (sliding(g1) and sliding(g2)):
            continue
        v1, v2 = abs(g1["plate_speed_vp"]), abs(g2["plate_speed_vp"])
        if v1 == v2:
            continue
        ln = math.log(v2 / v1)
        m1, m2, e1, e2 = g1["mu_f_steady"], g2["mu_f_steady"], None, None
        if steady is not None:
            if g1["t_start"] not in steady or g2["t_start"] not in steady:
                continue
            c1, c2 = steady[g1["t_start"]], steady[g2["t_start"]]
            (m1, e1, _), (m2, e2, _) = c1["mu"], c2["mu"]
        dmu = m2 - m1
        drag = k_drag * (v2 - v1)
        st = {"t_step": g2["t_start"], "v1": v1, "v2": v2, "mu_ss1": m1, "mu_ss2": m2,
              "a_minus_b": dmu / ln, "drag": drag, "a_minus_b_without_drag": (dmu - drag) / ln}
        if e1 is not None and e2 is not None:
            st["a_minus_b_err"] = math.hypot(e1, e2) / abs(ln)
        if steady is not None and "mu_h" in c1 and "mu_h" in c2:
            # The contacts' heat alone: the fault's dissipation without any viscous loss.
            (h1, he1, _), (h2, he2, _) = c1["mu_h"], c2["mu_h"]
            st["mu_h1"], st["mu_h2"] = h1, h2
            st["a_minus_b_heat"] = (h2 - h1) / ln
            if he1 is not None and he2 is not None:
                st["a_minus_b_heat_err"] = math.hypot(he1, he2) / abs(ln)
        if gouge:  # the layer slipping on one plane: its rows dragged with the blocks
            st["drag_localised"] = k_loc * (v2 - v1)
            st["a_minus_b_without_drag_localised"] = (dmu - k_loc * (v2 - v1)) / ln
        out.append(st)
    return out


def machine_stiffness(s, sigma_n_mpa, with_blocks=False, override=None):
    """The fit's k, mu per r0 of relative displacement: K / sigma_n (MPa/r0 over MPa, sigma_n the
    stepped segment's), and K (MPa/r0); K from
    `override` (MPa/r0, or "rigid"), else the summary's machine section, else rigid (inf);
    with_blocks: in series with the blocks' shear stiffness (docs/MODEL.md, "Machine
    stiffness"), which loads the fault even behind a rigid machine."""
    if override is not None:
        K = math.inf if override == "rigid" else float(override)
    else:
        K = s.get("machine", {}).get("stiffness_mpa_per_r0", math.inf)
        K = math.inf if K is None else float(K)
    if with_blocks:
        from stiffness_sweep import block_stiffness, per_mpa
        kb = block_stiffness(s["model"]) / per_mpa(s["model"])  # MPa/r0
        K = kb if not math.isfinite(K) else 1.0 / (1.0 / K + 1.0 / kb)
    return K / sigma_n_mpa, K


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


def law_spring(delta, mu_ss1, a, b, dc, r, which, k, ramp=0.0):
    """mu_f after a velocity step of ratio r through a spring of stiffness k (mu per r0 of
    relative displacement: K / sigma_n, K in MPa/r0 and sigma_n in MPa): the spring-slider
    d mu / dt = k (V_lp - V) with mu = mu_ss1 + a ln(V / V1) + b ln(V1 theta / D_c), theta by the
    aging law (d theta/dt = 1 - V theta / D_c) or the slip law (-(V theta / D_c) ln(V theta / D_c)).
    delta = V2 (t - t_step) is the load point's relative displacement at the new speed V2 (r0);
    V_lp goes from V1 to V2 linearly over the first `ramp` of delta (r0), at once if 0. Starts
    in the steady state at V1; k = inf is the rigid machine (law())."""
    if not math.isfinite(k):
        return law(delta, mu_ss1, a, b, dc, r, which)
    from scipy.integrate import solve_ivp
    delta = np.asarray(delta, float)
    inv_r = 1.0 / r

    def v_lp(s):  # the load point's speed over V2
        return 1.0 if s >= ramp else inv_r + (1.0 - inv_r) * s / ramp

    # x = ln(V / V1), y = ln(V1 theta / D_c); d/d delta = (1 / V2) d/dt.
    def rhs(s, z):
        x, y = z
        ex = math.exp(x)
        if which == "aging":
            dy = (math.exp(-y) - ex) * inv_r / dc
        else:
            dy = -ex * (x + y) * inv_r / dc
        dx = (k * (v_lp(s) - ex * inv_r) - b * dy) / a
        return [dx, dy]

    def jac(s, z):
        x, y = z
        ex = math.exp(x)
        if which == "aging":
            dyx, dyy = -ex * inv_r / dc, -math.exp(-y) * inv_r / dc
        else:
            dyx, dyy = -ex * (x + y + 1.0) * inv_r / dc, -ex * inv_r / dc
        return [[(-k * ex * inv_r - b * dyx) / a, -b * dyy / a], [dyx, dyy]]

    end = float(delta[-1]) if delta.size else 0.0
    sol = solve_ivp(rhs, (0.0, end), [0.0, 0.0], method="LSODA", t_eval=delta, jac=jac,
                    rtol=1e-9, atol=1e-12, first_step=None)
    if not sol.success or sol.y.shape[1] != delta.size:
        return np.full(delta.shape, 1e3)  # a failed integration: far from any data
    return mu_ss1 + a * sol.y[0] + b * sol.y[1]


def fit_step(delta, mu, r, which, mu_ss1, k=math.inf, ramp=0.0):
    """Fits a, b, D_c of a velocity step of ratio r from mu_ss1, the steady mu_f before it,
    through a machine of stiffness k (mu per r0; inf: rigid, the closed form law(), where a
    series that starts at the step fixes only mu_ss1 + a ln r, not both); returns the values
    and their standard errors (the covariance's diagonal, scaled by the residuals)."""
    from scipy.optimize import curve_fit
    delta = np.asarray(delta, float)
    mu = np.asarray(mu, float)
    ln_r = math.log(r)
    tail = float(np.mean(mu[len(mu) // 2:]))
    if math.isfinite(k):  # mu is continuous at the step: a from the peak (or trough) after it
        extreme = float(mu[int(np.argmax(np.abs(mu - mu_ss1)))])
        direct = max((extreme - mu_ss1) / ln_r, 1e-6)
    else:
        direct = (float(mu[0]) - mu_ss1) / ln_r  # a, from the jump at the step
    guess = [direct, direct - (tail - mu_ss1) / ln_r, max(float(delta[-1]) / 10, 1e-9)]
    f = lambda d, a, b, dc: law_spring(d, mu_ss1, a, b, dc, r, which, k, ramp)  # noqa: E731
    if math.isfinite(k):
        p, cov = curve_fit(f, delta, mu, p0=guess, bounds=([1e-9, -np.inf, 1e-9], np.inf),
                           max_nfev=2000)
    else:
        p, cov = curve_fit(f, delta, mu, p0=guess, maxfev=20000)
    err = np.sqrt(np.diag(cov))
    names = ["a", "b", "D_c"]
    return {n: float(v) for n, v in zip(names, p)}, {n: float(e) for n, e in zip(names, err)}


def read_series(run_dir):
    with open(os.path.join(run_dir, "timeseries.csv")) as f:
        return [{c: float(v) for c, v in row.items()} for row in csv.DictReader(f)]


def step_series(rows, s, k, steady=None):
    steps = velocity_steps(s, steady)
    st = steps[k]
    segs = s["schedule"]["segments"]
    g2 = next(g for g in segs if g["t_start"] == st["t_step"])
    v2 = st["v2"] * VP_MODEL
    pts = [(2 * v2 * (r["t"] - st["t_step"]), r["mu_f"]) for r in rows
           if st["t_step"] <= r["t"] < g2["t_end"]]
    return st, g2, np.array([p[0] for p in pts]), np.array([p[1] for p in pts])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", help="a run directory (summary.json, timeseries.csv) or a summary")
    ap.add_argument("--fit", type=int, help="fit velocity step K (0-based) of the series")
    ap.add_argument("--law", choices=["aging", "slip"], default="aging")
    ap.add_argument("--stiffness", help="the machine's K for the fit, MPa/r0 or 'rigid' "
                    "(default: the summary's machine section, rigid without one)")
    ap.add_argument("--with-blocks", action="store_true",
                    help="the fit's spring: K in series with the blocks' shear stiffness")
    ap.add_argument("--cycle", type=float, help="stick-slip cycle, r0 of relative plate travel: "
                    "steady mu_f as the mean over each segment's last whole cycles")
    ap.add_argument("--plot", help="PNG of the fitted step (with --fit)")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    a = ap.parse_args(argv)
    if a.stiffness is not None and a.stiffness != "rigid":
        try:
            ok = float(a.stiffness) > 0 and math.isfinite(float(a.stiffness))
        except ValueError:
            ok = False
        if not ok:
            print(f"rate_state.py: --stiffness {a.stiffness}: a stiffness > 0 in MPa/r0 or "
                  "'rigid'", file=sys.stderr)
            return 2
    if a.cycle is not None and not (a.cycle > 0 and math.isfinite(a.cycle)):
        print(f"rate_state.py: --cycle {a.cycle}: r0 of travel > 0", file=sys.stderr)
        return 2
    try:
        s = load_summary(a.run)
    except lsmio.LsmIOError as e:
        print(f"rate_state.py: error: {e}", file=sys.stderr)
        return 2
    if "schedule" not in s:
        print("rate_state.py: the run has no loading.schedule (summary.schedule)", file=sys.stderr)
        return 2
    rows = None
    if a.cycle is not None or a.fit is not None:
        if not os.path.isdir(a.run):
            print("rate_state.py: --cycle and --fit need the run directory (timeseries.csv)",
                  file=sys.stderr)
            return 2
        rows = read_series(a.run)
    steady = (cycle_means(rows, s["schedule"]["segments"], a.cycle, s["model"]) if a.cycle
              else None)
    vs, hs = velocity_steps(s, steady), holds(s)
    beta, beta_err = healing_rate(hs)
    result = {"velocity_steps": vs, "holds": hs, "beta": beta, "beta_err": beta_err}
    if steady is not None:
        result["cycle_means"] = [
            dict({"t_start": t}, **{q: {"mean": v[0], "stderr": v[1], "cycles": v[2]}
                                    for q, v in c.items()}) for t, c in sorted(steady.items())]
    if a.fit is not None:
        if not 0 <= a.fit < len(vs):
            print(f"rate_state.py: --fit {a.fit}: the run has {len(vs)} velocity step(s)",
                  file=sys.stderr)
            return 2
        st, g2, delta, mu = step_series(rows, s, a.fit, steady)
        r = st["v2"] / st["v1"]
        k, K = machine_stiffness(s, g2["sigma_n_mpa"], a.with_blocks, a.stiffness)
        # The load point's ramp in relative displacement at V2 (the spring fit follows it; the
        # rigid closed form takes the step as a jump).
        ramp = 2 * st["v2"] * VP_MODEL * s["schedule"].get("ramp", 0.0)
        val, err = fit_step(delta, mu, r, a.law, st["mu_ss1"], k, ramp)
        result["fit"] = {"step": a.fit, "law": a.law, "values": val, "errors": err,
                         "K_mpa_per_r0": K if math.isfinite(K) else "rigid",
                         "k_per_r0": k if math.isfinite(k) else "rigid", "ramp_r0": ramp}
        if a.plot:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
            fig, ax = plt.subplots(figsize=(6, 4))
            ax.plot(delta, mu, ".", ms=2, label="lsm")
            ax.plot(delta, law_spring(delta, st["mu_ss1"], val["a"], val["b"], val["D_c"], r,
                                      a.law, k, ramp), label=f"{a.law} law fit")
            ax.set_xlabel("relative load-point displacement since the step (r0)")
            ax.set_ylabel("mu_f (Eq. 95)")
            ax.legend()
            fig.tight_layout()
            fig.savefig(a.plot, dpi=120)
    if a.json:
        print(json.dumps(result, indent=2))
        return 0
    how = (f"mean over each segment's last whole cycles of {a.cycle:g} r0" if steady is not None
           else "mean over each segment's last half")
    print(f"velocity steps (steady state, {how}):")
    for v in vs:
        pm = f" +- {v['a_minus_b_err']:.4f}" if "a_minus_b_err" in v else ""
        print(f"  t {v['t_step']:.0f}: V/Vp {v['v1']:g} -> {v['v2']:g}: mu_ss {v['mu_ss1']:.4f} -> "
              f"{v['mu_ss2']:.4f}, a-b {v['a_minus_b']:+.4f}{pm}; viscous drag {v['drag']:+.4f}, "
              f"a-b without it {v['a_minus_b_without_drag']:+.4f}" +
              (f" (layer slipping on one plane: drag {v['drag_localised']:+.4f}, a-b "
               f"{v['a_minus_b_without_drag_localised']:+.4f})" if "drag_localised" in v else ""))
    if steady is not None:
        for v in vs:
            if "a_minus_b_heat" in v:
                pm = (f" +- {v['a_minus_b_heat_err']:.4f}" if "a_minus_b_heat_err" in v else "")
                print(f"  t {v['t_step']:.0f}: contacts' heat per travel mu_h {v['mu_h1']:.4f} -> "
                      f"{v['mu_h2']:.4f}, a-b of the heat {v['a_minus_b_heat']:+.4f}{pm}")
        fmt = lambda x: f"{x['mean']:.4f}" + (  # noqa: E731
            f" +- {x['stderr']:.4f}" if x["stderr"] is not None else "")
        for c in result["cycle_means"]:
            print(f"  segment from t {c['t_start']:.0f} ({c['mu']['cycles']} cycles): mu_f "
                  f"{fmt(c['mu'])}" + (f", mu_h {fmt(c['mu_h'])}, mu_v {fmt(c['mu_v'])}"
                                       if "mu_h" in c else ""))
    print("holds (peak mu_f of the slide after minus the slide before):")
    for h in hs:
        print(f"  hold {h['hold']:g}: peak {h['peak_before']:.5f} -> {h['peak_after']:.5f}, "
              f"delta mu {h['delta_mu']:+.2e} (from the {h['from']})")
    if beta is not None:
        print(f"  healing rate beta = {beta:+.2e} per decade" +
              (f" +- {beta_err:.1e}" if beta_err is not None else ""))
    if "fit" in result:
        f = result["fit"]
        m = ("rigid machine" if f["K_mpa_per_r0"] == "rigid" else
             f"machine K {f['K_mpa_per_r0']:.4g} MPa/r0, k = K/sigma_n {f['k_per_r0']:.4g} per r0")
        print(f"fit of step {f['step']} ({f['law']} law, {m}): " + ", ".join(
            f"{n} {f['values'][n]:.4g} +- {f['errors'][n]:.2g}" for n in f["values"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
