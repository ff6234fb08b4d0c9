#!/usr/bin/env python3
"""Oracle for rumbo-robot's dynamic model: integrates the thesis's state-space form (2.13)
with SciPy's solve_ivp (RK45) over a sequence of piecewise-constant wheel torques.

Written independently of the Rust code, in the thesis's own symbols: state
(v_c, Omega', x_c, y_c, psi), input u = (tau_m1, tau_m2) with wheel 1 = left and wheel
2 = right, a3z = -r (axle to contact point, downwards), a2y = b, gravity force components
in the floor plane G = m g sin(alpha) (cos delta, sin delta). Row 1 is written without the
spurious 1/m on a'1x Omega'^2 (docs/design.md, "Misprints and corrections").

stdin: {"params": {mass, inertia, com_offset, wheel_radius, half_track}, "gravity": g,
        "slope": {angle, downhill_heading}, "initial": [x, y, psi, v, omega],
        "segments": [{"left": .., "right": .., "hold": ..}, ...], "rtol": .., "atol": ..}
stdout: {"states": [[t, x, y, psi, v, omega], ...]}  (one per segment end), plus versions.
"""
import json
import math
import sys

import numpy as np
import scipy
from scipy.integrate import solve_ivp


def main():
    case = json.load(sys.stdin)
    p = case["params"]
    m = p["mass"]
    a1x = p["com_offset"]
    a3z = -p["wheel_radius"]
    a2y = p["half_track"]
    i_t = p["inertia"] + m * a1x**2
    g = case["gravity"]
    alpha = case["slope"]["angle"]
    delta = case["slope"]["downhill_heading"]
    gx = m * g * math.sin(alpha) * math.cos(delta)
    gy = m * g * math.sin(alpha) * math.sin(delta)
    b_mat = np.array(
        [
            [-1.0 / (m * a3z), -1.0 / (m * a3z)],
            [a2y / (i_t * a3z), -a2y / (i_t * a3z)],
            [0.0, 0.0],
            [0.0, 0.0],
            [0.0, 0.0],
        ]
    )

    def rhs(_t, s, u):
        v, om, _x, _y, psi = s
        c, sn = math.cos(psi), math.sin(psi)
        f = np.array(
            [
                (gx * c + gy * sn - m * a1x * om**2) / m,
                (a1x * (gx * sn - gy * c) + m * a1x * v * om) / i_t,
                v * c,
                v * sn,
                om,
            ]
        )
        return f + b_mat @ u

    x, y, psi, v, om = case["initial"]
    s = np.array([v, om, x, y, psi], dtype=float)
    t = 0.0
    out = []
    for seg in case["segments"]:
        u = np.array([seg["left"], seg["right"]], dtype=float)
        t1 = t + seg["hold"]
        sol = solve_ivp(
            rhs,
            (t, t1),
            s,
            method="RK45",
            rtol=case["rtol"],
            atol=case["atol"],
            args=(u,),
        )
        if not sol.success:
            raise SystemExit(f"solve_ivp failed: {sol.message}")
        s = sol.y[:, -1]
        t = t1
        out.append([t, s[2], s[3], s[4], s[0], s[1]])
    json.dump({"states": out, "scipy": scipy.__version__, "numpy": np.__version__}, sys.stdout)


if __name__ == "__main__":
    main()
