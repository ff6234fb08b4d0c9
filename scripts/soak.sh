#!/usr/bin/env bash
# The one-hour soak of issue #9 (tests/soak.rs), release build: the five services run
# E1 + E2 + E3 every 5 s for an hour while their memory is sampled every minute.
#   bash scripts/soak.sh
#   SOAK_SECONDS=600 bash scripts/soak.sh     # a shorter one
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
cargo build --release --bins >&2
RUST_LOG=${RUST_LOG:-warn} cargo test --release -p rumbo-contract-tests --test soak -- \
  --ignored --nocapture --test-threads 1 2>&1 | grep -E '^(\||Soak|[0-9]+ (rounds|of)|round [0-9]+)|panicked|assert'
