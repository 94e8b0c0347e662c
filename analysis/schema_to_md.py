#!/usr/bin/python3
"""Generate docs/SCENARIO.md, the scenario reference, from schemas/scenario.schema.json.

The schema is the single source of truth for scenario fields (defaults, ranges, units, paper
equations, descriptions); this page only renders it, plus the fixed rules the loader applies
(runner/schema.cpp, runner/scenario.cpp). Standard library only.

    /usr/bin/python3 analysis/schema_to_md.py            # rewrite docs/SCENARIO.md
    /usr/bin/python3 analysis/schema_to_md.py --check    # exit 1 if docs/SCENARIO.md is stale
"""

import argparse
import json
import math
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
SCHEMA = ROOT / "schemas" / "scenario.schema.json"
OUTPUT = ROOT / "docs" / "SCENARIO.md"


def fmt_num(x):
    """Numbers as a reader would write them: 300, 0.1, 1e9, 0.816496580927726."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, (list, dict)):
        return json.dumps(x)
    if x.is_integer() and abs(x) < 1e6:
        return str(int(x))
    if x.is_integer():
        exp = int(math.log10(abs(x)))
        if x == 10.0 ** exp:
            return "1e%d" % exp
    return repr(x)


def fmt_value(v):
    if isinstance(v, str):
        return "`%s`" % v if v else '`""`'
    if isinstance(v, dict):
        return "{}" if not v else json.dumps(v)
    return "`%s`" % fmt_num(v)


def esc(text):
    """Table cells: no pipes, no newlines."""
    return text.replace("|", "\\|").replace("\n", " ")


def describe_range(s):
    parts = []
    if "exclusiveMinimum" in s:
        parts.append("> %s" % fmt_num(s["exclusiveMinimum"]))
    if "minimum" in s:
        parts.append("≥ %s" % fmt_num(s["minimum"]))
    if "exclusiveMaximum" in s:
        parts.append("< %s" % fmt_num(s["exclusiveMaximum"]))
    if "maximum" in s:
        parts.append("≤ %s" % fmt_num(s["maximum"]))
    return ", ".join(parts)


def describe_allowed(s):
    if "anyOf" in s:
        return "; or ".join(describe_allowed(alt) for alt in s["anyOf"])
    t = s.get("type")
    if "enum" in s:
        if len(s["enum"]) == 1:
            return "`%s`" % s["enum"][0]
        return "one of " + ", ".join("`%s`" % v for v in s["enum"])
    if t in ("number", "integer"):
        r = describe_range(s)
        return "%s %s" % (t, r) if r else t
    if t == "string":
        parts = []
        if "pattern" in s:
            parts.append("matches `%s`" % s["pattern"])
        if "minLength" in s or "maxLength" in s:
            parts.append("%s–%s characters" % (s.get("minLength", 0), s.get("maxLength", "∞")))
        return "string" + (", " + ", ".join(parts) if parts else "")
    if t == "boolean":
        return "`true` or `false`"
    return t or ""


def type_name(s):
    if "anyOf" in s:
        return " or ".join(type_name(alt) for alt in s["anyOf"])
    if "enum" in s:
        return "`%s`" % s["enum"][0] if len(s["enum"]) == 1 else "enum"
    return s.get("type", "")


def notes(s):
    out = []
    for key in ("x-minimum-note", "x-maximum-note", "x-pattern-note"):
        if key in s:
            out.append(s[key])
    for alt in s.get("anyOf", []):
        out.extend(notes(alt))
    return out


def leaf_row(name, s, required):
    desc = s.get("description", "")
    extra = notes(s)
    if extra:
        desc += " (Limits: " + "; ".join(extra) + ".)"
    if s.get("x-resume-safe"):
        desc += " **May change on resume.**"
    if s.get("x-params") is False:
        desc += " *Not passed to the core.*"
    default = "*required*" if required else (fmt_value(s["default"]) if "default" in s else "")
    cells = [
        "`%s`" % name,
        type_name(s),
        default,
        describe_allowed(s),
        s.get("x-unit", ""),
        s.get("x-equation", ""),
        desc,
    ]
    return "| " + " | ".join(esc(c) for c in cells) + " |"


TABLE_HEAD = [
    "| Key | Type | Default | Allowed | Unit | Paper | Description |",
    "|---|---|---|---|---|---|---|",
]


def is_section(s):
    return s.get("type") == "object"


def render_section(path, s, out):
    """One heading per object, a table of its leaves, then its sub-sections."""
    out.append("")
    out.append("## `%s`" % path if path else "## Top level")
    out.append("")
    if path:
        out.append(s.get("description", ""))
        out.append("")
    leaves = [(k, v) for k, v in s.get("properties", {}).items() if not is_section(v)]
    subs = [(k, v) for k, v in s.get("properties", {}).items() if is_section(v)]
    required = set(s.get("required", []))
    if leaves:
        out.extend(TABLE_HEAD)
        for k, v in leaves:
            out.append(leaf_row(k, v, k in required))
    if subs and not path:
        out.append("")
        out.append("Sections: " + ", ".join("[`%s`](#%s)" % (k, k) for k, _ in subs) + ".")
    for k, v in subs:
        render_section(k if not path else path + "." + k, v, out)


def defaults_yaml(s, indent=0):
    """The schema's defaults as YAML, for the 'every default spelt out' example."""
    lines = []
    pad = "  " * indent
    for k, v in s.get("properties", {}).items():
        if is_section(v):
            lines.append("%s%s:" % (pad, k))
            lines.extend(defaults_yaml(v, indent + 1))
        elif "default" in v:
            d = v["default"]
            val = json.dumps(d) if isinstance(d, str) and d == "" else (
                d if isinstance(d, str) else fmt_num(d))
            unit = v.get("x-unit")
            lines.append("%s%s: %s%s" % (pad, k, val, "  # " + unit if unit else ""))
        else:
            lines.append("%s%s: my-run  # required" % (pad, k))
    return lines


def collect(s, prefix, pred):
    found = []
    for k, v in s.get("properties", {}).items():
        p = prefix + "." + k if prefix else k
        if pred(v):
            found.append(p)
        if is_section(v):
            found.extend(collect(v, p, pred))
    return found


RULES = """\
## How a scenario is read

A scenario is one YAML document whose top level is a map. Every key is checked against the
schema: unknown keys, duplicate keys and values of the wrong type are errors, never ignored.

- **Types.** A quoted value is always a string. Numbers are plain decimal literals (`300`,
  `0.064`, `.5`, `2.7e3`); quoted numbers, hex/octal (`0x10`), `.nan`, `.inf` and values that
  overflow a double (`1e999`) are refused. Integers are plain digit strings: `64.5`, `64.0` and
  `1e3` are refused for an integer field. Booleans are `true`/`false` only (`yes`/`no`/`on`/`off`
  are refused). An empty value (`key:`), `~` or `null` is an error: leave the key out to get its
  default. A string field takes any scalar, so `name: 123` is the string `"123"`.
- **Not accepted:** explicit tags (`!!float 1`), keys that are not plain names, more than one
  document (`---`), tabs in indentation, NUL bytes, invalid UTF-8, control characters, nesting
  deeper than 32 levels, more than 100000 nodes after alias expansion, files over 4 MiB.
- **Checks beyond single fields:** the lattice (`nx * 2 * block_rows` particles) may not exceed
  16,777,216 particles.
- **Overrides:** `lsm-runner scenario.yaml --set material.mu=0.5 --set time.dt=0.05` replaces or
  adds one value before validation, with the same checks. The value is read as YAML
  (`--set material.r_break.block=unbreakable`, `--set 'geometry={nx: 16, block_rows: 8}'`);
  missing sections are created; a later `--set` of the same key wins. A key path that is not in
  the schema is an error with a suggestion.
- **Errors** read `<file>:<line>:<column>: <key.path>: <message>`, with a 1-based line and byte
  column; the key path is left out when no key applies. A value is reported where it starts; a
  map, a list or an empty value where its key is; a missing required key at its parent map.
  Problems with the file as a whole (missing, a directory, unreadable, too large, empty) are at
  `0:0`. Errors in an override name the override as the file and count columns inside its
  text, e.g.

      scenarios/e1.yaml:7:7: material.mu: must be >= 0, got -0.1
      --set material.mux=1:1:10: material.mux: unknown key 'mux'; did you mean 'mu'?

- **Identity:** the runner hashes the resolved document (the file with every default filled in
  and every `--set` applied, as compact JSON with sorted keys) with SHA-256; two scenarios that
  differ only in layout, comments or spelt-out defaults have the same hash.
"""


def render(schema):
    out = [
        "# Scenario reference",
        "",
        "<!-- Generated from schemas/scenario.schema.json by analysis/schema_to_md.py."
        " Do not edit by hand. -->",
        "*This page is generated from `schemas/scenario.schema.json`. Do not edit it; change the"
        " schema and regenerate with `/usr/bin/python3 analysis/schema_to_md.py`"
        " (`--check` tells whether it is up to date).*",
        "",
        schema.get("description", ""),
        "",
        "Smallest valid scenario:",
        "",
        "```yaml",
        "name: my-run",
        "```",
        "",
        RULES,
    ]
    out.append("## Every field with its default")
    out.append("")
    out.append("```yaml")
    out.extend(defaults_yaml(schema))
    out.append("```")
    resume = collect(schema, "", lambda v: v.get("x-resume-safe") is True)
    out.append("")
    out.append("When a run resumes from a checkpoint, the scenario must resolve to the same"
               " document except for these fields: " +
               ", ".join("`%s`" % p for p in resume) + ".")
    render_section("", schema, out)
    out.append("")
    out.append("## Schema annotations")
    out.append("")
    out.append("Besides standard JSON Schema (draft 2020-12) keywords the schema uses: `x-unit`"
               " (unit of a number), `x-equation` (equation of Place & Mora 1999),"
               " `x-resume-safe` (may differ on resume), `x-params: false` (kept in the resolved"
               " document but not passed to the core), and `x-minimum-note`, `x-maximum-note`,"
               " `x-pattern-note` (why a bound or pattern exists; appended to error messages).")
    return "\n".join(out).rstrip() + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if the page is out of date")
    ap.add_argument("--schema", type=pathlib.Path, default=SCHEMA)
    ap.add_argument("--output", type=pathlib.Path, default=OUTPUT)
    args = ap.parse_args()
    text = render(json.loads(args.schema.read_text(encoding="utf-8")))
    if args.check:
        current = args.output.read_text(encoding="utf-8") if args.output.exists() else ""
        if current != text:
            print("%s is out of date; run /usr/bin/python3 analysis/schema_to_md.py" % args.output,
                  file=sys.stderr)
            return 1
        return 0
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
