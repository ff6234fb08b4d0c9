#!/usr/bin/env python3
"""One peer measurement for `rumbo-bench planner`: build + start->goal query of one
Python visibility-graph library on one map, printed as a `RESULT {json}` line.

    python -B peer_plan.py --lib extremitypathfinder --map scenarios/maps/random_200.json \
        --warmup scenarios/maps/thesis.json --cap 60

Measured exactly as the peer baseline's bench_peers.py (clients/bench/baseline/, numbers
and method in docs/benchmarks.md) measures its "build s" and
"first query ms" columns, with the build and the first query timed together:

* pyvisgraph 0.2.1: `VisGraph().build(polys, workers=1, status=False)` on fresh
  `Point` lists, then `shortest_path(start, goal)`; the length is the sum of the
  Euclidean lengths of the returned polyline.
* extremitypathfinder 2.7.2: `PolygonEnvironment().store(boundary_ccw, holes_cw,
  validate=False)` (store() calls prepare() itself in 2.7.2), then
  `find_shortest_path(start, goal)`; the length is the library's own.

Before timing, the process builds and queries the warm-up map (imports and first
calls stay out of the numbers). One sample is build + first query on a fresh
graph; when the first sample takes less than --repeat-below seconds, up to
--samples samples are taken and the caller reports their median. A sample that
runs past --cap seconds is stopped with SIGALRM and the result is
`"status": "timeout"`. The caller starts one process per (map, library), runs them
one at a time, and pins BLAS/OMP threads to 1.
"""
import argparse
import gc
import json
import math
import signal
import statistics
import sys
import time


def path_length(path):
    return sum(math.dist(a, b) for a, b in zip(path[:-1], path[1:]))


class PyVisGraph:
    name = "pyvisgraph"

    def __init__(self):
        import pyvisgraph

        self.pvg = pyvisgraph
        self.vg = None

    def prepare_input(self, m):
        # VisGraph.build mutates its input: every build gets fresh Points.
        point = self.pvg.Point
        return [[point(x, y) for x, y in ob] for ob in m["obstacles"]]

    def build(self, inp):
        vg = self.pvg.VisGraph()
        vg.build(inp, workers=1, status=False)
        self.vg = vg

    def query(self, s, g):
        point = self.pvg.Point
        try:
            path = self.vg.shortest_path(point(*s), point(*g))
        except KeyError:  # pyvisgraph's way of saying "no path"
            return None, None
        coords = [(p.x, p.y) for p in path]
        return coords, path_length(coords)

    def stats(self):
        return {
            "graph_nodes": len(self.vg.visgraph.get_points()),
            "graph_edges": len(self.vg.visgraph.get_edges()),
        }


class Extremity:
    name = "extremitypathfinder"

    def __init__(self):
        from extremitypathfinder import PolygonEnvironment

        self.environment = PolygonEnvironment
        self.env = None

    def prepare_input(self, m):
        xmin, ymin, xmax, ymax = m["bounds"]
        boundary = [(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)]  # CCW
        holes = [[tuple(p) for p in reversed(ob)] for ob in m["obstacles"]]  # CW
        return boundary, holes

    def build(self, inp):
        boundary, holes = inp
        env = self.environment()
        env.store(boundary, holes, validate=False)  # includes prepare() in 2.7.2
        if not env.prepared:
            env.prepare()
        self.env = env

    def query(self, s, g):
        path, length = self.env.find_shortest_path(tuple(s), tuple(g))
        if length is None:
            return None, None
        return [tuple(map(float, p)) for p in path], float(length)

    def stats(self):
        return {
            "graph_nodes": self.env.graph.number_of_nodes(),
            "graph_edges": self.env.graph.number_of_edges(),
        }


LIBS = {"pyvisgraph": PyVisGraph, "extremitypathfinder": Extremity}


class Cap(Exception):
    pass


def _alarm(signum, frame):
    raise Cap()


def load(path):
    with open(path) as f:
        return json.load(f)


def measure(lib, m, warm, cap, samples, repeat_below):
    ad = LIBS[lib]()
    inp = ad.prepare_input(warm)
    ad.build(inp)
    ad.query(warm["start"], warm["goal"])

    res = {"lib": lib, "status": "ok", "cap_s": cap, "samples": []}
    signal.signal(signal.SIGALRM, _alarm)
    for _ in range(samples):
        inp = ad.prepare_input(m)
        gc.collect()
        signal.setitimer(signal.ITIMER_REAL, cap)
        try:
            t0 = time.perf_counter()
            ad.build(inp)
            t1 = time.perf_counter()
            path, length = ad.query(m["start"], m["goal"])
            t2 = time.perf_counter()
        except Cap:
            if not res["samples"]:
                res["status"] = "timeout"
                res["note"] = f"build + query exceeded {cap:g} s"
                return res
            break  # keep the samples already taken
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        res["samples"].append({"build_s": t1 - t0, "query_s": t2 - t1, "total_s": t2 - t0})
        res["path_length"] = length
        res["path"] = path
        if t2 - t0 >= repeat_below:
            break
    res["total_s"] = statistics.median(s["total_s"] for s in res["samples"])
    res["build_s"] = statistics.median(s["build_s"] for s in res["samples"])
    res["query_s"] = statistics.median(s["query_s"] for s in res["samples"])
    res.update(ad.stats())
    return res


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--lib", required=True, choices=sorted(LIBS))
    ap.add_argument("--map", required=True, help="map JSON file")
    ap.add_argument("--warmup", required=True, help="small map JSON file built and queried before timing")
    ap.add_argument("--cap", type=float, default=60.0, help="seconds one build + query may take")
    ap.add_argument("--samples", type=int, default=3, help="most samples taken")
    ap.add_argument("--repeat-below", type=float, default=10.0,
                    help="take more samples only while one takes less than this (s)")
    args = ap.parse_args()
    res = measure(args.lib, load(args.map), load(args.warmup), args.cap, args.samples, args.repeat_below)
    sys.stdout.write("RESULT " + json.dumps(res) + "\n")


if __name__ == "__main__":
    main()
