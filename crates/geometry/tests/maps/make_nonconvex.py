"""Writes nonconvex_25.json: a 40 m × 40 m map of 25 disjoint obstacles, most of them
non-convex (L-shapes, U-shapes, T-shapes, stars, a few convex ones), for the point-robot
oracle tests (live_oracle.rs) and the Shapely growth checks (shapely_growth.rs).

Deterministic: Python's standard library only, random.Random(16). Each obstacle sits in
its own 8 m × 8 m cell (scaled to fit a disc of radius 3 m about the cell's centre, so
two obstacles are at least 2 m apart), rotated by a random
angle, vertices rounded to 1e-4 m and counter-clockwise. Regenerate with
    python3 crates/geometry/tests/maps/make_nonconvex.py
from the repository root (the file it writes must not change).
"""
import json
import math
import os
import random

SIDE = 40.0
CELL = 8.0


def l_shape(rng):
    a, b = rng.uniform(0.8, 1.6), rng.uniform(0.8, 1.6)
    return [(-2, -2), (2, -2), (2, -2 + a), (-2 + b, -2 + a), (-2 + b, 2), (-2, 2)]


def u_shape(rng):
    w, d = rng.uniform(0.6, 1.0), rng.uniform(1.5, 3.0)
    return [(-2, -2), (2, -2), (2, 2), (2 - w, 2), (2 - w, 2 - d), (-2 + w, 2 - d), (-2 + w, 2), (-2, 2)]


def t_shape(rng):
    s, h = rng.uniform(0.4, 0.8), rng.uniform(0.8, 1.4)
    return [(-s, -2), (s, -2), (s, 2 - h), (2, 2 - h), (2, 2), (-2, 2), (-2, 2 - h), (-s, 2 - h)]


def star(rng):
    k = rng.randint(5, 8)
    r_in = rng.uniform(0.8, 1.3)
    return [((2.0 if i % 2 == 0 else r_in) * math.cos(i * math.pi / k),
             (2.0 if i % 2 == 0 else r_in) * math.sin(i * math.pi / k)) for i in range(2 * k)]


def convex(rng):
    k = rng.randint(3, 7)
    return [(2.0 * math.cos(2 * math.pi * (i + rng.uniform(0, 0.5)) / k),
             2.0 * math.sin(2 * math.pi * (i + rng.uniform(0, 0.5)) / k)) for i in range(k)]


def area(pts):
    return 0.5 * sum(p[0] * q[1] - q[0] * p[1] for p, q in zip(pts, pts[1:] + pts[:1]))


def main():
    rng = random.Random(16)
    shapes = [l_shape, u_shape, t_shape, star, convex]
    obstacles = []
    for i in range(5):
        for j in range(5):
            make = shapes[(i * 5 + j) % 5] if rng.random() < 0.8 else rng.choice(shapes)
            pts = make(rng)
            reach = max(math.hypot(x, y) for x, y in pts)
            scale = 3.0 / reach * rng.uniform(0.7, 1.0)
            t = rng.uniform(0, 2 * math.pi)
            cx, cy = (i + 0.5) * CELL, (j + 0.5) * CELL
            out = []
            for x, y in pts:
                x, y = x * scale, y * scale
                out.append((round(cx + x * math.cos(t) - y * math.sin(t), 4),
                            round(cy + x * math.sin(t) + y * math.cos(t), 4)))
            if area(out) < 0:
                out.reverse()
            obstacles.append([list(p) for p in out])
    data = {"bounds": [0.0, 0.0, SIDE, SIDE], "obstacles": obstacles, "start": [0.5, 0.5], "goal": [39.5, 39.5]}
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "nonconvex_25.json")
    with open(path, "w") as f:
        json.dump(data, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
