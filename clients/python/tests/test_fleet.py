"""Gateway.control_fleet (one ControlFleet stream for many robots) through the real
rumbo-gateway binary, with real-time robots in a real rumbo-simulator.

fleet-1 (spawned heading +x) and fleet-2 (heading +y) are driven together; fleet-3 is the
robot whose lease the session does not hold; fleet-ls runs in lock-step. The robots'
watchdog is 10 s, the tests' long commands hold 10 s and their leases live 60 s, so a stop
seen within a few seconds is the stream's doing (its end, end_control or a refusal), not
the watchdog's, the hold's or a lapsed lease's.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator

import grpc
import pytest

import rumbo
from conftest import gateway_over_simulator, wait_connected
from rumbo.server import Server

PILOT_TOKEN = "fleet-pilot-token-1"
OBSERVER_TOKEN = "fleet-observer-token-1"
ROBOTS = {  # id: (clock, x, y, theta)
    "fleet-1": ("realtime", -1.0, 1.0, 0.0),
    "fleet-2": ("realtime", 1.0, -1.0, math.pi / 2),
    "fleet-3": ("realtime", 0.0, -1.5, 0.0),
    "fleet-ls": ("lockstep", 0.0, 0.0, 0.0),
}
STILL = 0.005  # m/s: a robot slower than this has stopped


@pytest.fixture(scope="module")
def fleet_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with gateway_over_simulator(
        tmp_path_factory.mktemp("fleet"),
        tokens={"fleet-pilot": ("pilot", PILOT_TOKEN), "fleet-observer": ("observer", OBSERVER_TOKEN)},
        robots=ROBOTS,
        watchdog=10.0,
    ) as gw:
        yield gw


@pytest.fixture()
def pilot(fleet_server: Server) -> Iterator[rumbo.Gateway]:
    with rumbo.Gateway(fleet_server.address, token=PILOT_TOKEN, timeout=10.0) as client:
        wait_connected(client)
        yield client
        # Leave every robot at rest and free for the next test.
        for robot_id in ROBOTS:
            client.stop(robot_id)


@pytest.fixture()
def leases(pilot: rumbo.Gateway) -> Iterator[dict[str, rumbo.Lease]]:
    held = {r: pilot.acquire_lease(r, "pytest-fleet", ttl=60.0) for r in ("fleet-1", "fleet-2")}
    yield held
    for lease in held.values():
        try:
            pilot.release_lease(lease)
        except rumbo.FailedPrecondition:
            pass  # the test released it


def wait_for(session: rumbo.FleetSession, what: str, done: Callable[[rumbo.FleetUpdate], bool],
             timeout: float = 5.0) -> rumbo.FleetUpdate:  # fmt: skip
    """Reads updates until ``done`` holds for one (returned); fails after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            raise AssertionError(f"no update {what} within {timeout} s")
        try:
            update = session.receive(timeout=left)
        except rumbo.DeadlineExceeded:
            continue
        if done(update):
            return update


def moving(robot_id: str, speed: float = 0.1) -> Callable[[rumbo.FleetUpdate], bool]:
    return lambda u: u.robot_id == robot_id and u.state is not None and u.state.v > speed


def current(pilot: rumbo.Gateway, robot_id: str) -> rumbo.StateUpdate:
    """The robot's current state and health (StreamState's first message with a state)."""
    for update in pilot.stream_state(robot_id, timeout=10.0):
        if update.state is not None:
            return update
    raise AssertionError("no state")


def wait_still(pilot: rumbo.Gateway, robot_id: str, timeout: float) -> rumbo.StateUpdate:
    deadline = time.monotonic() + timeout
    while True:
        update = current(pilot, robot_id)
        assert update.state is not None
        if abs(update.state.v) < STILL and abs(update.state.omega) < 0.05:
            return update
        assert time.monotonic() < deadline, f"{robot_id} still moves: {update}"
        time.sleep(0.05)


def test_one_stream_drives_two_robots(pilot: rumbo.Gateway, leases: dict[str, rumbo.Lease]) -> None:
    start = {r: current(pilot, r).state for r in leases}
    with pilot.control_fleet(leases.values(), timeout=60.0) as session:
        assert session.subscribed == {"fleet-1", "fleet-2"}
        # Subscribing sends each robot's current state and health first.
        first = {}
        while len(first) < 2:
            u = session.receive(timeout=5.0)
            first.setdefault(u.robot_id, u)
        for robot_id, u in first.items():
            assert u.ok and u.state is not None and u.state.robot_id == robot_id
            assert u.health is not None and u.health.link == "CONNECTED"
            assert u.health.lease_holder == "pytest-fleet for fleet-pilot"

        # 0.2 m/s straight ahead, both robots in every message, until each has gone
        # 0.1 m (about a second; the 30 s only catches a hang).
        s1, s2 = start["fleet-1"], start["fleet-2"]
        assert s1 is not None and s2 is not None
        forward = rumbo.Command("twist", (0.2, 0.0), 0.3)

        def gone(robot_id: str, along: Callable[[rumbo.RobotState], float]) -> bool:
            u = session.latest(robot_id)
            return u is not None and u.state is not None and along(u.state) > 0.1

        deadline = time.monotonic() + 30.0
        while not (
            gone("fleet-1", lambda s: s.pose.x - s1.pose.x) and gone("fleet-2", lambda s: s.pose.y - s2.pose.y)
        ):
            assert time.monotonic() < deadline, "the robots did not go 0.1 m in 30 s"
            session.command({"fleet-1": forward, "fleet-2": forward})
            session.poll()
            time.sleep(0.1)
        wait_for(session, "of fleet-1 moving", moving("fleet-1"))
        wait_for(session, "of fleet-2 moving", moving("fleet-2"))
        one, two = session.latest("fleet-1"), session.latest("fleet-2")
        assert one is not None and one.state is not None and one.health is not None
        assert two is not None and two.state is not None
        assert not one.health.watchdog_stopped
    # fleet-1 heads +x, fleet-2 heads +y: each moved along its own heading only.
    assert one.state.pose.x > s1.pose.x + 0.1 and abs(one.state.pose.y - s1.pose.y) < 0.01
    assert two.state.pose.y > s2.pose.y + 0.1 and abs(two.state.pose.x - s2.pose.x) < 0.01


def test_ending_the_stream_stops_every_robot_it_commanded(pilot: rumbo.Gateway, leases: dict[str, rumbo.Lease]) -> None:
    with pilot.control_fleet(leases.values(), timeout=60.0) as session:
        # Held for 10 s, with a watchdog of 10 s: only the stream's end stops them sooner.
        session.twist("fleet-1", 0.2, 0.0, 10.0)
        session.twist("fleet-2", 0.2, 0.0, 10.0)
        wait_for(session, "of fleet-1 moving", moving("fleet-1"))
        wait_for(session, "of fleet-2 moving", moving("fleet-2"))
    # No wall-clock bound (one failed on a busy machine): the stop's cause proves it. The
    # hold and the watchdog (10 s each) would say so; the stream's end names ControlFleet.
    for robot_id in leases:
        stopped = wait_still(pilot, robot_id, timeout=30.0)
        assert stopped.health.watchdog_stopped, stopped.health
        assert "ControlFleet" in stopped.health.message, stopped.health.message
        assert stopped.health.lease_holder == "pytest-fleet for fleet-pilot"  # the lease stays held
    # And they stay put.
    before = {r: current(pilot, r).state for r in leases}
    time.sleep(0.3)
    for robot_id, state in before.items():
        after = current(pilot, robot_id).state
        assert state is not None and after is not None
        assert math.hypot(after.pose.x - state.pose.x, after.pose.y - state.pose.y) < 0.002
        assert abs(after.v) < STILL


def test_end_control_stops_one_robot_and_a_command_takes_it_back(
    pilot: rumbo.Gateway, leases: dict[str, rumbo.Lease]
) -> None:
    with pilot.control_fleet(leases.values(), timeout=60.0) as session:
        session.command({r: rumbo.Command("twist", (0.2, 0.0), 10.0) for r in leases})
        wait_for(session, "of fleet-1 moving", moving("fleet-1"))
        wait_for(session, "of fleet-2 moving", moving("fleet-2"))
        session.end_control("fleet-1")
        stopped = wait_for(
            session, "of fleet-1 stopped",
            lambda u: u.robot_id == "fleet-1" and u.state is not None and abs(u.state.v) < STILL,
        )  # fmt: skip
        assert stopped.health is not None and stopped.health.watchdog_stopped
        assert "end_control" in stopped.health.message
        # fleet-2 was not touched: still under way at full speed.
        two = wait_for(session, "of fleet-2", lambda u: u.robot_id == "fleet-2" and u.state is not None)
        assert two.state is not None and two.state.v > 0.15
        assert two.health is not None and not two.health.watchdog_stopped
        # The lease stayed held: the next command takes control again.
        session.twist("fleet-1", 0.2, 0.0, 10.0)
        again = wait_for(session, "of fleet-1 moving again", moving("fleet-1"))
        assert again.health is not None and not again.health.watchdog_stopped
    wait_still(pilot, "fleet-1", timeout=4.0)
    wait_still(pilot, "fleet-2", timeout=4.0)


def test_refused_commands_answer_error_updates_and_the_stream_goes_on(
    pilot: rumbo.Gateway, leases: dict[str, rumbo.Lease]
) -> None:
    # fleet-3: a lease taken and given back, so the robot has no lease when commanded.
    stale = pilot.acquire_lease("fleet-3", "pytest-fleet", ttl=10.0)
    pilot.release_lease(stale)
    ls = pilot.acquire_lease("fleet-ls", "pytest-fleet", ttl=10.0)
    try:
        with pilot.control_fleet([*leases.values(), stale, ls], timeout=60.0) as session:
            session.twist("fleet-3", 0.2, 0.0, 1.0)
            refused = wait_for(session, "refusing fleet-3", lambda u: u.robot_id == "fleet-3" and not u.ok)
            assert isinstance(refused.error, rumbo.FailedPrecondition)
            assert refused.error.code == grpc.StatusCode.FAILED_PRECONDITION
            assert '"fleet-3"' in refused.error.message and "no lease" in refused.error.message
            assert refused.state is None and refused.health is None

            # A lock-step robot's commands go on Control.
            session.twist("fleet-ls", 0.1, 0.0, 0.1)
            lockstep = wait_for(session, "refusing fleet-ls", lambda u: u.robot_id == "fleet-ls" and not u.ok)
            assert isinstance(lockstep.error, rumbo.FailedPrecondition)
            assert "lock-step" in lockstep.error.message

            # One message, two commands: the bad one is refused naming its index and
            # field, the good one applies.
            session.command([("fleet-1", rumbo.Command("twist", (0.2, 0.0), 10.0)),
                             ("fleet-2", rumbo.Command("twist", (0.2, 0.0), 11.0))])  # fmt: skip
            bad = wait_for(session, "refusing fleet-2", lambda u: u.robot_id == "fleet-2" and not u.ok)
            assert isinstance(bad.error, rumbo.InvalidArgument)
            assert bad.error.message.startswith("commands[1].command.hold:"), bad.error.message
            wait_for(session, "of fleet-1 moving", moving("fleet-1"))

            # Subscriptions are refused the same way.
            session.subscribe("fleet-nobody")
            unknown = wait_for(session, "refusing fleet-nobody", lambda u: u.robot_id == "fleet-nobody")
            assert isinstance(unknown.error, rumbo.NotFound) and "fleet-nobody" in unknown.error.message

            # A robot whose lease the session was not given is refused before sending.
            with pytest.raises(ValueError, match="no lease of robot 'fleet-nope'"):
                session.twist("fleet-nope", 0.1, 0.0, 0.1)

            # None of it ended the stream, and fleet-3 never moved.
            assert session.latest("fleet-1") is not None
            three = current(pilot, "fleet-3")
            assert three.state is not None and abs(three.state.v) < STILL
        wait_still(pilot, "fleet-1", timeout=4.0)
    finally:
        pilot.release_lease(ls)


def test_control_fleet_needs_the_pilot_role(fleet_server: Server, pilot: rumbo.Gateway) -> None:
    lease = pilot.acquire_lease("fleet-3", "pytest-fleet", ttl=10.0)
    try:
        with rumbo.Gateway(fleet_server.address, token=OBSERVER_TOKEN, timeout=10.0) as observer:
            with observer.control_fleet([lease], timeout=20.0) as session:
                with pytest.raises(rumbo.PermissionDenied) as denied:
                    session.receive(timeout=5.0)
                assert "pilot" in denied.value.message
                with pytest.raises(rumbo.PermissionDenied):
                    session.twist("fleet-3", 0.1, 0.0, 0.1)  # the broken stream takes no more
        with rumbo.Gateway(fleet_server.address, token=None, timeout=10.0) as anonymous:
            with anonymous.control_fleet([lease], timeout=20.0) as session:
                with pytest.raises(rumbo.Unauthenticated):
                    session.receive(timeout=5.0)
    finally:
        pilot.release_lease(lease)
