"""Oracle for rumbo's time-optimal timing: for each case, the geometric spline (cubic pieces
in a parameter u) and the limits, the shortest rest-to-rest duration T* by an independent
forward-backward pass on v^2 over arc length (numpy), on a grid of 4000 points per piece.

Usage: time_optimal.py IN.json OUT.json; OUT holds [T*, ...] in the order of IN."""
import json
import sys

import numpy as np


def t_star(case):
    lim = case["limits"]
    s_all, k_all = [], []
    s0 = 0.0
    for u0, u1, cx, cy in case["segments"]:
        w = np.linspace(0.0, u1 - u0, 4001)
        dx = cx[1] + 2 * cx[2] * w + 3 * cx[3] * w**2
        dy = cy[1] + 2 * cy[2] * w + 3 * cy[3] * w**2
        ddx = 2 * cx[2] + 6 * cx[3] * w
        ddy = 2 * cy[2] + 6 * cy[3] * w
        speed = np.hypot(dx, dy)
        ds = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(w))])
        kappa = np.abs(dx * ddy - dy * ddx) / np.maximum(speed, 1e-300) ** 3
        start = 0 if not s_all else 1
        s_all.append(s0 + ds[start:])
        k_all.append(kappa[start:])
        s0 += ds[-1]
    s = np.concatenate(s_all)
    k = np.concatenate(k_all)
    a = lim["a_max"]
    cap = np.full_like(s, np.inf)
    if lim.get("v_max"):
        cap = np.minimum(cap, lim["v_max"])
    with np.errstate(divide="ignore"):
        if lim.get("omega_max"):
            cap = np.minimum(cap, lim["omega_max"] / k)
        cap = np.minimum(cap, np.sqrt(a / k))
        if lim.get("wheel_speed_max"):
            rim = lim["wheel_speed_max"] * lim["wheel_radius"]
            cap = np.minimum(cap, rim / (1.0 + lim["half_track"] * k))
    cap2 = cap**2
    n = len(s)
    h = np.diff(s)

    def tangential(v2, kk):
        return np.sqrt(max(a * a - kk * kk * v2 * v2, 0.0))

    v2 = np.zeros(n)
    for i in range(n - 1):
        v2[i + 1] = min(v2[i] + 2 * h[i] * tangential(v2[i], k[i]), cap2[i + 1])
    v2[-1] = 0.0
    for i in range(n - 2, -1, -1):
        v2[i] = min(v2[i], v2[i + 1] + 2 * h[i] * tangential(v2[i + 1], k[i + 1]))
    v = np.sqrt(v2)
    return float(np.sum(2 * h / (v[:-1] + v[1:])))


def main():
    cases = json.load(open(sys.argv[1]))
    json.dump([t_star(c) for c in cases], open(sys.argv[2], "w"))


if __name__ == "__main__":
    main()
