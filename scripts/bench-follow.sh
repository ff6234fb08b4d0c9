#!/usr/bin/env bash
# The closed-loop benchmarks of issue #7, through the real processes (simulator + gateway +
# controller, release builds), printed as markdown tables:
#   - E1 in lock-step: wall time of the 60 s experiment (BENCH_E1_RUNS, default 5);
#   - the real-time fleet: N robots, one Follow each at 10 Hz, FLEET_SECONDS (default 20) s
#     per size, sizes FLEET_SIZES (default 100,250,500,750); stops at the first size whose
#     worst per-robot p99 loop-period error reaches 5 ms or whose Follows do not all arrive.
#
#   bash scripts/bench-follow.sh
#   FLEET_SIZES=500 FLEET_SECONDS=10 bash scripts/bench-follow.sh
#
# Timings are wall-clock on a shared machine: note the load average printed with each table.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
cargo build --release --bins -p rumbo-controller -p rumbo-gateway -p rumbo-simulator >&2
RUST_LOG=${RUST_LOG:-warn} cargo test --release -p rumbo-contract-tests --test e2e_fleet -- \
  --ignored --nocapture --test-threads 1 2>&1 | grep -E '^(\||E1 |Fleet|load average)'
