#!/usr/bin/env bash
# The planner benchmark of issue #3: rumbo (in-process and over gRPC) against
# extremitypathfinder 2.7.2 and pyvisgraph 0.2.1, measured in the same run on scenarios/maps/.
#
#   bash scripts/bench-planner.sh                       # all maps, peers capped at 60 s (~6 min)
#   bash scripts/bench-planner.sh --peers small         # peers on all maps but random_1000 (~4 min)
#   bash scripts/bench-planner.sh --peers none          # rumbo only (< 1 min)
#   bash scripts/bench-planner.sh --peer-cap 600        # random_1000 peers too (~20 min)
#   bash scripts/bench-planner.sh --only thesis,random_200 --planner 127.0.0.1:50051
#
# Any argument is passed on to `rumbo-bench planner` (see `target/release/rumbo-bench planner --help`).
# Builds release binaries, prepares the test-only Python venv (scripts/oracle-venv.sh), runs the
# benchmark (which starts its own release rumbo-planner on 127.0.0.1:0 unless --planner ADDR),
# prints the markdown table and writes:
#   target/bench/planner.md    the tables, the target checks and the command
#   target/bench/planner.json  every raw sample (override with --json FILE)
# Timings are wall-clock on a shared machine: note the load average printed with the table.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
cargo build --release -p rumbo-planner -p rumbo-bench >&2
python=$(bash scripts/oracle-venv.sh)
out="$root/target/bench"
mkdir -p "$out"
cmd=(target/release/rumbo-bench planner --python "$python" --json "$out/planner.json" "$@")
echo "running: ${cmd[*]}" >&2
{
  echo "command: ${cmd[*]}"
  echo
  "${cmd[@]}"
} | tee "$out/planner.md"
echo "tables: $out/planner.md; raw numbers: the --json file named above (default $out/planner.json)" >&2
