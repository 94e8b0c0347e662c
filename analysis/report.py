#!/usr/bin/python3
"""Run report for an lsm-runner output directory: figures and one self-contained HTML page.

    /usr/bin/python3 analysis/report.py OUTDIR [--out REPORTDIR]

Reads OUTDIR/summary.json and the time series (OUTDIR/timeseries.h5 if present, else
OUTDIR/timeseries.csv) and writes to REPORTDIR (default OUTDIR/report):

    mu_f.png     observed friction mu_f(t) (paper Fig. 9)
    heat.png     heat E_h and theory E_th against t, eps_h in the legend (Fig. 10)
    energy.png   ledger terms E_ke, E_p, E_f, E_v, E_h, W_ext against t; energy error (log) below
    vmax.png     largest particle speed vmax(t), log axis (Fig. 19)
    dt.png       time step dt(t)
    events.png   slip-event sizes: histogram of stress_drop and N(>drop) on log axes
    index.html   scenario, main summary fields, warnings and the six figures, images embedded
                 as base64 data URIs (no external files, no network)

Prints the files written, one per line. Exit code 0 on success, 2 with a message on
stderr when OUTDIR lacks summary.json or a time series (or they cannot be read).
"""
import argparse
import base64
import html
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import lsmio  # noqa: E402

FIGURES = ("mu_f", "heat", "energy", "vmax", "dt", "events")
TITLES = {
    "mu_f": "Observed friction μ_f(t) (Fig. 9)",
    "heat": "Heat E_h and theory E_th (Fig. 10)",
    "energy": "Energy ledger and energy error",
    "vmax": "Largest particle speed v_max(t) (Fig. 19)",
    "dt": "Time step dt(t)",
    "events": "Slip-event size distribution",
}
LEDGER = (("E_ke", "kinetic E_ke"), ("E_p", "potential E_p"), ("E_f", "fracture E_f"),
          ("E_v", "viscous E_v"), ("E_h", "heat E_h"), ("W_ext", "plate work W_ext"))


def _get(d, path, default=None):
    for k in path.split("."):
        if not isinstance(d, dict) or k not in d:
            return default
        d = d[k]
    return d


def _num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def fmt(v):
    """A summary value as short text."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.10g}"
    if isinstance(v, list):
        if len(v) > 8:
            return f"[{len(v)} items]"
        return "[" + ", ".join(fmt(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {fmt(x)}" for k, x in v.items()) + "}"
    return str(v)


def _note_missing(ax, names):
    ax.text(0.5, 0.5, "no data: column(s) " + ", ".join(names) + " missing",
            transform=ax.transAxes, ha="center", va="center", color="gray")


def _log_plot(ax, t, y, **kw):
    """Plots y on a log axis, leaving out non-positive and non-finite samples."""
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y) & (y > 0)
    if ok.any():
        ax.plot(t[ok], y[ok], **kw)
        ax.set_yscale("log")
        return True
    ax.text(0.5, 0.5, "no positive values to show on a log axis", transform=ax.transAxes,
            ha="center", va="center", color="gray")
    return False


def _new(figsize=(8, 4.5)):
    fig, ax = plt.subplots(figsize=figsize)
    return fig, ax


def fig_mu_f(ts, s):
    fig, ax = _new()
    if "mu_f" in ts:
        ax.plot(ts["t"], ts["mu_f"], lw=0.8, color="C0", label="μ_f (Eq. 95)")
        mu = _get(s, "model.mu")
        if _num(mu):
            ax.axhline(mu, color="k", ls="--", lw=0.8, label=f"intrinsic μ = {mu:g}")
        mean = _get(s, "mu_f.mean")
        if _num(mean):
            ax.axhline(mean, color="C3", ls=":", lw=1.0, label=f"mean μ_f = {mean:.4g}")
        ax.legend(loc="best", fontsize="small")
    else:
        _note_missing(ax, ["mu_f"])
    ax.set_xlabel("t (model units)")
    ax.set_ylabel("μ_f = plate shear / plate normal")
    ax.set_title(TITLES["mu_f"])
    ax.grid(alpha=0.3)
    return fig


def fig_heat(ts, s):
    fig, ax = _new()
    missing = [c for c in ("E_h", "E_th") if c not in ts]
    eps_h = _get(s, "heat.eps_h")
    eps_txt = f"ε_h = {eps_h:.3g}" if _num(eps_h) else "ε_h = n/a"
    if "E_h" in ts:
        ax.plot(ts["t"], ts["E_h"], color="C3", label=f"E_h, heat (Eq. 76), {eps_txt}")
    if "E_th" in ts:
        ax.plot(ts["t"], ts["E_th"], color="k", ls="--", label="E_th = ∫ μ N 2V dt (theory)")
    if missing:
        _note_missing(ax, missing)
    if len(missing) < 2:
        ax.legend(loc="upper left", fontsize="small")
    mu_h = _get(s, "heat.mu_h")
    title = TITLES["heat"]
    if _num(mu_h):
        title += f"; μ_h = {mu_h:.4g}"
    ax.set_title(title)
    ax.set_xlabel("t (model units)")
    ax.set_ylabel("energy (model units)")
    ax.grid(alpha=0.3)
    return fig


def fig_energy(ts, s):
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True,
                                  gridspec_kw={"height_ratios": [2, 1]})
    missing = []
    for name, label in LEDGER:
        if name in ts:
            ax.plot(ts["t"], ts[name], lw=1.0, label=label,
                    ls="--" if name == "W_ext" else "-")
        else:
            missing.append(name)
    if missing:
        ax.text(0.02, 0.02, "missing: " + ", ".join(missing), transform=ax.transAxes,
                color="gray", fontsize="small")
    if len(missing) < len(LEDGER):
        ax.legend(loc="upper left", fontsize="small")
    ax.set_ylabel("energy (model units)")
    ax.set_title(TITLES["energy"])
    ax.grid(alpha=0.3)
    if "energy_error" in ts:
        # Each sample's energy_error divides the imbalance by max(|E0|, largest |W_ext| so far);
        # energy.max_error divides the run's largest imbalance by max(|E0|, the run's largest
        # |W_ext|). Plotted on the summary's scale, so that the curve stays under its maximum.
        _log_plot(ax2, ts["t"], energy_error_on_summary_scale(ts, s), color="C7", lw=0.8)
        me = _get(s, "energy.max_error")
        if _num(me) and me > 0 and ax2.get_yscale() == "log":
            ax2.axhline(me, color="C3", ls=":", lw=1.0, label=f"max error = {me:.3g}")
            ax2.legend(loc="lower right", fontsize="small")
    else:
        _note_missing(ax2, ["energy_error"])
    ax2.set_ylabel("|imbalance| / max(|E0|, max |W_ext|)")
    ax2.set_xlabel("t (model units)")
    ax2.grid(alpha=0.3, which="both")
    return fig


def energy_error_on_summary_scale(ts, s):
    """|energy_error| of each sample rescaled from max(|E0|, largest |W_ext| so far) to the
    summary's max(|E0|, largest |W_ext| of the run)."""
    err = np.abs(np.asarray(ts["energy_error"], dtype=float))
    e0 = _get(s, "energy.E0")
    if "W_ext" in ts and _num(e0) and len(err):
        w = np.abs(np.asarray(ts["W_ext"], dtype=float))
        scale_end = max(abs(e0), float(np.max(w)))
        if scale_end > 0:
            err = err * np.maximum(abs(e0), np.maximum.accumulate(w)) / scale_end
    return err


def fig_vmax(ts, s):
    fig, ax = _new()
    if "vmax" in ts:
        _log_plot(ax, ts["t"], ts["vmax"], color="C2", lw=0.8, label="v_max")
        v = _get(s, "model.plate_speed")
        if _num(v) and v > 0 and ax.get_yscale() == "log":
            ax.axhline(v, color="k", ls="--", lw=0.8, label=f"plate speed V = {v:.4g}")
            ax.legend(loc="best", fontsize="small")
    else:
        _note_missing(ax, ["vmax"])
    ax.set_xlabel("t (model units)")
    ax.set_ylabel("v_max (model units)")
    ax.set_title(TITLES["vmax"])
    ax.grid(alpha=0.3, which="both")
    return fig


def fig_dt(ts, s):
    fig, ax = _new()
    if "dt" in ts:
        ax.plot(ts["t"], ts["dt"], color="C4", lw=0.8, drawstyle="steps-post")
        ax.ticklabel_format(axis="y", useOffset=False)
    else:
        _note_missing(ax, ["dt"])
    policy = _get(s, "dt.policy")
    ax.set_title(TITLES["dt"] + (f" (policy: {policy})" if isinstance(policy, str) else ""))
    ax.set_xlabel("t (model units)")
    ax.set_ylabel("dt (model units)")
    ax.grid(alpha=0.3)
    return fig


def event_drops(s):
    """Stress drops of the listed events (finite numbers only)."""
    lst = _get(s, "events.list")
    if not isinstance(lst, list):
        return np.array([])
    d = [e.get("stress_drop") for e in lst if isinstance(e, dict)]
    return np.array([x for x in d if _num(x) and math.isfinite(x)], dtype=float)


def fig_events(ts, s):
    drops = event_drops(s)
    if drops.size == 0:
        fig, ax = _new((8, 4))
        count = _get(s, "events.count")
        msg = "No slip events in this run"
        if _num(count) and count > 0:
            msg = f"events.count = {count}, but events.list gives no stress drops"
        ax.text(0.5, 0.5, msg, ha="center", va="center", fontsize=14, transform=ax.transAxes)
        ax.set_axis_off()
        ax.set_title(TITLES["events"])
        return fig
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 4.2))
    bins = min(30, max(5, int(np.ceil(np.sqrt(drops.size)) * 2)))
    ax.hist(drops, bins=bins, color="C0", edgecolor="white")
    ax.set_xlabel("friction drop Δμ_f (dimensionless)")
    ax.set_ylabel("events")
    ax.set_title(f"Histogram ({drops.size} events)")
    ax.grid(alpha=0.3)
    pos = np.sort(drops[drops > 0])
    if pos.size:
        # N(>= x_i) at each event size; between sizes the count is that of the next larger.
        n = np.arange(pos.size, 0, -1)
        ax2.loglog(pos, n, "o", ms=4, color="C1")
        ax2.loglog(pos, n, "-", lw=1.0, drawstyle="steps-pre", color="C1")
        ax2.set_ylim(0.8, pos.size * 1.25)
    else:
        ax2.text(0.5, 0.5, "no positive stress drops", ha="center", va="center",
                 transform=ax2.transAxes, color="gray")
    min_drop = _get(s, "events.min_drop")
    if _num(min_drop) and min_drop > 0:
        for a in (ax, ax2):
            a.axvline(min_drop, color="gray", ls=":", lw=1.0, label=f"min_drop = {min_drop:g}")
        ax.legend(loc="best", fontsize="small")
    ax2.set_xlabel("friction drop Δμ_f (dimensionless)")
    ax2.set_ylabel("N(> drop)")
    ax2.set_title("Cumulative count")
    ax2.grid(alpha=0.3, which="both")
    sigma = _get(s, "model.sigma_n_mpa")
    if _num(sigma) and sigma > 0:  # the stress drop itself: Δμ_f σ_n
        for a in (ax, ax2):
            top = a.secondary_xaxis("top", functions=(lambda x: x * sigma, lambda y: y / sigma))
            top.set_xlabel("stress drop Δμ_f σ_n (MPa)")
    fig.suptitle(TITLES["events"])
    fig.tight_layout()
    return fig


MAKERS = {"mu_f": fig_mu_f, "heat": fig_heat, "energy": fig_energy, "vmax": fig_vmax,
          "dt": fig_dt, "events": fig_events}

# Summary sections shown in the page, in this order.
SECTIONS = ("scenario", "model", "run", "dt", "energy", "heat", "mu_f", "events", "friction",
            "bonds", "contacts")


def _flatten(prefix, v, out):
    if isinstance(v, dict):
        for k, x in v.items():
            _flatten(f"{prefix}.{k}" if prefix else k, x, out)
    else:
        out.append((prefix, v))


def summary_rows(s):
    """(section, [(field, text)]) for the HTML tables."""
    rows = []
    for sec in SECTIONS:
        if sec not in s:
            continue
        flat = []
        v = s[sec]
        if sec == "events" and isinstance(v, dict):
            v = {k: x for k, x in v.items() if k != "list"}
            lst = s[sec].get("list")
            if isinstance(lst, list):
                v["list"] = f"{len(lst)} events (see figure)"
        _flatten(sec, v, flat)
        rows.append((sec, [(k, fmt(x)) for k, x in flat]))
    rest = [k for k in s if k not in SECTIONS and k not in ("warnings", "state_digest")]
    for k in rest:
        flat = []
        _flatten(k, s[k], flat)
        rows.append((k, [(p, fmt(x)) for p, x in flat]))
    rows.append(("state_digest", [("state_digest", fmt(s.get("state_digest")))]))
    return rows


def key_rows(s):
    """The headline numbers shown first."""
    keys = ["scenario.name", "model.friction_method", "model.particles", "run.steps",
            "run.model_time", "run.wall_seconds", "energy.max_error", "heat.eps_h",
            "heat.mu_h", "mu_f.mean", "events.count", "friction.unconverged_solves",
            "friction.max_slip_residual", "bonds.broken", "state_digest"]
    return [(k, fmt(_get(s, k))) for k in keys if _get(s, k, KeyError) is not KeyError]


CSS = """
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1100px; color: #222; }
h1 { margin-bottom: 0.2em; } .sub { color: #666; margin-top: 0; }
table { border-collapse: collapse; margin: 0.5em 0 1.2em 0; font-size: 0.9em; }
td, th { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: left; vertical-align: top; }
th { background: #f0f0f0; } td.v { font-family: monospace; }
.warn { background: #fff4d6; border: 1px solid #e0b040; padding: 0.6em 1em; }
.ok { color: #2a7a2a; } figure { margin: 1em 0; } figure img { max-width: 100%; }
details { margin: 0.4em 0; } summary { cursor: pointer; font-weight: bold; }
"""


def _table(rows, head=("field", "value")):
    out = [f"<table><tr><th>{html.escape(head[0])}</th><th>{html.escape(head[1])}</th></tr>"]
    for k, v in rows:
        out.append(f"<tr><td>{html.escape(k)}</td><td class='v'>{html.escape(v)}</td></tr>")
    out.append("</table>")
    return "\n".join(out)


def write_html(path, s, ts, outdir, images, notes):
    name = _get(s, "scenario.name", "(unnamed scenario)")
    e = html.escape
    parts = ["<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
             f"<title>lsm report: {e(str(name))}</title>", f"<style>{CSS}</style></head><body>",
             f"<h1>Run report: {e(str(name))}</h1>",
             f"<p class='sub'>{e(os.path.abspath(outdir))} &middot; time series "
             f"{e(os.path.basename(ts.source))} ({len(ts)} samples)</p>"]
    warnings = s.get("warnings") or []
    parts.append("<h2>Warnings</h2>")
    if warnings:
        parts.append("<div class='warn'><ul>" +
                     "".join(f"<li>{e(str(w))}</li>" for w in warnings) + "</ul></div>")
    else:
        parts.append("<p class='ok'>The run reported no warnings.</p>")
    if notes:
        parts.append("<p>Report notes:</p><ul>" + "".join(f"<li>{e(n)}</li>" for n in notes) +
                     "</ul>")
    parts.append("<h2>Main results</h2>")
    parts.append(_table(key_rows(s)))
    parts.append("<h2>Figures</h2>")
    for fig in FIGURES:
        data = base64.b64encode(images[fig]).decode("ascii")
        parts.append(f"<figure id='{fig}'><img alt='{e(TITLES[fig])}' "
                     f"src='data:image/png;base64,{data}'>"
                     f"<figcaption>{e(TITLES[fig])} ({fig}.png)</figcaption></figure>")
    parts.append("<h2>Summary fields</h2>")
    for sec, rows in summary_rows(s):
        parts.append(f"<details open><summary>{e(sec)}</summary>{_table(rows)}</details>")
    parts.append("</body></html>")
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(parts) + "\n")


# The Eq. 92 default P-wave speed (m/s) and the model's own, in r0 per model time unit.
VP_DEFAULT = 3.0 * math.sqrt(3.0) * 1000.0
VP_MODEL = math.sqrt(9.0 / 8.0)


def seconds_per_model_time(particle_size, vp=VP_DEFAULT):
    """Seconds in one model time unit for particles of size r0 = particle_size (m) in a rock
    of P-wave speed vp (m/s): the model's P wave crosses VP_MODEL r0 per time unit."""
    return VP_MODEL * particle_size / vp


def add_seconds_axis(fig, spu, label):
    """A top axis in seconds on every panel whose x axis is model time."""
    for a in fig.axes:
        if a.get_xlabel().startswith("t (model units)"):
            top = a.secondary_xaxis("top", functions=(lambda x: x * spu, lambda y: y / spu))
            top.set_xlabel(label)


def make_report(outdir, reportdir=None, seconds_per_unit=None, scale_note=None):
    """Writes the report; returns the list of files written. Raises lsmio.LsmIOError.
    seconds_per_unit: adds a time axis in seconds (seconds_per_model_time())."""
    s = lsmio.load_summary(outdir)
    ts = lsmio.load_timeseries(outdir, require=("t",))
    reportdir = reportdir or os.path.join(outdir, "report")
    try:
        os.makedirs(reportdir, exist_ok=True)
    except OSError as err:
        raise lsmio.LsmIOError(f"{reportdir}: cannot create report directory: {err}") from None
    notes = list(ts.notes)
    missing = [c for c in lsmio.COLUMNS if c not in ts and c not in ("top_z", "bottom_z")]
    if missing:
        notes.append(f"{os.path.basename(ts.source)} lacks column(s): {', '.join(missing)}")
    written, images = [], {}
    # 300 dpi PNG (embedded in index.html) and SVG beside it for papers.
    plt.rcParams.update({"figure.dpi": 100, "savefig.dpi": 300, "font.size": 10,
                         "svg.hashsalt": "lsm", "svg.fonttype": "none"})
    if seconds_per_unit:
        notes.append(scale_note or f"1 model time unit = {seconds_per_unit:.4g} s")
    for name in FIGURES:
        fig = MAKERS[name](ts, s)
        if seconds_per_unit:
            add_seconds_axis(fig, seconds_per_unit, "t (s)")
        if not fig.get_tight_layout():
            fig.tight_layout()
        p = os.path.join(reportdir, name + ".png")
        fig.savefig(p, format="png")
        svg = os.path.join(reportdir, name + ".svg")
        fig.savefig(svg, format="svg", metadata={"Date": None})
        written.append(svg)
        plt.close(fig)
        with open(p, "rb") as f:
            images[name] = f.read()
        written.append(p)
    p = os.path.join(reportdir, "index.html")
    write_html(p, s, ts, outdir, images, notes)
    written.append(p)
    return written


def main(argv=None):
    ap = argparse.ArgumentParser(description="Figures and an HTML report for an lsm-runner "
                                 "output directory.")
    ap.add_argument("outdir", help="output directory of lsm-runner (summary.json, timeseries)")
    ap.add_argument("--out", dest="reportdir", help="report directory (default OUTDIR/report)")
    ap.add_argument("--particle-size", type=float, metavar="METRES",
                    help="r0 in metres: adds time axes in seconds")
    ap.add_argument("--vp", type=float, default=VP_DEFAULT, metavar="M_PER_S",
                    help="P-wave speed for --particle-size (default 3 sqrt(3) km/s, Eq. 92's)")
    a = ap.parse_args(argv)
    spu, note = None, None
    if a.particle_size is not None:
        if not (a.particle_size > 0 and a.vp > 0 and math.isfinite(a.particle_size * a.vp)):
            print("report.py: error: --particle-size and --vp must be positive", file=sys.stderr)
            return 2
        spu = seconds_per_model_time(a.particle_size, a.vp)
        note = (f"time in seconds for r0 = {a.particle_size:g} m and Vp = {a.vp:g} m/s: "
                f"1 model time unit = {spu:.4g} s")
    try:
        files = make_report(a.outdir, a.reportdir, spu, note)
    except lsmio.LsmIOError as err:
        print(f"report.py: error: {err}", file=sys.stderr)
        return 2
    for f in files:
        print(f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
