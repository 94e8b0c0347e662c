#!/usr/bin/python3
"""Checks the flat-fault reproductions (table.json from flat_fault_validation.py) against
the paper's criteria (docs/MODEL.md, "Experiments"). Prints every check; exit code 1 if any fails.

    /usr/bin/python3 analysis/check_validation.py runs/validation/table.json
"""
import json
import sys


def main(path):
    try:
        with open(path) as f:
            table = json.load(f)
    except (OSError, ValueError) as e:
        print(f"check_validation.py: error: {path}: {e}", file=sys.stderr)
        return 2
    if not isinstance(table, list) or not all(isinstance(r, dict) and "case" in r for r in table):
        print(f"check_validation.py: error: {path}: not a validation table (a list of cases, "
              "from flat_fault_validation.py)", file=sys.stderr)
        return 2
    rows = {r["case"]: r for r in table}
    checks = []

    def check(name, ok, detail):
        checks.append((name, bool(ok), detail))

    if "E1" in rows:
        r = rows["E1"]
        # Paper, Figs. 9-10 and text: energy constant to 0.1 %, heat error below 0.01 %.
        check("E1 energy error < 1e-3", r["energy_max_error"] < 1e-3, r["energy_max_error"])
        check("E1 eps_h < 1e-4", r["eps_h"] < 1e-4, r["eps_h"])
        check("E1 sawtooth: >= 3 slip events", r["events"] >= 3, r["events"])
        # "the heat generated is equal to the theoretical value" (Fig. 10): within 10 %.
        check("E1 mu_h within 10% of mu", abs(r["mu_h"] / r["mu"] - 1) < 0.1, r["mu_h"])
        check("E1 no unconverged lsm solve", r["unconverged"] == 0, r["unconverged"])
    for c, r in sorted(rows.items()):
        if not c.startswith("E2_"):
            continue
        # Fig. 11: mu_h ~ mu, mean mu_f above mu (roughness), energy 0.1 %, heat error 0.01 %.
        check(f"{c} energy error < 1e-3", r["energy_max_error"] < 1e-3, r["energy_max_error"])
        check(f"{c} eps_h < 1e-4", r["eps_h"] < 1e-4, r["eps_h"])
        check(f"{c} mean mu_f >= mu", r["mu_f_mean"] >= r["mu"], r["mu_f_mean"])
        check(f"{c} mu_h within 10% of mu", abs(r["mu_h"] / r["mu"] - 1) < 0.1, r["mu_h"])
    e3 = sorted((r for c, r in rows.items() if c.startswith("E3_")), key=lambda r: r["sigma_n_mpa"])
    for r in e3:
        if r["sigma_n_mpa"] >= 250:
            # Fig. 12: mu_h follows mu above ~250 MPa.
            check(f"{r['case']} mu_h within 10% of mu", abs(r["mu_h"] / r["mu"] - 1) < 0.1, r["mu_h"])
    if len(e3) >= 2:
        check("E3 mu_f rises at low sigma_n", e3[0]["mu_f_mean"] > e3[-1]["mu_f_mean"],
              (e3[0]["mu_f_mean"], e3[-1]["mu_f_mean"]))
    for m in ("lsm", "cundall", "iterative"):
        r = rows.get(f"E7_{m}")
        if r:
            # Appendix: "In all three methods, the total energy remains constant to within 1 %".
            check(f"E7 {m} energy error < 1e-2", r["energy_max_error"] < 1e-2, r["energy_max_error"])
    if "E7_cundall" in rows:
        # Fig. 20: "The Cundall approach shows an error in the heat of 20 %" (K_s = 1).
        check("E7 cundall eps_h near 20% (10-30%)", 0.1 < rows["E7_cundall"]["eps_h"] < 0.3, rows["E7_cundall"]["eps_h"])
    if "E7_lsm" in rows:
        check("E7 lsm eps_h <= 1e-4", rows["E7_lsm"]["eps_h"] <= 1e-4, rows["E7_lsm"]["eps_h"])
    if "E7_iterative" in rows:
        check("E7 iterative shows its instability (unconverged solves)", rows["E7_iterative"]["unconverged"] > 0,
              rows["E7_iterative"]["unconverged"])
    bad = 0
    for name, ok, detail in checks:
        print(f"{'PASS' if ok else 'FAIL'}  {name}  ({detail})")
        bad += not ok
    print(f"{len(checks) - bad}/{len(checks)} checks pass")
    return 1 if bad else 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] in ("-h", "--help"):
        print(__doc__.strip())
        sys.exit(0)
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "runs/validation/table.json"))
