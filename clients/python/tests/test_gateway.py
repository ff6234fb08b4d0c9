"""RobotGatewayService's read side (ListRobots, StreamState) through the real
rumbo-gateway binary, with a robot in a real rumbo-simulator and bearer-token auth.

Leases, Control and Stop are not wrapped yet (see the README).
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterator
from pathlib import Path

import grpc
import pytest

import rumbo
from conftest import bin_dir
from rumbo.server import Server, start_server

TOKEN = "observer-token-1"


@pytest.fixture(scope="module")
def gateway_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with start_server("rumbo-simulator", bin_dir=bin_dir()) as sim:
        config = Path(tmp_path_factory.mktemp("gateway")) / "gateway.toml"
        config.write_text(f'''
[[gateway.tokens]]
name = "tests"
role = "observer"
token = "{TOKEN}"

[[gateway.robots]]
id = "amigo-1"
backend = "simulator"
[gateway.robots.simulator]
address = "{sim.address}"
[gateway.robots.simulator.spawn]
clock = "realtime"
x = 0.5
y = -0.25
theta = 0.3
''')
        with start_server("rumbo-gateway", ["--config", str(config)], bin_dir=bin_dir()) as gw:
            yield gw


@pytest.fixture()
def gateway(gateway_server: Server) -> Iterator[rumbo.Gateway]:
    with rumbo.Gateway(gateway_server.address, token=TOKEN, timeout=10.0) as client:
        # The robot's clock and capabilities are known once its link to the simulator is
        # up, which may take a moment after the gateway starts listening.
        deadline = time.monotonic() + 10.0
        while client.list_robots()[0].link != "CONNECTED":
            assert time.monotonic() < deadline, "the robot's link never came up"
            time.sleep(0.02)
        yield client


def test_list_robots(gateway: rumbo.Gateway) -> None:
    robots = gateway.list_robots()
    assert [r.robot_id for r in robots] == ["amigo-1"]
    amigo = robots[0]
    assert amigo.backend == "SIMULATOR"
    assert amigo.clock == "REALTIME"
    assert amigo.capabilities and set(amigo.capabilities) <= {"WHEEL_TORQUES", "WHEEL_SPEEDS", "TWIST"}
    assert amigo.params.wheel_radius > 0 and amigo.params.half_track > 0
    assert amigo.watchdog > 0


def test_stream_state_reports_the_spawn_pose(gateway: rumbo.Gateway) -> None:
    states = []
    for update in itertools.islice(gateway.stream_state("amigo-1", timeout=20.0), 200):
        if update.state is not None:
            states.append(update.state)
            if len(states) == 3:
                break  # leaving the loop cancels the stream
    assert len(states) == 3, "the realtime robot sent no states"
    last = states[-1]
    assert last.robot_id == "amigo-1"
    assert (last.pose.x, last.pose.y, last.pose.theta) == pytest.approx((0.5, -0.25, 0.3), abs=1e-6)
    assert states[0].t <= states[1].t <= states[2].t


def test_stream_state_unknown_robot_is_not_found(gateway: rumbo.Gateway) -> None:
    with pytest.raises(rumbo.NotFound) as err:
        next(gateway.stream_state("no-such-robot", timeout=5.0))
    assert "no-such-robot" in err.value.message


def test_calls_without_a_valid_token_are_unauthenticated(gateway_server: Server) -> None:
    for token in (None, "wrong-token-123"):
        with rumbo.Gateway(gateway_server.address, token=token, timeout=5.0) as anonymous:
            with pytest.raises(rumbo.Unauthenticated) as err:
                anonymous.list_robots()
            assert err.value.code == grpc.StatusCode.UNAUTHENTICATED
