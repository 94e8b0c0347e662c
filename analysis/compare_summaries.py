#!/usr/bin/python3
"""Compares two lsm-runner summary.json files field by field, within tolerances.

    /usr/bin/python3 analysis/compare_summaries.py EXPECTED ACTUAL [TOLERANCES] [--quiet]

Without TOLERANCES the built-in "same scenario" rules apply (SAME_SCENARIO below): every field
exact except those describing the invocation.

Prints one line per differing field,

    path: expected X, actual Y (|diff| D > tol T)

then a one-line verdict (with --quiet only the verdict). Exit code 0 when the files are
equal within tolerance, 1 when they differ, 2 on a usage or I/O error (missing file, bad
JSON, bad tolerance file).

Tolerance file (JSON object)
----------------------------
    {
      "description": "optional free text",
      "default": {"rel": 1e-12},
      "fields": {
        "run.wall_seconds": "ignore",
        "run.particle_steps_per_second": "ignore",
        "state_digest": "exact",
        "energy.max_error": {"abs": 1e-9},
        "heat.mu_h": {"rel": 1e-6, "abs": 1e-12},
        "events.list": "ignore",
        "friction.*": {"rel": 1e-9}
      }
    }

A rule is one of
    "exact"                    values must be equal (numbers: a == b; 1 and 1.0 are equal)
    "ignore"                   the field and everything below it are not compared
    {"abs": a}                 numbers pass if |expected - actual| <= a
    {"rel": r}                 numbers pass if |expected - actual| <= r * max(|expected|, |actual|)
    {"abs": a, "rel": r}       numbers pass if within either bound
                               (the printed tol is max(a, r * max(|expected|, |actual|)))
Strings, booleans and null always compare exactly, whatever the rule; a number never
equals a non-number. NaN equals NaN; infinities equal only themselves.

"default" (optional, default "exact") is the rule for fields no entry of "fields" covers.
Keys of "fields" are dotted paths into the summary ("heat.mu_h", "friction.klu.analyses").
The rule for a value is found in this order:
    1. its exact path, list indices included ("heat.mu_h_window[0]");
    2. its path with list indices dropped ("events.list.stress_drop" covers the
       stress_drop of every event);
    3. the nearest enclosing field: a pattern "P.*" or an entry "P" for a container P
       applies to everything below P ("friction.*", "events.list"), the pattern winning
       over the plain entry at the same level. "P.*" does not cover P itself: with
       "friction.*": "ignore" a missing "friction" object is still a difference;
    4. "default".
Objects compare key by key over the union of their keys; a key present in one file and
missing in the other is a difference unless its rule is "ignore". Lists compare element
by element; their lengths must match. Entries that match no field in either file are
reported as notes on stderr (a likely typo), unless --quiet.
"""
import argparse
import json
import math
import sys

MISSING = object()


class UsageError(Exception):
    """Bad input file or tolerance file (exit code 2)."""


class Rule:
    __slots__ = ("kind", "abs", "rel", "source")

    def __init__(self, kind, abs_=None, rel=None, source="default"):
        self.kind, self.abs, self.rel, self.source = kind, abs_, rel, source

    def __repr__(self):
        if self.kind != "tol":
            return self.kind
        parts = []
        if self.abs is not None:
            parts.append(f"abs {self.abs:g}")
        if self.rel is not None:
            parts.append(f"rel {self.rel:g}")
        return ", ".join(parts)


def parse_rule(v, where):
    if v in ("exact", "ignore"):
        return Rule(v, source=where)
    if isinstance(v, dict):
        unknown = set(v) - {"abs", "rel"}
        if unknown:
            raise UsageError(f"{where}: unknown key(s) {sorted(unknown)} (allowed: abs, rel)")
        if not v:
            raise UsageError(f"{where}: empty rule; give abs and/or rel")
        vals = {}
        for k in ("abs", "rel"):
            if k in v:
                x = v[k]
                if (isinstance(x, bool) or not isinstance(x, (int, float)) or
                        not math.isfinite(x) or x < 0):
                    raise UsageError(f"{where}: {k} must be a finite number >= 0, got {x!r}")
                vals[k] = float(x)
        return Rule("tol", vals.get("abs"), vals.get("rel"), source=where)
    raise UsageError(f'{where}: a rule is "exact", "ignore" or {{"abs": a, "rel": r}}, '
                     f"got {json.dumps(v)}")


class Tolerances:
    def __init__(self, doc, name="TOLERANCES"):
        if not isinstance(doc, dict):
            raise UsageError(f"{name}: expected a JSON object")
        unknown = set(doc) - {"default", "fields", "description", "comment"}
        if unknown:
            raise UsageError(f"{name}: unknown top-level key(s) {sorted(unknown)} "
                             "(allowed: default, fields, description, comment)")
        self.default = parse_rule(doc.get("default", "exact"), f"{name}: default")
        fields = doc.get("fields", {})
        if not isinstance(fields, dict):
            raise UsageError(f"{name}: fields must be an object of path: rule")
        self.plain, self.wild = {}, {}
        for path, v in fields.items():
            where = f"{name}: fields[{json.dumps(path)}]"
            rule = parse_rule(v, where)
            rule.source = path
            if path.endswith(".*"):
                base = path[:-2]
                if not base or "*" in base:
                    raise UsageError(f"{where}: bad pattern; only a trailing '.*' is allowed")
                self.wild[base] = rule
            else:
                if not path or "*" in path:
                    raise UsageError(f"{where}: bad path; '*' is only allowed as a trailing '.*'")
                self.plain[path] = rule
        self.used = set()

    def rule_for(self, path, key):
        """The rule for the value at path (display path, with [i]) / key (indices dropped)."""
        for p in (path, key):
            if p in self.plain:
                self.used.add(p)
                return self.plain[p]
        parts = key.split(".")
        for i in range(len(parts) - 1, 0, -1):
            a = ".".join(parts[:i])
            if a in self.wild:
                self.used.add(a + ".*")
                return self.wild[a]
            if a in self.plain:
                self.used.add(a)
                return self.plain[a]
        return self.default

    def unused(self):
        names = list(self.plain) + [w + ".*" for w in self.wild]
        return [n for n in names if n not in self.used]


def _is_num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _type(v):
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "bool"
    if _is_num(v):
        return "number"
    if isinstance(v, str):
        return "string"
    if isinstance(v, list):
        return "list"
    if isinstance(v, dict):
        return "object"
    return type(v).__name__


def show(v, limit=80):
    if v is MISSING:
        return "(missing)"
    if isinstance(v, float):
        return repr(v)
    s = json.dumps(v, sort_keys=True)
    return s if len(s) <= limit else s[:limit - 3] + "..."


def _num_equal_exact(e, a):
    if isinstance(e, float) and isinstance(a, float) and math.isnan(e) and math.isnan(a):
        return True
    return e == a


def compare_numbers(e, a, rule):
    """(ok, diff, tol) for two numbers under a rule of kind exact or tol."""
    if _num_equal_exact(e, a):
        return True, 0.0, 0.0
    try:
        ef, af = float(e), float(a)
    except OverflowError:  # integers beyond float range that differ
        return False, math.inf, 0.0
    d = abs(ef - af)  # nan if either is nan, inf if either is infinite
    if rule.kind == "exact":
        return False, d, 0.0
    scale = max(abs(ef), abs(af))
    tol = max(rule.abs or 0.0, (rule.rel or 0.0) * scale if math.isfinite(scale) else 0.0)
    return (math.isfinite(d) and d <= tol), d, tol


class Comparison:
    def __init__(self, tolerances):
        self.tol = tolerances
        self.diffs = []       # lines
        self.compared = 0     # leaf values compared
        self.ignored = 0      # fields skipped by an ignore rule

    def walk(self, e, a, path="", key=""):
        if path:
            rule = self.tol.rule_for(path, key)
            if rule.kind == "ignore":
                self.ignored += 1
                return
        else:
            rule = self.tol.default
        where = path or "(top level)"
        if e is MISSING or a is MISSING:
            self.compared += 1
            self.diffs.append(f"{where}: expected {show(e)}, actual {show(a)} "
                              f"({'missing in actual' if a is MISSING else 'missing in expected'})")
            return
        if isinstance(e, dict) and isinstance(a, dict):
            for k in list(e) + [k for k in a if k not in e]:
                self.walk(e.get(k, MISSING), a.get(k, MISSING),
                          f"{path}.{k}" if path else k, f"{key}.{k}" if key else k)
            return
        if isinstance(e, list) and isinstance(a, list):
            if len(e) != len(a):
                self.compared += 1
                self.diffs.append(f"{where}: expected a list of {len(e)}, actual a list of "
                                  f"{len(a)} (length differs)")
                return
            for i, (x, y) in enumerate(zip(e, a)):
                self.walk(x, y, f"{path}[{i}]", key)
            return
        self.compared += 1
        if _is_num(e) and _is_num(a):
            ok, d, tol = compare_numbers(e, a, rule)
            if not ok:
                if rule.kind == "exact":
                    self.diffs.append(f"{where}: expected {show(e)}, actual {show(a)} "
                                      f"(|diff| {d:.3g}, exact)")
                else:
                    self.diffs.append(f"{where}: expected {show(e)}, actual {show(a)} "
                                      f"(|diff| {d:.3g} > tol {tol:.3g}; {rule!r})")
            return
        if _type(e) != _type(a):
            self.diffs.append(f"{where}: expected {show(e)} ({_type(e)}), actual {show(a)} "
                              f"({_type(a)}) (type differs)")
            return
        if e != a:
            self.diffs.append(f"{where}: expected {show(e)}, actual {show(a)} (exact)")


def load(path, what):
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except FileNotFoundError:
        raise UsageError(f"{what} {path}: no such file") from None
    except IsADirectoryError:
        raise UsageError(f"{what} {path}: is a directory") from None
    except (OSError, UnicodeDecodeError) as err:
        raise UsageError(f"{what} {path}: cannot read: {err}") from None
    except json.JSONDecodeError as err:
        raise UsageError(f"{what} {path}: not valid JSON: {err}") from None


def compare(expected, actual, tolerances):
    """Compares two parsed summaries; returns the Comparison (diffs, counts)."""
    c = Comparison(tolerances)
    c.walk(expected, actual)
    return c


# Two runs of the same scenario (any thread count, resumed or not) give the same bits: only
# what describes the invocation may differ.
SAME_SCENARIO = {
    "description": "built in: two runs of one scenario",
    "default": "exact",
    "fields": {
        "run.wall_seconds": "ignore",
        "run.particle_steps_per_second": "ignore",
        "run.threads": "ignore",
        "run.resumes": "ignore",
        "run.resumed_from_step": "ignore",
        "process.*": "ignore",
        "scenario.source": "ignore",
        "warnings": "ignore",
    },
}


def main(argv=None):
    ap = argparse.ArgumentParser(
        description="Compare two summary.json files field by field within tolerances "
                    "(exit 0 equal, 1 different, 2 error).",
        epilog="The tolerance-file format is described in this script's docstring.")
    ap.add_argument("expected", help="reference summary.json")
    ap.add_argument("actual", help="summary.json to check")
    ap.add_argument("tolerances", nargs="?",
                    help="tolerance file (JSON); without it, the built-in 'same scenario' rules: "
                         "everything exact except what describes the invocation (wall time, "
                         "rate, threads, resumes, the process section, the scenario's path)")
    ap.add_argument("--quiet", action="store_true", help="print only the verdict line")
    a = ap.parse_args(argv)
    try:
        tol = (Tolerances(load(a.tolerances, "TOLERANCES"), "TOLERANCES " + a.tolerances)
               if a.tolerances else Tolerances(SAME_SCENARIO, "the same-scenario rules"))
        exp = load(a.expected, "EXPECTED")
        act = load(a.actual, "ACTUAL")
        for v, what, p in ((exp, "EXPECTED", a.expected), (act, "ACTUAL", a.actual)):
            if not isinstance(v, dict):
                raise UsageError(f"{what} {p}: expected a JSON object (a summary.json)")
    except UsageError as err:
        print(f"compare_summaries.py: error: {err}", file=sys.stderr)
        return 2
    c = compare(exp, act, tol)
    if not a.quiet:
        for line in c.diffs:
            print(line)
        for n in tol.unused():
            print(f"compare_summaries.py: note: tolerance entry {json.dumps(n)} matched no field",
                  file=sys.stderr)
    if c.diffs:
        print(f"DIFFERENT: {len(c.diffs)} of {c.compared} compared fields differ "
              f"({c.ignored} ignored)")
        return 1
    print(f"EQUAL: {c.compared} fields equal within tolerance ({c.ignored} ignored)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
