#!/usr/bin/env bash
# Deliberately updates the golden summaries: first shows every difference, then asks.
set -euo pipefail
# -h/--help: this header, and nothing built, installed or run.
case "${1:-}" in -h | --help) sed -n '2,/^set -euo/{/^set -euo/d;s/^# \{0,1\}//;p}' "$0"; exit 0 ;; esac
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/tools/build.sh"
if /usr/bin/python3 "$root/tests/golden/run_goldens.py" "$root/build/lsm-runner" "$root" --update; then
  echo "goldens already match"; exit 0
fi
read -r -p "Accept the differences above as the new goldens? [y/N] " ok
[ "$ok" = "y" ] || { echo "goldens unchanged"; exit 1; }
/usr/bin/python3 "$root/tests/golden/run_goldens.py" "$root/build/lsm-runner" "$root" --update --yes
