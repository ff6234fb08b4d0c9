"""Fixtures that run rumbo's real server binaries.

Binaries come from ``$RUMBO_BIN_DIR``, else the repository's ``target/debug`` (found from
this file's location, so pytest may run from anywhere), else ``$PATH``. Each server is
started once per test session on an ephemeral port, with its own state directory, and is
terminated at teardown. A binary that is missing or does not start fails the tests that
need it (it is never skipped).
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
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


@contextmanager
def gateway_over_simulator(
    workdir: Path,
    tokens: Mapping[str, tuple[str, str]],
    robots: Mapping[str, tuple[str, float, float, float]],
    watchdog: float | None = None,
) -> Iterator[Server]:
    """A rumbo-gateway over its own rumbo-simulator: ``tokens`` maps a token's name to
    ``(role, token)``, ``robots`` a robot id to ``(clock, x, y, theta)`` (spawned by the
    gateway in the simulator), ``watchdog`` (s) is every robot's, or the default."""
    with start_server("rumbo-simulator", bin_dir=bin_dir()) as sim:
        text = ""
        for name, (role, token) in tokens.items():
            text += f'\n[[gateway.tokens]]\nname = "{name}"\nrole = "{role}"\ntoken = "{token}"\n'
        for robot_id, (clock, x, y, theta) in robots.items():
            text += f'\n[[gateway.robots]]\nid = "{robot_id}"\nbackend = "simulator"\n'
            if watchdog is not None:
                text += f"watchdog = {watchdog}\n"
            text += (
                f'[gateway.robots.simulator]\naddress = "{sim.address}"\n'
                f'[gateway.robots.simulator.spawn]\nclock = "{clock}"\n'
                f"x = {x}\ny = {y}\ntheta = {theta}\n"
            )
        config = workdir / "gateway.toml"
        config.write_text(text)
        with start_server("rumbo-gateway", ["--config", str(config)], bin_dir=bin_dir()) as gw:
            yield gw


def wait_connected(client: rumbo.Gateway, timeout: float = 10.0) -> None:
    """Waits until the gateway reports every robot's link CONNECTED (its clock and
    capabilities are known once its link to the simulator is up, which may take a moment
    after the gateway starts listening)."""
    deadline = time.monotonic() + timeout
    while any(r.link != "CONNECTED" for r in client.list_robots()):
        assert time.monotonic() < deadline, "the robots' links never came up"
        time.sleep(0.02)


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
