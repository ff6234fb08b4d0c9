"""RobotGatewayService through the real rumbo-gateway binary, with robots in a real
rumbo-simulator and bearer-token auth: ListRobots and StreamState (amigo-1, left at its
spawn pose), leases, Control and Stop (amigo-2, driven).
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterator

import grpc
import pytest

import rumbo
from conftest import gateway_over_simulator, wait_connected
from rumbo.server import Server

TOKEN = "observer-token-1"
PILOT_TOKEN = "pilot-token-1"


@pytest.fixture(scope="module")
def gateway_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with gateway_over_simulator(
        tmp_path_factory.mktemp("gateway"),
        tokens={"tests": ("observer", TOKEN), "pilots": ("pilot", PILOT_TOKEN)},
        robots={
            "amigo-2": ("realtime", -1.0, 1.0, 0.0),
            "amigo-1": ("realtime", 0.5, -0.25, 0.3),
        },
    ) as gw:
        yield gw


@pytest.fixture()
def gateway(gateway_server: Server) -> Iterator[rumbo.Gateway]:
    with rumbo.Gateway(gateway_server.address, token=TOKEN, timeout=10.0) as client:
        wait_connected(client)
        yield client


def test_list_robots(gateway: rumbo.Gateway) -> None:
    robots = gateway.list_robots()
    assert [r.robot_id for r in robots] == ["amigo-1", "amigo-2"]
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


@pytest.fixture()
def pilot(gateway: rumbo.Gateway, gateway_server: Server) -> Iterator[rumbo.Gateway]:
    with rumbo.Gateway(gateway_server.address, token=PILOT_TOKEN, timeout=10.0) as client:
        yield client


def _latest(gateway: rumbo.Gateway, robot_id: str) -> rumbo.StateUpdate:
    """The robot's current state and health (the first message of StreamState)."""
    for update in gateway.stream_state(robot_id, timeout=10.0):
        if update.state is not None:
            return update
    raise AssertionError("no state")


def test_control_drives_the_robot_and_its_end_stops_it(pilot: rumbo.Gateway) -> None:
    lease = pilot.acquire_lease("amigo-2", "pytest", ttl=5.0)
    # The lease names the token's holder beside the holder the caller gave.
    assert lease.robot_id == "amigo-2" and lease.holder == "pytest for pilots" and lease.token
    try:
        assert pilot.list_robots()[1].lease_holder == "pytest for pilots"
        start = _latest(pilot, "amigo-2").state
        assert start is not None
        with pilot.control(lease) as session:
            # 0.2 m/s straight ahead (heading 0: +x), ten commands 0.1 s apart (counted,
            # not timed: a second's worth of answers failed on a busy machine).
            for _ in range(10):
                update = session.twist(0.2, 0.0, 0.3)
                assert update.state is not None and update.health.link == "CONNECTED"
                assert not update.health.command_limited
                time.sleep(0.1)
            # Beyond the AmigoBot's 0.5 m/s: cut down at the gateway, and the reply says so.
            assert session.twist(2.0, 0.0, 0.1).health.command_limited
            assert not session.twist(0.2, 0.0, 0.1).health.command_limited
            moving = _latest(pilot, "amigo-2")
            assert moving.state is not None and moving.state.v > 0.05, moving
            assert not moving.health.watchdog_stopped
        # The stream's end stopped the robot; the lease is still held.
        stopped = _latest(pilot, "amigo-2")
        assert stopped.health.watchdog_stopped, stopped.health
        assert stopped.health.lease_holder == "pytest for pilots"
        assert stopped.state is not None and stopped.state.pose.x > start.pose.x + 0.05
        assert abs(stopped.state.pose.y - start.pose.y) < 0.02
    finally:
        pilot.release_lease(lease)
    assert pilot.list_robots()[1].lease_holder == ""


def test_control_refusals_name_the_field_and_the_holder(pilot: rumbo.Gateway) -> None:
    lease = pilot.acquire_lease("amigo-2", "pytest", ttl=5.0)
    try:
        with pytest.raises(rumbo.FailedPrecondition) as held:
            pilot.acquire_lease("amigo-2", "someone-else")
        assert "pytest" in held.value.message
        with pilot.control(lease) as session:
            with pytest.raises(rumbo.InvalidArgument) as bad:
                session.twist(0.1, 0.0, -1.0)
            assert "command.hold" in bad.value.message
        forged = rumbo.Lease(lease.robot_id, lease.holder, "not-the-token", lease.ttl)
        with pilot.control(forged) as session:
            with pytest.raises(rumbo.FailedPrecondition) as wrong:
                session.twist(0.1, 0.0, 0.2)
            assert "pytest" in wrong.value.message
        with pytest.raises(ValueError):
            rumbo.Command("teleport", (1.0, 2.0), 0.1).to_proto()
    finally:
        pilot.release_lease(lease)
    with pytest.raises(rumbo.FailedPrecondition):
        pilot.release_lease(lease)  # no longer current


def test_set_pose_is_for_odometry_robots_and_names_a_bad_field(
    pilot: rumbo.Gateway, gateway: rumbo.Gateway
) -> None:
    # A simulated robot's pose is its world's: only an ARCOS robot is placed.
    with pytest.raises(rumbo.FailedPrecondition):
        pilot.set_pose("amigo-2", (1.0, 2.0, 0.5))
    with pytest.raises(rumbo.InvalidArgument) as bad:
        pilot.set_pose("amigo-2", (float("nan"), 0.0, 0.0))
    assert "pose.x" in str(bad.value)
    with pytest.raises(rumbo.PermissionDenied):
        gateway.set_pose("amigo-2", (0.0, 0.0, 0.0))  # an observer may not
    with pytest.raises(rumbo.NotFound):
        pilot.set_pose("no-such-robot", (0.0, 0.0, 0.0))


def test_stop_needs_a_pilot_and_no_lease(pilot: rumbo.Gateway, gateway: rumbo.Gateway) -> None:
    pilot.stop("amigo-2")
    with pytest.raises(rumbo.PermissionDenied):
        gateway.stop("amigo-2")  # an observer may not
    with pytest.raises(rumbo.NotFound):
        pilot.stop("no-such-robot")
