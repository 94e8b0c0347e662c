#!/usr/bin/python3
"""Event-size statistics of a run's slip-event catalogue (the gouge's "complex distribution of
event sizes", issue 15).

    /usr/bin/python3 analysis/event_stats.py OUT/summary.json [--size stress_drop|slip|heat]

Prints the catalogue's size range, a power-law tail fit where the data can support one, and the
heat of the events against their theoretical heat (mu x normal force x slip) and their rolling
share when the run has grains.

The tail fit is the maximum-likelihood one for continuous sizes (Clauset, Shalizi & Newman 2009,
SIAM Review 51): for the events with S >= S_min, the density exponent
    alpha = 1 + n / sum(ln(S_i / S_min)),  standard error (alpha - 1) / sqrt(n),
so that N(>= S) ~ S^-(alpha - 1); S_min is the catalogue value that minimises the
Kolmogorov-Smirnov distance between the tail and the fitted law. Fewer than MIN_TAIL events
above S_min, or less than a decade of range in the tail, does not support a power-law claim:
the fit is then reported as unsupported, with the reason, instead of a slope.
"""
import argparse
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import lsmio  # noqa: E402

MIN_TAIL = 50        # events in the tail below which a power law is not claimed (Clauset 2009)
MIN_DECADES = 1.0    # range of the tail, in decades, below which neither


def power_law_alpha(sizes, s_min):
    """Maximum-likelihood density exponent of the sizes >= s_min, and how many they are."""
    tail = [s for s in sizes if s >= s_min]
    logs = sum(math.log(s / s_min) for s in tail)
    if not tail or logs <= 0.0:
        return float("nan"), len(tail)
    return 1.0 + len(tail) / logs, len(tail)


def ks_distance(tail, s_min, alpha):
    """Largest gap between the tail's empirical CDF and the power law's."""
    tail = sorted(tail)
    n = len(tail)
    d = 0.0
    for k, s in enumerate(tail):
        model = 1.0 - (s / s_min) ** (1.0 - alpha)
        d = max(d, abs((k + 1) / n - model), abs(k / n - model))
    return d


def fit_tail(sizes):
    """The power-law tail of `sizes` (positive values): a dict with alpha, its error, beta =
    alpha - 1 (the cumulative exponent), s_min, n_tail, decades and supported (with reason)."""
    sizes = sorted(s for s in sizes if s > 0.0 and math.isfinite(s))
    best = None
    for s_min in sorted(set(sizes))[:-1]:  # at least two distinct values in every tail
        alpha, n = power_law_alpha(sizes, s_min)
        if not math.isfinite(alpha) or n < 2:
            continue
        d = ks_distance([s for s in sizes if s >= s_min], s_min, alpha)
        if best is None or d < best["ks"]:
            best = {"s_min": s_min, "alpha": alpha, "n_tail": n, "ks": d}
    if best is None:
        return {"supported": False, "reason": "fewer than two distinct sizes", "n": len(sizes)}
    tail = [s for s in sizes if s >= best["s_min"]]
    best["alpha_error"] = (best["alpha"] - 1.0) / math.sqrt(best["n_tail"])
    best["beta"] = best["alpha"] - 1.0
    best["decades"] = math.log10(max(tail) / best["s_min"])
    reasons = []
    if best["n_tail"] < MIN_TAIL:
        reasons.append("%d events in the tail (< %d)" % (best["n_tail"], MIN_TAIL))
    if best["decades"] < MIN_DECADES:
        reasons.append("the tail spans %.2f decades (< %.0f)" % (best["decades"], MIN_DECADES))
    best["supported"] = not reasons
    best["reason"] = "; ".join(reasons)
    best["n"] = len(sizes)
    return best


def catalogue_report(summary, size_key="stress_drop"):
    """The statistics of a summary's event list, as a dict."""
    events = summary.get("events", {}).get("list", [])
    sizes = [e[size_key] for e in events if e.get(size_key) is not None]
    out = {"count": len(events), "size": size_key}
    positive = [s for s in sizes if s > 0.0]
    if positive:
        out["smallest"] = min(positive)
        out["largest"] = max(positive)
        out["decades"] = math.log10(max(positive) / min(positive))
    out["tail"] = fit_tail(sizes)
    heat = sum(e.get("heat", 0.0) for e in events)
    theory = sum(e.get("heat_theoretical", 0.0) for e in events)
    out["events_heat_over_theory"] = heat / theory if theory > 0.0 else None
    shares = [e["rolling_share"] for e in events if e.get("rolling_share") is not None]
    out["rolling_share_mean"] = sum(shares) / len(shares) if shares else None
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("summary")
    ap.add_argument("--size", default="stress_drop", choices=["stress_drop", "slip", "heat"])
    a = ap.parse_args(argv)
    try:
        summary = lsmio.load_summary_file(a.summary)
    except lsmio.LsmIOError as e:
        print("event_stats.py: error: %s" % e, file=sys.stderr)
        return 2
    r = catalogue_report(summary, a.size)
    print("events: %d (size: %s)" % (r["count"], r["size"]))
    if "smallest" in r:
        print("sizes: %.4g ... %.4g (%.2f decades)" % (r["smallest"], r["largest"], r["decades"]))
    t = r["tail"]
    if "alpha" in t:
        print("tail fit: S_min %.4g, %d events, alpha %.3f +- %.3f (N(>=S) ~ S^-%.3f), KS %.3f"
              % (t["s_min"], t["n_tail"], t["alpha"], t["alpha_error"], t["beta"], t["ks"]))
    print("power law: %s" % ("supported" if t["supported"] else "not supported (%s)" % t["reason"]))
    if r["events_heat_over_theory"] is not None:
        print("heat of the events / their theoretical heat: %.3f" % r["events_heat_over_theory"])
    if r["rolling_share_mean"] is not None:
        print("rolling share in the events (mean): %.3f" % r["rolling_share_mean"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
