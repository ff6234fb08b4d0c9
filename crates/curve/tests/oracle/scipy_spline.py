"""Test-only oracle: SciPy's CubicSpline for the cases rumbo-curve writes.

Usage: scipy_spline.py CASES.json OUT.json
Each case: {"bc": "natural"|"not-a-knot"|"clamped", "t": [...], "y": [...],
            "start": d0, "end": d1 (clamped only), "at": [...]}.
Writes [{"y": [...], "d1": [...], "d2": [...]}] in the same order.
"""
import json
import sys

import numpy as np
from scipy.interpolate import CubicSpline


def main(cases_path, out_path):
    with open(cases_path) as f:
        cases = json.load(f)
    out = []
    for case in cases:
        bc = case["bc"]
        if bc == "clamped":
            bc = ((1, case["start"]), (1, case["end"]))
        spline = CubicSpline(np.array(case["t"]), np.array(case["y"]), bc_type=bc)
        at = np.array(case["at"])
        out.append({k: spline(at, nu).tolist() for k, nu in (("y", 0), ("d1", 1), ("d2", 2))})
    with open(out_path, "w") as f:
        json.dump(out, f)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
