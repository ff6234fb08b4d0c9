#!/usr/bin/env bash
# Creates (once) the test-only Python environment with the independent oracles that the
# Rust tests compare against: SciPy (splines, ODEs), Shapely (geometry) and the peer
# visibility-graph libraries. Prints the interpreter's path on stdout.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
venv="${RUMBO_ORACLE_VENV:-$root/target/oracle-venv}"
stamp="$venv/.rumbo-oracle-v1"
if [ ! -f "$stamp" ]; then
  python3 -m venv "$venv" >&2
  "$venv/bin/pip" install --quiet --disable-pip-version-check \
    numpy==1.26.4 scipy==1.13.1 shapely==2.2.0 networkx==3.6.1 \
    pyvisgraph==0.2.1 tqdm extremitypathfinder==2.7.2 >&2
  touch "$stamp"
fi
echo "$venv/bin/python"
