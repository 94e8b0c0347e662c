#!/usr/bin/python3
"""Where a flat fault's heat above theory comes from (docs/VALIDATION.md, E2, E3 and E7).

    /usr/bin/python3 analysis/fault_heat.py RUN_DIR [RUN_DIR ...] [--snapshots] [--json FILE]

mu_h / mu (Eq. 97) is E_h / E_th over whole cycles. E_th = integral of mu N 2V dt counts the
friction of the macroscopic normal force N (the plates') over the rigid relative motion of the
blocks; E_h is what the touching pairs make, sum over pairs of mu N_p |w_p| dt for the sliding
ones (w_p the slip along the pair's tangent). The two differ by

  * the fault slip against 2V T (elastic strain left over; 1 over whole cycles),
  * the heat per unit of fault slip, E_h / (mu N slip), which the time series splits into the
    events and the time between them (the event catalogue of summary.json).

With --snapshots (snapshots at short intervals through an event, e.g. a resumed run with
--set output.snapshot_interval=1; the time series at least as fine, output.sample_interval),
each snapshot's pairs split the heat per unit of slip further, over the snapshots where the
fault slips (its slip rate above --threshold, 5 % by default, of its peak). The fault's slip
rate u at a snapshot is the time series' fault slip over the gap to the next one:

  geometric   sum mu N_p |u t_x,p| / (mu N u): the sliding pairs' load against the plates',
              along the rigid-block slip u t_x,p of each pair;
  local       sum mu N_p |w_p| / sum mu N_p |u t_x,p|: the sliding pairs' own slip against
              the rigid one, and that split into the part of w_p from the particles' x
              velocities (above 1 where the slip is concentrated on the sliding pairs) and the
              part from their z velocities (particles moving up and down as they pass each
              other), with the heat of pairs slipping against the fault's sense;

both over the sliding pairs (state not static), whose friction power -F_p w_p is mu N_p |w_p|;
a snapshot without touching pairs (the faces apart) counts its slip and no heat.
pair_slip_over_fault_slip compares the touching pairs' mean slip with the faces'.
Prints one block per run; --json writes the figures. numpy and h5py from Debian.
"""
import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import lsmio  # noqa: E402

STATIC = 1  # PairState::static_ in the snapshots' contact_state


def window_figures(summary, ts):
    """E_h / E_th split over the mu_h window (time series and event catalogue)."""
    model, heat = summary["model"], summary["heat"]
    if "mu_h_window" not in heat:
        raise lsmio.LsmIOError("summary.json: no mu_h window (fewer than two slip events)")
    mu, V, nx = model["mu"], model["plate_speed"], model["nx"]
    w0, w1 = heat["mu_h_window"]
    t = ts["t"]
    i0, i1 = int(np.searchsorted(t, w0)), int(np.searchsorted(t, w1))
    i1 = min(i1, len(t) - 1)
    if i1 <= i0:
        raise lsmio.LsmIOError("time series: the mu_h window holds no samples")
    d = lambda c: ts[c][i1] - ts[c][i0]  # noqa: E731
    T = t[i1] - t[i0]
    N = nx * float(np.mean(ts["plate_normal"][i0:i1 + 1]))
    slip, E_h, E_th = d("fault_slip"), d("E_h"), d("E_th")
    events = [e for e in summary["events"]["list"] if w0 <= e["t_start"] <= w1]
    heat_ev = sum(e["heat"] for e in events)
    slip_ev = sum(e["slip"] for e in events)
    # The fault slip's path within the events against its net (back-slip of the faces' mean).
    path = net = 0.0
    for e in events:
        a, b = int(np.searchsorted(t, e["t_start"])), int(np.searchsorted(t, e["t_end"]))
        steps = np.diff(ts["fault_slip"][a:b + 1])
        path += float(np.abs(steps).sum())
        net += float(steps.sum())
    between = slip - slip_ev
    return {
        "mu": mu,
        "window": [w0, w1],
        "mu_h_over_mu": heat["mu_h"] / mu,
        "E_h_over_E_th": E_h / E_th,
        "slip_over_2VT": slip / (2.0 * V * T),
        "heat_per_slip": E_h / (mu * N * slip),
        "events": len(events),
        "event_heat_share": heat_ev / E_h,
        "event_slip_share": slip_ev / slip,
        "event_heat_per_slip": heat_ev / (mu * N * slip_ev) if slip_ev > 0 else None,
        "between_heat_per_slip": (E_h - heat_ev) / (mu * N * between) if between > 0 else None,
        "event_face_path_over_net": path / net if net > 0 else None,
    }


def snapshot_figures(summary, ts, outdir, threshold=0.05):
    """The heat per unit of slip split over the snapshots where the fault slips."""
    model = summary["model"]
    mu, nx = model["mu"], model["nx"]
    files = lsmio.snapshot_files(outdir)
    if len(files) < 2:
        raise lsmio.LsmIOError(f"{outdir}: fewer than two snapshots in snapshots/")
    times = np.array([lsmio.read_snapshot(path, keys=())["time"] for path in files])
    # Every touching pair: /contacts (the drawing's contact_cells leave out the pairs across the
    # periodic seam, which biased the sums low by about one pair in 2 nx). Older snapshots have
    # only the drawing's.
    complete = ("positions", "velocity", "contacts/pairs", "contacts/friction_force",
                "contacts/friction_limit", "contacts/state")
    drawn = ("positions", "velocity", "contact_cells", "contact_friction_force",
             "contact_friction_limit", "contact_state")
    try:
        lsmio.read_snapshot(files[0], complete[2:3])
        fields = complete
    except lsmio.LsmIOError:
        fields = drawn
        print(f"fault_heat.py: warning: {outdir}: snapshots without /contacts: the pairs across "
              "the periodic seam are left out", file=sys.stderr)
    length_x = float(model.get("length_x", nx))  # r0 = 1: nx sites per row
    snaps = ({k2: s[k1] for k1, k2 in zip(fields, drawn)} | {"time": s["time"]}
             for s in (lsmio.read_snapshot(path, fields) for path in files))  # one at a time
    weight = np.append(np.diff(times), times[-1] - times[-2])  # each stands for the next gap
    # The faces' slip rate at each snapshot: the time series' fault slip over the gap to the
    # next one (so that u_face x gap adds up to the fault's slip over the snapshots).
    fault_slip = lambda t: np.interp(t, ts["t"], ts["fault_slip"])  # noqa: E731
    u_face = (fault_slip(times + weight) - fault_slip(times)) / weight
    rows, touching = [], []
    for snap, u in zip(snaps, u_face):
        cells = snap["contact_cells"]
        touching.append(len(cells) > 0)
        if len(cells) == 0:  # the faces apart: slip, no heat
            rows.append((0.0,) * 8)
            continue
        P, V = snap["positions"], snap["velocity"]
        F, limit = snap["contact_friction_force"], snap["contact_friction_limit"]
        state = snap["contact_state"]
        i, j = cells[:, 0], cells[:, 1]
        dx = P[i, 0] - P[j, 0]
        dx -= length_x * np.round(dx / length_x)  # a pair across the periodic seam
        dz = P[i, 1] - P[j, 1]  # positions are (x, z, 0)
        r = np.hypot(dx, dz)
        tx, tz = -dz / r, dx / r  # Contact's tangent: t = (-e_z, e_x)
        dvx, dvz = V[i, 0] - V[j, 0], V[i, 1] - V[j, 1]
        w = dvx * tx + dvz * tz
        up = np.where(dz > 0.0, 1.0, -1.0)  # +1 where i is the upper particle
        sense = np.sign(up * u * tx)  # the sign of each pair's rigid-block slip
        load = limit  # mu N_p: the snapshots' friction limit, m a_dyn
        sl = state != STATIC
        rows.append((
            float(np.mean(up * dvx)),  # the touching pairs' mean slip rate
            float(np.sum(-F * w)),  # friction power (heat rate)
            float(np.sum((load * np.abs(u * tx))[sl])),  # sum mu N_p |rigid slip|, sliding
            float(np.sum((load * np.abs(w))[sl])),  # sum mu N_p |w|, sliding
            float(np.sum((load * dvx * tx * sense)[sl])),  # ... its x-velocity part, signed
            float(np.sum((load * dvz * tz * sense)[sl])),  # ... its z-velocity part, signed
            float(np.sum((load * np.abs(w))[sl & (w * sense < 0.0)])),  # slipping backwards
            float(np.mean(sl)),
        ))
    a = np.array(rows)
    peak = float(np.max(u_face))
    if not peak > 0.0:
        raise lsmio.LsmIOError(f"{outdir}: the fault does not slip in these snapshots")
    sel = u_face > threshold * peak
    k = np.searchsorted(ts["t"], times[sel]).clip(0, len(ts["t"]) - 1)
    N = nx * ts["plate_normal"][k]
    integral = lambda c: float(np.sum(a[sel, c] * weight[sel]))  # noqa: E731
    theory = float(np.sum(mu * N * u_face[sel] * weight[sel]))
    rigid, local = integral(2), integral(3)
    touching = np.array(touching)
    return {
        "snapshots": len(a),
        "snapshots_without_contacts": int(np.sum(~touching)),
        "slipping_snapshots": int(sel.sum()),
        "slipping_from_to": [float(times[sel].min()), float(times[sel].max())],
        "heat_per_slip": integral(1) / theory,
        "geometric": rigid / theory,
        "local": local / rigid if rigid > 0.0 else None,
        "local_x_part": integral(4) / rigid if rigid > 0.0 else None,
        "local_z_part": integral(5) / rigid if rigid > 0.0 else None,
        "backward_heat_share": integral(6) / local if local > 0.0 else None,
        "heat_over_sliding_load_slip": integral(1) / local if local > 0.0 else None,
        "sliding_fraction": float(np.mean(a[touching & sel, 7])) if np.any(touching & sel)
        else 0.0,
        # the touching pairs slip as the faces do where this is near 1
        "pair_slip_over_fault_slip": float(np.sum(a[:, 0] * weight) /
                                           np.sum(u_face * weight)),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", help="lsm-runner output directories of flat-fault runs")
    ap.add_argument("--snapshots", action="store_true",
                    help="split the heat per unit of slip further from the runs' snapshots")
    ap.add_argument("--threshold", type=float, default=0.05,
                    help="with --snapshots: the snapshots counted are those whose fault slip "
                         "rate exceeds this fraction of its peak (default 0.05)")
    ap.add_argument("--json", help="write the figures of every run to this file")
    a = ap.parse_args(argv)
    table = {}
    try:
        for run in a.runs:
            summary = lsmio.load_summary(run)
            ts = lsmio.load_timeseries(run, require=("t", "E_h", "E_th", "fault_slip",
                                                     "plate_normal"))
            fig = {"window": None, "snapshots": None}
            try:
                fig["window"] = window_figures(summary, ts)
            except lsmio.LsmIOError as e:
                print(f"{run}: {e}", file=sys.stderr)
            if a.snapshots:
                fig["snapshots"] = snapshot_figures(summary, ts, run, a.threshold)
            table[run] = fig
            print(f"{run}:")
            for part, figures in fig.items():
                if figures is None:
                    continue
                for key, value in figures.items():
                    shown = f"{value:.4f}" if isinstance(value, float) else value
                    print(f"  {part}.{key}: {shown}")
    except lsmio.LsmIOError as e:
        print(f"fault_heat.py: {e}", file=sys.stderr)
        return 2
    except KeyError as e:  # a summary or snapshot without a field this needs
        print(f"fault_heat.py: {run}: missing {e} (not a flat-fault run of this version?)",
              file=sys.stderr)
        return 2
    if a.json:
        with open(a.json, "w", encoding="utf-8") as f:
            json.dump(table, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
