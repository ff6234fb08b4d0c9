#!/usr/bin/env bash
# The test command of rumbo (README.md): lints the protobuf contract, builds every binary
# (the contract tests start them), prepares the test-only Python oracles, and runs every
# test of the workspace.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

echo "== proto: buf lint and buf format"
if [ ! -x node_modules/.bin/buf ]; then
  npm ci --no-audit --no-fund --loglevel=error
fi
(cd proto && ../node_modules/.bin/buf lint && ../node_modules/.bin/buf format --diff --exit-code)

echo "== oracles: test-only Python environment"
RUMBO_PYTHON=$(bash scripts/oracle-venv.sh)
export RUMBO_PYTHON

# The shared map store's tests (tests/map_store.rs) start a real etcd: Debian's package.
if ! command -v etcd >/dev/null && [ -z "${RUMBO_ETCD:-}" ]; then
  echo "== etcd: installing Debian's etcd-server (tests/map_store.rs)"
  sudo=""
  [ "$(id -u)" = 0 ] || sudo="sudo"
  $sudo apt-get install -y -qq --no-install-recommends etcd-server >/dev/null 2>&1 ||
    { $sudo apt-get update -qq >/dev/null && $sudo apt-get install -y -qq --no-install-recommends etcd-server >/dev/null; }
fi

echo "== build"
cargo build --workspace --bins --locked

# After the build, so that every rendered configuration is also started with the real
# binaries.
echo "== deploy: kustomize render, Kubernetes schemas, compose, systemd units"
bash scripts/validate-deploy.sh

# --- Python client (clients/python, issue #8): builds the package from proto/ in a venv
# under target/, and runs its pytest suite against the binaries just built.
echo "== python client: install and test"
bash clients/python/run-tests.sh -q
# --- end of the Python client step

# --- Fuzzing smoke (issue #9): every fuzz target replays its corpus and fuzzes 20 s.
echo "== fuzz: smoke"
bash scripts/fuzz.sh smoke
# --- end of the fuzzing smoke

echo "== lints: clippy"
cargo clippy --workspace --all-targets --locked -- -D warnings

# The domain crates name no transport: none of them may depend on tonic, prost or tokio.
echo "== lints: domain crates free of transport"
for crate in rumbo-math rumbo-geometry rumbo-curve rumbo-robot rumbo-pilot rumbo-gridmap; do
  if cargo tree --locked -p "$crate" -e normal --prefix none | grep -E '^(tonic|prost|tokio)'; then
    echo "$crate depends on a transport crate (above)" >&2
    exit 1
  fi
done

echo "== test"
# --no-fail-fast: one failing test binary does not hide what the others would say.
cargo test --workspace --locked --no-fail-fast "$@"
