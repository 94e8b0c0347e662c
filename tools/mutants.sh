#!/usr/bin/env bash
# Mutation testing (issue 22): applies each one-line mutant of tests/mutants.txt to a private
# copy of the sources (build-mutants/), rebuilds incrementally, runs the unit and CLI tiers
# without the goldens and reports which mutants survived. Long: not part of tools/test.sh or CI.
#   tools/mutants.sh                       # every mutant, one core
#   tools/mutants.sh --only cundall-ks,heat-scale --jobs 2
#   tools/mutants.sh --unit-only           # the unit tier alone (faster, weaker)
# Options and outcomes: tools/mutants.py --help. Report: build-mutants/report.md.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
exec /usr/bin/python3 "$root/tools/mutants.py" "$@"
