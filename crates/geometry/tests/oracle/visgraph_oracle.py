"""Test-only oracle: shortest-path lengths from pyvisgraph 0.2.1 and extremitypathfinder 2.7.2.

Reads a JSON file (argv[1]) of the form
  {"maps": [{"name": str, "bounds": [x0, y0, x1, y1], "obstacles": [[[x, y], ...], ...],
             "queries": [[[sx, sy], [gx, gy]], ...]}, ...]}
(obstacles simple and counter-clockwise, convex or not) and writes to stdout
  {"results": [{"name": str, "pyvisgraph": [len, ...], "extremitypathfinder": [len, ...]}, ...]}
A length is null when the library found no path.
"""
import json
import math
import sys

import pyvisgraph as vg
from extremitypathfinder import PolygonEnvironment


def polyline_length(points):
    return sum(math.dist(a, b) for a, b in zip(points, points[1:]))


def run(m):
    polys = [[vg.Point(x, y) for x, y in o] for o in m["obstacles"]]
    g = vg.VisGraph()
    g.build(polys, workers=1, status=False)
    pv = []
    for (s, t) in m["queries"]:
        path = g.shortest_path(vg.Point(*s), vg.Point(*t))
        pv.append(polyline_length([(p.x, p.y) for p in path]) if path else None)

    x0, y0, x1, y1 = m["bounds"]
    env = PolygonEnvironment()
    boundary = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    holes = [list(reversed([tuple(p) for p in o])) for o in m["obstacles"]]
    env.store(boundary, holes, validate=False)
    ep = []
    for (s, t) in m["queries"]:
        path, length = env.find_shortest_path(tuple(s), tuple(t))
        ep.append(None if length is None or not path else float(length))
    return {"name": m["name"], "pyvisgraph": pv, "extremitypathfinder": ep}


def main():
    with open(sys.argv[1]) as f:
        data = json.load(f)
    json.dump({"results": [run(m) for m in data["maps"]]}, sys.stdout)


if __name__ == "__main__":
    main()
