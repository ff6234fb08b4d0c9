"""Test-only oracle: footprint growth and convex decomposition measured with Shapely 2.2.

Reads a JSON file (argv[1]):
  {"growth": [{"name": str,
               "footprint": {"kind": "disc", "radius": r, "max_error": e}
                          | {"kind": "polygon", "vertices": [[x, y], ...]},
               "obstacles": [[[x, y], ...], ...],          # the workspace obstacles
               "grown": [[[[x, y], ...], ...], ...]}, ...],  # the crate's parts per obstacle
   "decomposition": [{"polygon": [[x, y], ...], "parts": [[[x, y], ...], ...]}, ...]}
and writes to stdout
  {"growth": [{"name", "sides": n or null, "obstacles": [{"reference_area", "crate_area",
               "symmetric_difference", "inner_outside", "crate_outside"}, ...]}, ...],
   "decomposition": [{"area", "union_area", "symmetric_difference", "max_overlap",
                      "max_convexity_defect", "invalid_parts"}, ...]}

The reference growth does not use the crate's decomposition: each obstacle P is cut by
Shapely's constrained Delaunay triangulation, and P ⊕ (−R) is the union over its triangles
T of the convex hull of the pairwise vertex sums t − r (a Minkowski sum of convex sets is
the hull of the pairwise sums). For a disc the footprint R is rebuilt here from the rule
the crate documents (minkowski.rs): the regular n-gon circumscribing the circle of radius
ρ, edge midpoints at angles 2πk/n, with n the smallest multiple of 4, at least 8, such that
ρ(1/cos(π/n) − 1) ≤ min(max_error, ρ/100). Independently of that polygon, the disc's
growth must contain Shapely's buffer of P by ρ (vertices on the true circle:
`inner_outside` is the area of the buffer outside the crate's growth) and lie inside the
buffer by ρ/cos(π/n) enlarged so the buffer's chords clear that circle (`crate_outside`).
"""
import json
import math
import sys

import shapely
from shapely.geometry import MultiPoint, Polygon

QUAD_SEGS = 64


def circle_sides(rho, max_error):
    eps = min(max_error, 0.01 * rho)
    n = 8
    while rho * (1.0 / math.cos(math.pi / n) - 1.0) > eps:
        n += 4
    return n


def circumscribed(rho, n):
    rc = rho / math.cos(math.pi / n)
    return [(rc * math.cos((k + 0.5) * 2 * math.pi / n), rc * math.sin((k + 0.5) * 2 * math.pi / n))
            for k in range(n)]


def grow(obstacle, reflected):
    tris = shapely.constrained_delaunay_triangles(Polygon(obstacle))
    hulls = []
    for t in shapely.get_parts(tris):
        pts = list(t.exterior.coords)[:-1]
        hulls.append(MultiPoint([(x + u, y + v) for (x, y) in pts for (u, v) in reflected]).convex_hull)
    return shapely.union_all(hulls)


def growth(case):
    fp = case["footprint"]
    sides = None
    if fp["kind"] == "disc":
        rho = fp["radius"]
        sides = circle_sides(rho, fp["max_error"])
        region = circumscribed(rho, sides)
    else:
        region = [tuple(p) for p in fp["vertices"]]
    reflected = [(-x, -y) for (x, y) in region]
    out = []
    for obstacle, parts in zip(case["obstacles"], case["grown"]):
        reference = grow(obstacle, reflected)
        ours = shapely.union_all([Polygon(p) for p in parts])
        row = {
            "reference_area": reference.area,
            "crate_area": ours.area,
            "symmetric_difference": reference.symmetric_difference(ours).area,
            "inner_outside": None,
            "crate_outside": None,
        }
        if sides is not None:
            p = Polygon(obstacle)
            inner = p.buffer(rho, quad_segs=QUAD_SEGS)
            outer_r = rho / math.cos(math.pi / sides) / math.cos(math.pi / (4 * QUAD_SEGS)) * (1 + 1e-9)
            outer = p.buffer(outer_r, quad_segs=QUAD_SEGS)
            row["inner_outside"] = inner.difference(ours).area
            row["crate_outside"] = ours.difference(outer).area
        out.append(row)
    return {"name": case["name"], "sides": sides, "obstacles": out}


def decomposition(case):
    poly = Polygon(case["polygon"])
    parts = [Polygon(p) for p in case["parts"]]
    union = shapely.union_all(parts)
    overlap = 0.0
    for i in range(len(parts)):
        for j in range(i + 1, len(parts)):
            overlap = max(overlap, parts[i].intersection(parts[j]).area)
    return {
        "area": poly.area,
        "union_area": union.area,
        "symmetric_difference": poly.symmetric_difference(union).area,
        "max_overlap": overlap,
        "max_convexity_defect": max(p.convex_hull.area - p.area for p in parts),
        "invalid_parts": sum(1 for p in parts if not p.is_valid or p.area <= 0.0),
    }


def main():
    with open(sys.argv[1]) as f:
        data = json.load(f)
    json.dump({
        "growth": [growth(c) for c in data.get("growth", [])],
        "decomposition": [decomposition(c) for c in data.get("decomposition", [])],
    }, sys.stdout)


if __name__ == "__main__":
    main()
