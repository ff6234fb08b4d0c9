#!/usr/bin/env python3
"""Plans the thesis's map (scenarios/maps/thesis.json) and prints the path.

    python clients/python/examples/plan_thesis.py                  # starts a planner
    python clients/python/examples/plan_thesis.py --address 127.0.0.1:50051

Without --address it starts rumbo-planner from $RUMBO_BIN_DIR (default: this checkout's
target/debug) on an ephemeral port, and stops it at the end.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from pathlib import Path

import rumbo

REPO = Path(__file__).resolve().parents[3]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--address", help="host:port of a running rumbo-planner")
    parser.add_argument("--map", type=Path, default=REPO / "scenarios" / "maps" / "thesis.json",
                        help="a benchmark map (JSON); default: the thesis's")  # fmt: skip
    parser.add_argument("--radius", type=float, default=0.0, help="robot radius (m); 0: a point")
    parser.add_argument("--algorithm", default="a_star", choices=["a_star", "dijkstra"])
    args = parser.parse_args()

    bench = rumbo.load_bench_map(args.map)
    if bench.start is None or bench.goal is None:
        parser.error(f"{args.map} has no start or goal")

    with contextlib.ExitStack() as stack:
        address = args.address
        if address is None:
            server = stack.enter_context(
                rumbo.start_server("rumbo-planner", bin_dir=_repo_bin_dir())
            )
            address = server.address
            print(f"started rumbo-planner at {address}", file=sys.stderr)
        planner = stack.enter_context(rumbo.Planner(address, timeout=10.0))
        try:
            result = planner.plan(
                bench.map, bench.start, bench.goal,
                footprint=rumbo.Footprint(radius=args.radius) if args.radius else None,
                algorithm=args.algorithm,
            )  # fmt: skip
        except rumbo.RumboError as e:
            print(f"plan failed: {e}", file=sys.stderr)
            return 1

    if not result.found:
        print(f"no path: {result.reason}")
        return 2
    print(f"{bench.map.id}: {result.outcome}, length {result.length:.6f} m, "
          f"{len(result.path)} waypoints")  # fmt: skip
    for x, y in result.path:
        print(f"  ({x:.3f}, {y:.3f})")
    s = result.stats
    print(f"graph {s.nodes} nodes / {s.edges} edges, expanded {s.expanded}, "
          f"build {s.build_time * 1e3:.2f} ms, search {s.search_time * 1e3:.2f} ms")  # fmt: skip
    return 0


def _repo_bin_dir() -> Path | None:
    """$RUMBO_BIN_DIR if set (None: start_server reads it), else the checkout's target/debug."""
    d = REPO / "target" / "debug"
    return d if d.is_dir() and not os.environ.get("RUMBO_BIN_DIR") else None


if __name__ == "__main__":
    sys.exit(main())
