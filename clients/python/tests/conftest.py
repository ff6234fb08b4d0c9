"""Fixtures that run rumbo's real server binaries.

Binaries come from ``$RUMBO_BIN_DIR``, else the repository's ``target/debug`` (found from
this file's location, so pytest may run from anywhere), else ``$PATH``. Each server is
started once per test session on an ephemeral port, with its own state directory, and is
terminated at teardown. A binary that is missing or does not start fails the tests that
need it (it is never skipped).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

import rumbo
from rumbo.server import Server, start_server

REPO = Path(__file__).resolve().parents[3]
MAPS = REPO / "scenarios" / "maps"


def bin_dir() -> Path:
    env = os.environ.get("RUMBO_BIN_DIR")
    return Path(env) if env else REPO / "target" / "debug"


def _serve(name: str) -> Iterator[Server]:
    server = start_server(name, bin_dir=bin_dir(), timeout=30.0)
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture(scope="session")
def planner_server() -> Iterator[Server]:
    yield from _serve("rumbo-planner")


@pytest.fixture(scope="session")
def trajectory_server() -> Iterator[Server]:
    yield from _serve("rumbo-trajectory")


@pytest.fixture(scope="session")
def controller_server() -> Iterator[Server]:
    yield from _serve("rumbo-controller")


@pytest.fixture(scope="session")
def simulator_server() -> Iterator[Server]:
    yield from _serve("rumbo-simulator")


@pytest.fixture()
def planner(planner_server: Server) -> Iterator[rumbo.Planner]:
    with rumbo.Planner(planner_server.address, timeout=10.0) as client:
        yield client


@pytest.fixture()
def trajectory(trajectory_server: Server) -> Iterator[rumbo.Trajectory]:
    with rumbo.Trajectory(trajectory_server.address, timeout=10.0) as client:
        yield client


@pytest.fixture()
def controller(controller_server: Server) -> Iterator[rumbo.Controller]:
    with rumbo.Controller(controller_server.address, timeout=10.0) as client:
        yield client


@pytest.fixture()
def simulator(simulator_server: Server) -> Iterator[rumbo.Simulator]:
    with rumbo.Simulator(simulator_server.address, timeout=10.0) as client:
        yield client


@pytest.fixture(scope="session")
def thesis() -> rumbo.BenchMap:
    return rumbo.load_bench_map(MAPS / "thesis.json")
