#!/usr/bin/python3
"""Speed-accuracy trade-off of the flat fault (issue 4; docs/MODEL.md, E8, E9).

    /usr/bin/python3 analysis/tradeoff_study.py [--runner build/lsm-runner]
        [--out runs/tradeoff] [--duration 10000] [-j 1]

Runs, one process each (-j 1 keeps CPU times comparable):
  E9: lsm, cundall (K_s = 1) and iterative at fixed dt in {0.02, 0.04, 0.1, 0.2, 0.4} and
      with the adaptive step, 300 MPa (the flat fault of E1);
  E8: cundall at K_s in {0.1, 1, 10, 100} with dt = 0.9 x the Eq. 38 bound (c = 0.2, capped at
      0.4), and lsm (adaptive 0.1-0.2), at 1470 MPa (the E7 set-up).
Writes table.json / table.csv (CPU time, steps, energy error, eps_h, |mu_h - mu|, mu_f mean,
mean stress drop, and their differences from the finest run) and accuracy_vs_cpu.png,
E8_precision_factor.png."""
import argparse
import csv
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import lsmio  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import flat_fault_validation as ffv  # noqa: E402

DTS = (0.02, 0.04, 0.1, 0.2, 0.4)
KS = (0.1, 1.0, 10.0, 100.0)


def cases():
    out = []
    for m in ("lsm", "cundall", "iterative"):
        for dt in DTS:
            out.append((f"E9_{m}_dt{dt}", {"friction.method": m, "time.policy": "fixed", "time.dt": dt}))
        out.append((f"E9_{m}_adaptive", {"friction.method": m, "time.policy": "adaptive"}))
    for ks in KS:
        dt = min(0.9 * 2 * (2 * 0.2 * math.sqrt(1.0 / (2 * ks))), 0.4)
        out.append((f"E8_cundall_ks{ks}", {"friction.method": "cundall", "friction.cundall.ks": ks,
                                            "time.policy": "fixed", "time.dt": round(dt, 6),
                                            "loading.sigma_n_mpa": 1470}))
    out.append(("E8_lsm", {"friction.method": "lsm", "loading.sigma_n_mpa": 1470, "time.dt": 0.1,
                           "time.adaptive.dt_min": 0.1, "time.adaptive.dt0": 0.2, "time.adaptive.dt_max": 0.2}))
    return out


def dt_cases():
    """The step controllers of issue 21 (lsm friction): fixed steps, the paper's rule (Eqs. 98-100,
    halve and redo) and the predictive rule (time.adaptive.rule) at its default rise_factor 0.35
    and at 0.5 and dt_stick 0.8, for the frontier of docs/VALIDATION.md section 7."""
    out = [(f"DT_fixed{dt}", {"time.policy": "fixed", "time.dt": dt}) for dt in (0.1, 0.2, 0.5)]
    out.append(("DT_paper", {"time.policy": "adaptive", "time.adaptive.rule": "paper"}))
    out.append(("DT_predictive", {"time.policy": "adaptive", "time.adaptive.rule": "predictive"}))
    out.append(("DT_predictive_rise0.5", {"time.policy": "adaptive", "time.adaptive.rule": "predictive",
                                          "time.adaptive.rise_factor": 0.5}))
    out.append(("DT_predictive_stick0.8", {"time.policy": "adaptive", "time.adaptive.rule": "predictive",
                                           "time.adaptive.dt_stick": 0.8}))
    return out


def run_timed(runner, scenario, out, name, sets, duration):
    """One case of the dt study: no checkpoints or snapshots, its user CPU time recorded."""
    return ffv.run_case(runner, scenario, out, name, sets, duration, record_cpu=True,
                        extra=("--set", "checkpoint.every_model_time=0",
                               "--set", "output.snapshot_interval=0"))


def event_shift(s, ref):
    """Largest |t_start| difference and largest relative drop difference of the events of s
    against those of ref, paired in order (None if the counts differ)."""
    a, b = s["events"]["list"], ref["events"]["list"]
    if len(a) != len(b) or not a:
        return None, None
    dt = max(abs(x["t_start"] - y["t_start"]) for x, y in zip(a, b))
    dd = max(abs((x["mu_peak"] - x["mu_trough"]) / (y["mu_peak"] - y["mu_trough"]) - 1) for x, y in zip(a, b))
    return dt, dd


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runner", default=lsmio.default_runner())
    ap.add_argument("--scenario", default=lsmio.shipped_scenario("flat_fault.yaml"))
    ap.add_argument("--out", default="runs/tradeoff")
    ap.add_argument("--duration", type=float, default=10000, help="E9 runs")
    ap.add_argument("--e8-duration", type=float, default=20000,
                    help="E8 runs: at 1470 MPa the first slip comes only at t ~ 13,500")
    ap.add_argument("-j", type=int, default=1)
    ap.add_argument("--study", choices=("methods", "dt"), default="methods",
                    help="methods: E8/E9 (default); dt: the step controllers (fixed, paper, predictive)")
    a = ap.parse_args()
    if not os.access(a.runner, os.X_OK):
        ap.error(f"--runner {a.runner}: not an executable lsm-runner")
    if not os.path.isfile(a.scenario):
        ap.error(f"--scenario {a.scenario}: no such file")
    os.makedirs(a.out, exist_ok=True)
    todo = cases() if a.study == "methods" else dt_cases()
    import concurrent.futures as cf
    run = ffv.run_case if a.study == "methods" else run_timed
    with cf.ThreadPoolExecutor(max_workers=a.j) as ex:
        futs = [ex.submit(run, a.runner, a.scenario, a.out, n, s,
                          a.e8_duration if n.startswith("E8_") else a.duration) for n, s in todo]
        for f in cf.as_completed(futs):
            name, rc = f.result()
            print(f"{name}: {'ok' if rc == 0 else f'exit {rc}'}", flush=True)
    rows, summaries = [], {}
    for name, sets in todo:
        p = os.path.join(a.out, name, "summary.json")
        if not os.path.exists(p):
            continue
        s = json.load(open(p))
        r = ffv.row(name, s)
        r["dt_policy"] = s["dt"]["policy"]
        r["dt_mean"] = s["dt"]["mean"]
        r["redone_steps"] = s["dt"]["redone_steps"]
        r["ks"] = sets.get("friction.cundall.ks", "")
        r["cpu_s"] = s["run"]["wall_seconds"]
        cpu = os.path.join(a.out, name, "cpu_seconds")
        if os.path.exists(cpu):  # the dt study: user CPU time of the run's process
            r["cpu_s"] = float(open(cpu).read())
        r["mu_h_error"] = abs(r["mu_h"] - r["mu"])
        summaries[name] = s
        rows.append(r)
    fine = summaries.get("DT_fixed0.1")  # the reference of the event times and drops
    for r in rows:
        if fine and r["case"].startswith("DT_"):
            r["event_time_shift"], r["event_drop_rel_diff"] = event_shift(summaries[r["case"]], fine)
    ref = next((r for r in rows if r["case"] == "E9_lsm_dt0.02"), None)
    for r in rows:
        if ref and r["case"].startswith("E9_"):
            r["d_mu_f_mean"] = r["mu_f_mean"] - ref["mu_f_mean"]
            r["d_stress_drop"] = r["stress_drop_mean"] - ref["stress_drop_mean"]
    lsm8 = next((r for r in rows if r["case"] == "E8_lsm"), None)
    for r in rows:
        if lsm8 and r["case"].startswith("E8_cundall"):
            r["P_f"] = r["eps_h"] / lsm8["eps_h"] if lsm8["eps_h"] > 0 else float("inf")  # Eq. A.2
            r["P_f_paper_ref"] = r["eps_h"] / 1e-4  # against the paper's (eps_h)_LSM = 0.01 %
            r["cpu_vs_lsm"] = r["cpu_s"] / lsm8["cpu_s"]
    keys = sorted({k for r in rows for k in r}, key=lambda k: (k != "case", k))
    with open(os.path.join(a.out, "table.json"), "w") as f:
        json.dump(rows, f, indent=1)
    with open(os.path.join(a.out, "table.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    for r in rows:
        print(r["case"], " ".join(f"{k}={r[k]:.3g}" for k in ("cpu_s", "steps", "redone_steps", "energy_max_error", "eps_h", "mu_h_error",
                                                             "event_time_shift", "event_drop_rel_diff",
                                                             "mu_f_mean", "stress_drop_mean") if isinstance(r.get(k), (int, float))),
              f"P_f={r['P_f']:.3g} P_f(paper ref)={r['P_f_paper_ref']:.3g} cpu/lsm={r['cpu_vs_lsm']:.3g}" if "P_f" in r else "")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for m, mk in (("lsm", "o"), ("cundall", "s"), ("iterative", "^")):
        rs = [r for r in rows if r["case"].startswith(f"E9_{m}_")]
        ax.loglog([r["cpu_s"] for r in rs], [max(r["mu_h_error"], 1e-6) for r in rs], mk + "-", label=m)
        for r in rs:
            ax.annotate("ad" if r["dt_policy"] == "adaptive" else f"{r['dt_mean']:.2g}", (r["cpu_s"], max(r["mu_h_error"], 1e-6)), fontsize=7)
    ax.set_xlabel("CPU time (s, one core)")
    ax.set_ylabel("|mu_h - mu|")
    ax.set_title("E9: accuracy against CPU time (labels: dt)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "accuracy_vs_cpu.png"), dpi=110)
    dt_rows = [r for r in rows if r["case"].startswith("DT_")]
    if dt_rows:  # the step controllers: energy error, |mu_h - mu|, event times against CPU
        fig, axs = plt.subplots(1, 3, figsize=(13, 3.8))
        for ax, key, label in ((axs[0], "energy_max_error", "energy error"),
                               (axs[1], "mu_h_error", "|mu_h - mu|"),
                               (axs[2], "event_time_shift", "largest event-time shift vs fixed 0.1")):
            for r in dt_rows:
                if not isinstance(r.get(key), (int, float)) or (key == "event_time_shift" and r["case"] == "DT_fixed0.1"):
                    continue  # (the reference of the event times has none)
                ax.loglog(r["cpu_s"], max(r[key], 1e-12), "o")
                ax.annotate(r["case"][3:], (r["cpu_s"], max(r[key], 1e-12)), fontsize=7)
            ax.set_xlabel("CPU time (s, one core)")
            ax.set_ylabel(label)
        fig.suptitle(f"Step controllers: {os.path.basename(a.scenario)}, {a.duration:g} time units")
        fig.tight_layout()
        fig.savefig(os.path.join(a.out, "dt_controllers.png"), dpi=110)
    e8 = [r for r in rows if r["case"].startswith("E8_cundall")]
    if e8 and lsm8:
        fig, axs = plt.subplots(1, 2, figsize=(9, 3.8))
        axs[0].loglog([r["ks"] for r in e8], [r["P_f"] for r in e8], "o-", label="ours / our lsm")
        axs[0].loglog([r["ks"] for r in e8], [r["P_f_paper_ref"] for r in e8], "s--", label="ours / 1e-4 (paper's lsm)")
        axs[0].legend(fontsize=7)
        axs[0].set_xlabel("K_s")
        axs[0].set_ylabel("P_f = eps_h(cundall) / eps_h(lsm)")
        axs[0].set_title("E8 (cf. Fig. 22)")
        axs[1].loglog([r["ks"] for r in e8], [r["cpu_s"] for r in e8], "s-", label="cundall")
        axs[1].axhline(lsm8["cpu_s"], color="k", ls="--", label="lsm")
        axs[1].set_xlabel("K_s")
        axs[1].set_ylabel("CPU time (s)")
        axs[1].set_title("E8 (cf. Fig. 23)")
        axs[1].legend()
        fig.tight_layout()
        fig.savefig(os.path.join(a.out, "E8_precision_factor.png"), dpi=110)


if __name__ == "__main__":
    sys.exit(main())
