#!/usr/bin/python3
"""Runs the paper's flat-fault reproductions (docs/MODEL.md, E1, E2, E3, E7) with lsm-runner and
writes a table (JSON + CSV) and plots of what they measure.

    /usr/bin/python3 analysis/flat_fault_validation.py [--runner build/lsm-runner]
        [--out runs/validation] [--duration 20000] [-j 2] [--only E2,E3]

Each case is one lsm-runner process on scenarios/flat_fault.yaml with --set overrides;
cases already holding a summary.json are not run again (delete the folder to redo them).
Standard library + numpy + matplotlib only (Debian python3-numpy, python3-matplotlib)."""
import argparse
import concurrent.futures as cf
import csv
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import lsmio  # noqa: E402

CASES = {
    # E1: the flat fault itself (Figs. 8-10).
    "E1": [("E1", {})],
    # E2: mu 0.1 ... 0.9 at 300 MPa (Fig. 11).
    "E2": [(f"E2_mu{mu:.1f}", {"material.mu": mu}) for mu in (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)],
    # E3: sigma_n 25 ... 400 MPa at mu 0.8 (Fig. 12).
    "E3": [(f"E3_sn{s}", {"loading.sigma_n_mpa": s}) for s in (25, 50, 100, 150, 200, 250, 300, 400)],
    # E7: the three methods at 1470 MPa, mu 0.8 (Figs. 17-20): iterative and lsm with the step
    # "allowed to range from 0.1 to 0.2", cundall (K_s = 1) at a fixed 0.1.
    "E7": [(f"E7_{m}", {"loading.sigma_n_mpa": 1470, "friction.method": m, "time.dt": 0.1,
                        "time.adaptive.dt_min": 0.1, "time.adaptive.dt0": 0.2, "time.adaptive.dt_max": 0.2})
           for m in ("lsm", "iterative")]
          + [("E7_cundall", {"loading.sigma_n_mpa": 1470, "friction.method": "cundall",
                             "time.policy": "fixed", "time.dt": 0.1})],
}


def run_case(runner, scenario, out, name, sets, duration, extra=(), record_cpu=False):
    """One case in its own process (skipped if its summary exists). extra: more lsm-runner
    arguments; record_cpu: the process's user CPU time (os.wait4) goes to OUT/NAME/cpu_seconds,
    with one OpenMP thread."""
    d = os.path.join(out, name)
    if os.path.exists(os.path.join(d, "summary.json")):
        return name, 0
    cmd = [runner, scenario, "--out", d, "--quiet", "--set", f"time.duration={duration}", *extra]
    for k, v in sets.items():
        cmd += ["--set", f"{k}={v}"]
    if not record_cpu:
        return name, subprocess.call(cmd)
    p = subprocess.Popen(cmd, env=dict(os.environ, OMP_NUM_THREADS="1"))
    _, status, usage = os.wait4(p.pid, 0)
    rc = p.returncode = os.waitstatus_to_exitcode(status)
    if rc == 0:
        with open(os.path.join(d, "cpu_seconds"), "w") as f:
            f.write(f"{usage.ru_utime}\n")
    return name, rc


def load(out, name):
    with open(os.path.join(out, name, "summary.json")) as f:
        return json.load(f)


def row(name, s):
    return {
        "case": name,
        "mu": s["model"]["mu"],
        "sigma_n_mpa": s["model"]["sigma_n_mpa"],
        "method": s["model"]["friction_method"],
        "steps": s["run"]["steps"],
        "wall_s": round(s["run"]["wall_seconds"], 2),
        "energy_max_error": s["energy"]["max_error"],
        "eps_h": s["heat"]["eps_h"],
        "E_h": s["heat"]["E_h"],
        "E_th": s["heat"]["E_th"],
        "mu_h": s["heat"]["mu_h"],
        "mu_h_cycles": s["heat"]["mu_h_cycles"],
        "mu_f_mean": s["mu_f"]["mean"],
        "mu_f_max": s["mu_f"]["max"],
        "events": s["events"]["count"],
        "stress_drop_mean": s["events"]["stress_drop_mean"],
        "unconverged": s["friction"]["unconverged_solves"],
        "max_slip_residual": s["friction"]["max_slip_residual"],
    }


def read_series(path):
    with open(path) as f:
        r = csv.DictReader(f)
        cols = {k: [] for k in r.fieldnames}
        for line in r:
            for k in cols:
                cols[k].append(float(line[k]))
    return cols


def plots(out, rows):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    by = {r["case"]: r for r in rows}
    figs = []
    e2 = [r for r in rows if r["case"].startswith("E2_")]
    if e2:
        fig, ax = plt.subplots(figsize=(5, 4))
        mu = [r["mu"] for r in e2]
        ax.plot(mu, [r["mu_f_mean"] for r in e2], "o-", label="mean $\\mu_f$ (Eq. 95)")
        ax.plot(mu, [r["mu_h"] for r in e2], "s-", label="$\\mu_h$ (Eq. 97, whole cycles)")
        ax.plot([0, 1], [0, 1], "k--", lw=0.8, label="$\\mu$")
        ax.set_xlabel("intrinsic friction $\\mu$")
        ax.set_ylabel("macroscopic friction")
        ax.set_title("E2: flat fault, 300 MPa (cf. Fig. 11)")
        ax.legend()
        fig.tight_layout()
        figs.append(("E2_friction_vs_mu.png", fig))
    e3 = [r for r in rows if r["case"].startswith("E3_")]
    if e3:
        fig, ax = plt.subplots(figsize=(5, 4))
        sn = [r["sigma_n_mpa"] for r in e3]
        ax.plot(sn, [r["mu_f_mean"] for r in e3], "o-", label="mean $\\mu_f$")
        ax.plot(sn, [r["mu_h"] for r in e3], "s-", label="$\\mu_h$")
        ax.axhline(0.8, color="k", ls="--", lw=0.8, label="$\\mu$ = 0.8")
        ax.set_xlabel("$\\sigma_n$ (MPa)")
        ax.set_ylabel("macroscopic friction")
        ax.set_title("E3: flat fault, $\\mu$ = 0.8 (cf. Fig. 12)")
        ax.legend()
        fig.tight_layout()
        figs.append(("E3_friction_vs_sigma_n.png", fig))
    for case, title in (("E1", "E1: flat fault (cf. Figs. 9-10)"),):
        p = os.path.join(out, case, "timeseries.csv")
        if not os.path.exists(p):
            continue
        ts = read_series(p)
        fig, axs = plt.subplots(3, 1, figsize=(6, 7), sharex=True)
        axs[0].plot(ts["t"], ts["mu_f"], lw=0.8)
        axs[0].set_ylabel("$\\mu_f$")
        axs[0].set_title(title)
        axs[1].plot(ts["t"], ts["E_h"], label="$E_h$ (heat)")
        axs[1].plot(ts["t"], ts["E_th"], "--", label="$E_{th}$ (theory)")
        axs[1].legend()
        axs[1].set_ylabel("energy")
        axs[2].semilogy(ts["t"], [max(e, 1e-12) for e in ts["energy_error"]])
        axs[2].set_ylabel("energy error")
        axs[2].set_xlabel("t (model units)")
        fig.tight_layout()
        figs.append((f"{case}_mu_f_heat.png", fig))
    e7 = [c for c in ("E7_iterative", "E7_cundall", "E7_lsm") if os.path.exists(os.path.join(out, c, "timeseries.csv"))]
    if e7:
        fig, axs = plt.subplots(len(e7), 2, figsize=(10, 2.6 * len(e7)), squeeze=False)
        for k, c in enumerate(e7):
            ts = read_series(os.path.join(out, c, "timeseries.csv"))
            axs[k][0].semilogy(ts["t"], [max(v, 1e-9) for v in ts["vmax"]], lw=0.6)
            axs[k][0].set_ylabel(f"{c[3:]}: $v_{{max}}$")
            axs[k][1].plot(ts["t"], ts["E_h"], lw=0.8, label="$E_h$")
            axs[k][1].plot(ts["t"], ts["E_th"], "--", lw=0.8, label="$E_{th}$")
            axs[k][1].legend(fontsize=7)
        axs[0][0].set_title("E7: vmax (cf. Fig. 19)")
        axs[0][1].set_title("E7: heat vs theory (cf. Fig. 20)")
        fig.tight_layout()
        figs.append(("E7_methods.png", fig))
    for fname, fig in figs:
        fig.savefig(os.path.join(out, fname), dpi=110)
        print("wrote", os.path.join(out, fname))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runner", default=lsmio.default_runner())
    ap.add_argument("--scenario", default=lsmio.shipped_scenario("flat_fault.yaml"))
    ap.add_argument("--out", default="runs/validation")
    ap.add_argument("--duration", type=float, default=20000)
    ap.add_argument("-j", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--only", default="E1,E2,E3,E7")
    a = ap.parse_args()
    if not os.access(a.runner, os.X_OK):
        ap.error(f"--runner {a.runner}: not an executable lsm-runner")
    if not os.path.isfile(a.scenario):
        ap.error(f"--scenario {a.scenario}: no such file")
    todo = [c for key in a.only.split(",") for c in CASES[key]]
    os.makedirs(a.out, exist_ok=True)
    failed = []
    with cf.ThreadPoolExecutor(max_workers=a.j) as ex:
        futs = [ex.submit(run_case, a.runner, a.scenario, a.out, n, s, a.duration) for n, s in todo]
        for f in cf.as_completed(futs):
            name, rc = f.result()
            print(f"{name}: {'ok' if rc == 0 else f'exit {rc}'}", flush=True)
            if rc:
                failed.append(name)
    rows = [row(n, load(a.out, n)) for n, _ in todo if n not in failed]
    with open(os.path.join(a.out, "table.json"), "w") as f:
        json.dump(rows, f, indent=1)
    with open(os.path.join(a.out, "table.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)
    for r in rows:
        print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in r.items()))
    plots(a.out, rows)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
