#!/usr/bin/env bash
# Installs the Python client (clients/python, stubs generated from proto/ at build time)
# into a venv under target/ and runs its pytest suite against the server binaries of
# target/debug (build them first: cargo build --workspace --bins). Used by scripts/test.sh.
#
#   RUMBO_PYCLIENT_VENV  the venv (default target/python-client-venv)
#   RUMBO_BIN_DIR        where the binaries are (default ${CARGO_TARGET_DIR:-target}/debug)
#   extra arguments go to pytest
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
venv="${RUMBO_PYCLIENT_VENV:-$root/target/python-client-venv}"
export RUMBO_BIN_DIR="${RUMBO_BIN_DIR:-${CARGO_TARGET_DIR:-$root/target}/debug}"

# A new venv whenever the declared dependencies change; otherwise reuse it.
stamp="$venv/.rumbo-pyclient-$(sha256sum "$here/pyproject.toml" | cut -c1-16)"
if [ ! -f "$stamp" ]; then
  rm -rf "$venv"
  python3 -m venv "$venv"
fi
pip=("$venv/bin/pip" --quiet --disable-pip-version-check)
# pip always rebuilds and reinstalls a local directory (so changed protos are picked up),
# in an isolated build environment, exactly as `pip install ./clients/python` does on a
# fresh machine; dependencies already in the venv are kept.
rm -rf "$here/build"
"${pip[@]}" install "$here[test]"
touch "$stamp"

cd "$here"
set +e
"$venv/bin/python" -m pytest -p no:cacheprovider "$@"
status=$?
set -e
if [ "$status" -eq 5 ]; then
  echo "clients/python: pytest collected no tests" >&2
  exit 1
fi
exit "$status"
