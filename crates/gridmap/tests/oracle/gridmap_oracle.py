"""Shapely oracle of rumbo-gridmap (tests/shapely_oracle.rs): reads a JSON file of cases,
prints a JSON list of answers.

"cover" cases: cells (grid frame runs [x0, x1, y], placed here from the grid's origin,
yaw and resolution, independently of the crate's transform) and the imported obstacles
(map frame). Answers: the area of the cells outside the union of the obstacles, the
obstacles that Shapely finds invalid or with holes, and the measured outward offset: the
largest distance from a point of the obstacles to the nearest cell, over the obstacles'
boundaries sampled every resolution / 10 and a lattice of step resolution / 6 inside
the obstacles but outside the cells.

"contains" cases: polygons "inner" and "outer" (map frame). Answer: the area of the
union of inner outside the union of outer.
"""
import json
import math
import sys

import numpy as np
import shapely
from shapely.geometry import Polygon, box
from shapely.ops import unary_union


def cells_union(case):
    res = case["resolution"]
    ox, oy, yaw = case["origin"]
    c, s = math.cos(yaw), math.sin(yaw)

    def to_map(x, y):
        x, y = x * res, y * res
        return (ox + c * x - s * y, oy + s * x + c * y)

    boxes = []
    for x0, x1, y in case["runs"]:
        boxes.append(Polygon([to_map(x0, y), to_map(x1, y), to_map(x1, y + 1), to_map(x0, y + 1)]))
    return unary_union(boxes)


def cover(case):
    cells = cells_union(case)
    polys = [Polygon(p) for p in case["obstacles"]]
    invalid = [k for k, p in enumerate(polys) if not p.is_valid or len(p.interiors) > 0 or not p.exterior.is_simple]
    obstacles = unary_union(polys)
    uncovered = cells.difference(obstacles).area
    res = case["resolution"]
    # Boundary samples.
    boundary = shapely.segmentize(obstacles.boundary, res / 10.0)
    pts = shapely.get_coordinates(boundary)
    # Lattice samples inside the obstacles, outside the cells, per part (each part's box).
    extra = obstacles.difference(cells)
    step = res / 6.0
    samples = [pts]
    for part in shapely.get_parts(extra):
        if part.area < 1e-12:
            continue
        x0, y0, x1, y1 = part.bounds
        gx, gy = np.meshgrid(np.arange(x0, x1 + step, step), np.arange(y0, y1 + step, step))
        lattice = shapely.points(gx.ravel(), gy.ravel())
        shapely.prepare(part)
        inside = shapely.contains(part, lattice)
        samples.append(shapely.get_coordinates(lattice[inside]))
    pts = np.vstack(samples)
    shapely.prepare(cells)
    d = shapely.distance(shapely.points(pts), cells)
    return {
        "name": case["name"],
        "uncovered_area": uncovered,
        "invalid": invalid,
        "offset": float(np.max(d)) if len(d) else 0.0,
        "cells_area": cells.area,
    }


def contains(case):
    inner = unary_union([Polygon(p) for p in case["inner"]])
    outer = unary_union([Polygon(p) for p in case["outer"]])
    return {"name": case["name"], "outside_area": inner.difference(outer).area, "inner_area": inner.area}


def main():
    with open(sys.argv[1]) as f:
        cases = json.load(f)
    out = []
    for case in cases:
        out.append(cover(case) if case["kind"] == "cover" else contains(case))
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
