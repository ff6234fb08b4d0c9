"""The example script plans the thesis map with a planner it starts itself."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from conftest import bin_dir

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "plan_thesis.py"


def test_plan_thesis_example_starts_its_own_planner() -> None:
    env = dict(os.environ, RUMBO_BIN_DIR=str(bin_dir()))
    out = subprocess.run(
        [sys.executable, str(EXAMPLE)], capture_output=True, text=True, timeout=60, env=env
    )
    assert out.returncode == 0, out.stderr
    assert "length 2.299437 m" in out.stdout, out.stdout
    assert "(0.350, -0.300)" in out.stdout and "(-1.000, 0.000)" in out.stdout, out.stdout


def test_plan_thesis_example_uses_a_given_address(planner_server) -> None:  # type: ignore[no-untyped-def]
    out = subprocess.run(
        [sys.executable, str(EXAMPLE), "--address", planner_server.address],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "length 2.299437 m" in out.stdout
