#!/usr/bin/env bash
# Installs the Debian 12 packages lsm needs (plus any given as arguments), only those missing
# (no network use otherwise).
set -euo pipefail
# -h/--help: this header, and nothing built, installed or run.
case "${1:-}" in -h | --help) sed -n '2,/^set -euo/{/^set -euo/d;s/^# \{0,1\}//;p}' "$0"; exit 0 ;; esac
pkgs=(build-essential cmake ninja-build pkg-config
      libeigen3-dev libsuitesparse-dev libhdf5-dev libyaml-cpp-dev nlohmann-json3-dev
      libgtest-dev libbenchmark-dev libcli11-dev libssl-dev
      python3 python3-numpy python3-h5py python3-matplotlib python3-jsonschema python3-meshio
      python3-scipy  # analysis/rate_state.py (rate-and-state fits)
      python3-dev pybind11-dev python3-pybind11 python3-pytest  # the Python module (python/)
      "$@")  # extra packages a caller needs (tools/fuzz.sh: clang)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "installing: ${missing[*]}" >&2
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
