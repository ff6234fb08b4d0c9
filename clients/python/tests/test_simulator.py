"""SimulatorService through the real rumbo-simulator binary: SpawnRobot, ListRobots,
DeleteRobot, Reset, and lock-step Connect sessions (LockstepSession).

The simulator is shared by the test session; every test spawns robots of its own ids and
deletes them at the end.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import grpc
import pytest

import rumbo


@pytest.fixture()
def spawned(simulator: rumbo.Simulator) -> Iterator[list[str]]:
    """Ids of robots the test spawned; they are deleted at its end."""
    ids: list[str] = []
    yield ids
    for robot_id in ids:
        try:
            simulator.delete_robot(robot_id)
        except rumbo.NotFound:
            pass


def spawn(simulator: rumbo.Simulator, spawned: list[str], *args: object, **kwargs: object) -> str:
    robot_id = simulator.spawn_robot(*args, **kwargs)  # type: ignore[arg-type]
    spawned.append(robot_id)
    return robot_id


def test_a_spawned_robot_is_listed_with_its_pose(simulator: rumbo.Simulator, spawned: list[str]) -> None:
    robot_id = spawn(simulator, spawned, "sim-listed", (1.0, -0.5, 0.25))
    assert robot_id == "sim-listed"
    heavy = spawn(simulator, spawned, "sim-listed-heavy", rumbo.Pose(-1.5, 0.75), clock="realtime",
                  params={"mass": 4.5}, model="kinematic")  # fmt: skip

    robots = simulator.list_robots()
    ids = [r.robot_id for r in robots]
    assert ids == sorted(ids) and {robot_id, heavy} <= set(ids)

    info = simulator.get_robot(robot_id)
    assert (info.pose.x, info.pose.y, info.pose.theta) == pytest.approx((1.0, -0.5, 0.25), abs=1e-12)
    assert info.truth.source == "TRUTH" and info.truth.t == 0.0 and info.truth.v == 0.0
    assert (info.clock, info.model, info.input_mode) == ("LOCKSTEP", "DYNAMIC", "WHEEL_SPEED")
    assert not info.collided
    # Unset params are the AmigoBot, with the limits' defaults filled in.
    assert (info.params.mass, info.params.wheel_radius, info.params.half_track) == (3.6, 0.05, 0.09)
    assert info.params.max_wheel_speed == pytest.approx(10.0) and info.params.max_wheel_torque == pytest.approx(0.8)

    # Only the ids asked for, unknown ones left out, ordered by id.
    some = simulator.list_robots([heavy, "sim-no-such-robot", robot_id])
    assert [r.robot_id for r in some] == [robot_id, heavy]
    other = some[1]
    assert (other.clock, other.model) == ("REALTIME", "KINEMATIC")
    assert other.params.mass == 4.5 and other.params.inertia == 0.04  # an override of the AmigoBot
    # A real-time robot at rest stays at its spawn pose while its clock runs.
    assert (other.pose.x, other.pose.y, other.pose.theta) == pytest.approx((-1.5, 0.75, 0.0), abs=1e-9)


def test_an_empty_id_is_picked_by_the_server(simulator: rumbo.Simulator, spawned: list[str]) -> None:
    robot_id = spawn(simulator, spawned)
    assert robot_id.startswith("robot-")
    info = simulator.get_robot(robot_id)
    assert (info.pose.x, info.pose.y, info.pose.theta) == (0.0, 0.0, 0.0)
    with pytest.raises(rumbo.AlreadyExists) as taken:
        simulator.spawn_robot(robot_id)
    assert robot_id in taken.value.message


def test_deleting_a_robot_removes_it(simulator: rumbo.Simulator, spawned: list[str]) -> None:
    robot_id = spawn(simulator, spawned, "sim-deleted", (0.5, 0.5))
    assert [r.robot_id for r in simulator.list_robots([robot_id])] == [robot_id]
    simulator.delete_robot(robot_id)
    assert simulator.list_robots([robot_id]) == []
    assert robot_id not in [r.robot_id for r in simulator.list_robots()]
    with pytest.raises(rumbo.NotFound) as gone:
        simulator.delete_robot(robot_id)
    assert robot_id in gone.value.message and gone.value.code == grpc.StatusCode.NOT_FOUND
    with pytest.raises(rumbo.NotFound):
        simulator.get_robot(robot_id)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"robot_id": "bad id!"}, "robot_id"),
        ({"pose": (math.nan, 0.0)}, "initial_pose.x"),
        ({"pose": (0.0, 0.0, math.inf)}, "initial_pose.theta"),
        ({"params": {"mass": -1.0}}, "params.mass"),
        ({"params": {"half_track": 0.0}}, "params.half_track"),
        ({"noise": rumbo.PoseNoise(dropout_probability=1.5)}, "noise.dropout_probability"),
        ({"noise": rumbo.PoseNoise(latency=-0.1)}, "noise.latency"),
        ({"noise": rumbo.PoseNoise(rate_hz=5000.0)}, "noise.rate_hz"),
        ({"slope": rumbo.Slope(angle=2.0)}, "slope.angle"),
        ({"model": "kinematic", "input_mode": "torque"}, "input_mode"),
        ({"velocity_loop_bandwidth": -3.0}, "velocity_loop_bandwidth"),
        ({"footprint": -0.2}, "footprint.radius"),
    ],
)
def test_spawn_refusals_name_the_field(simulator: rumbo.Simulator, kwargs: dict, field: str) -> None:
    before = {r.robot_id for r in simulator.list_robots()}
    kwargs = {"robot_id": "sim-refused", **kwargs}
    with pytest.raises(rumbo.InvalidArgument) as err:
        simulator.spawn_robot(**kwargs)
    assert err.value.message.startswith(field + ":"), err.value.message
    assert err.value.code == grpc.StatusCode.INVALID_ARGUMENT
    assert {r.robot_id for r in simulator.list_robots()} == before  # nothing was spawned


def test_bad_names_are_refused_before_the_call(simulator: rumbo.Simulator) -> None:
    with pytest.raises(ValueError, match="clock"):
        simulator.spawn_robot("sim-x", clock="sometimes")
    with pytest.raises(ValueError, match="model"):
        simulator.spawn_robot("sim-x", model="quantum")
    with pytest.raises(ValueError, match="weight"):
        simulator.spawn_robot("sim-x", params={"weight": 3.0})
    with pytest.raises(ValueError, match="pose"):
        simulator.spawn_robot("sim-x", pose=(1.0, 2.0, 3.0, 4.0))
    assert simulator.list_robots(["sim-x"]) == []


def test_lockstep_steps_advance_the_clock_by_their_holds(simulator: rumbo.Simulator, spawned: list[str]) -> None:
    # Kinematic: wheel speeds act at once, so 0.2 m/s for 0.5 s moves exactly 0.1 m.
    robot_id = spawn(simulator, spawned, "sim-steps", (0.0, 1.0, math.pi / 2), model="kinematic")
    with simulator.connect(robot_id, include_truth=True, timeout=30.0) as session:
        first = session.twist(0.2, 0.0, 0.5)
        second = session.twist(0.2, 0.0, 0.5)
    for step, t in ((first, 0.5), (second, 1.0)):
        sources = [o.source for o in step.observations]
        # MOCAP frames (exact, 120 Hz: 60 in half a second), then ODOMETRY, then TRUTH.
        assert sources == ["MOCAP"] * 60 + ["ODOMETRY", "TRUTH"]
        assert step.t == pytest.approx(t, abs=1e-9) and step.truth is not None
        assert step.truth.t == step.odometry.t == pytest.approx(t, abs=1e-9)
        assert all(o.robot_id == robot_id for o in step.observations)
        assert not step.collided
        frames = [o.t for o in step.mocap]
        assert frames == sorted(frames) and t - 0.5 < frames[0] and frames[-1] == pytest.approx(t)
    assert second.truth is not None
    assert (second.truth.pose.x, second.truth.pose.y) == pytest.approx((0.0, 1.2), abs=1e-9)
    assert second.truth.v == pytest.approx(0.2) and second.odometry.v == pytest.approx(0.2)
    # The robot stays where the session left it.
    assert simulator.get_robot(robot_id).pose.y == pytest.approx(1.2, abs=1e-9)


def test_reset_restarts_the_robot_its_clock_and_its_noise(simulator: rumbo.Simulator, spawned: list[str]) -> None:
    noise = rumbo.PoseNoise(position_stddev=0.005, heading_stddev=0.01, latency=0.02,
                            dropout_probability=0.2, resolution=0.001)  # fmt: skip
    robot_id = spawn(simulator, spawned, "sim-reset", (0.5, 0.25, 0.1), noise=noise, seed=7)
    plan = [rumbo.Command("twist", (0.3, 0.5), 0.2), rumbo.Command("wheel_speeds", (2.0, 4.0), 0.3),
            rumbo.Command("twist", (-0.1, 0.0), 0.25)]  # fmt: skip

    def run() -> list[list[rumbo.RobotState]]:
        with simulator.connect(robot_id, timeout=30.0) as session:
            return [session.step(c).observations for c in plan]

    first = run()
    moved = simulator.get_robot(robot_id)
    assert moved.truth.t == pytest.approx(0.75)
    assert math.hypot(moved.pose.x - 0.5, moved.pose.y - 0.25) > 0.05
    assert any(o.source == "MOCAP" for obs in first for o in obs)
    assert all(obs[-1].source == "ODOMETRY" for obs in first)

    # Back at the spawn pose, at rest, clock 0; the same steps observe the same, bit for bit.
    simulator.reset(robot_id)
    info = simulator.get_robot(robot_id)
    assert (info.pose.x, info.pose.y, info.pose.theta) == (0.5, 0.25, 0.1)
    assert info.truth.t == 0.0 and info.truth.v == 0.0 and info.truth.omega == 0.0
    assert info.truth.wheel_speeds == (0.0, 0.0)
    assert run() == first

    # At a given pose; odometry restarts there.
    simulator.reset(robot_id, rumbo.Pose(-1.0, -1.0, math.pi))
    info = simulator.get_robot(robot_id)
    assert (info.pose.x, info.pose.y, info.pose.theta, info.truth.t) == (-1.0, -1.0, math.pi, 0.0)
    with simulator.connect(robot_id, timeout=30.0) as session:
        step = session.twist(0.0, 0.0, 0.1)
    assert (step.odometry.pose.x, step.odometry.pose.y) == pytest.approx((-1.0, -1.0), abs=1e-6)
    assert step.t == pytest.approx(0.1)


def test_reset_clears_a_collision_and_refuses_bad_poses(simulator: rumbo.Simulator, spawned: list[str]) -> None:
    wall = rumbo.Obstacle([(0.5, -1.0), (1.0, -1.0), (1.0, 1.0), (0.5, 1.0)], id="wall")
    workspace = rumbo.Map("sim-room", [(-2.0, -2.0), (2.0, -2.0), (2.0, 2.0), (-2.0, 2.0)], [wall])
    robot_id = spawn(simulator, spawned, "sim-crash", (0.0, 0.0, 0.0), model="kinematic",
                     map=workspace, footprint=0.1)  # fmt: skip
    with simulator.connect(robot_id, include_truth=True, timeout=30.0) as session:
        for _ in range(40):  # 0.5 m/s: the footprint reaches the wall (x 0.4) after ~0.8 s
            step = session.twist(0.5, 0.0, 0.1)
            if step.collided:
                break
        assert step.collided and step.truth is not None
        assert step.truth.pose.x == pytest.approx(0.4, abs=0.01)  # the wall grown by the footprint
        stuck = session.twist(0.5, 0.0, 0.2)  # accepted, not applied; the clock runs on
        assert stuck.collided and stuck.truth is not None
        assert stuck.truth.pose.x == step.truth.pose.x and stuck.t == pytest.approx(step.t + 0.2)
    assert simulator.get_robot(robot_id).collided

    simulator.reset(robot_id)
    info = simulator.get_robot(robot_id)
    assert not info.collided and (info.pose.x, info.pose.y) == (0.0, 0.0) and info.truth.t == 0.0

    with pytest.raises(rumbo.InvalidArgument) as on_wall:
        simulator.reset(robot_id, (0.75, 0.0))
    assert on_wall.value.message.startswith("pose:"), on_wall.value.message
    with pytest.raises(rumbo.InvalidArgument) as nan:
        simulator.reset(robot_id, (math.nan, 0.0, 0.0))
    assert nan.value.message.startswith("pose.x:"), nan.value.message
    with pytest.raises(rumbo.NotFound) as unknown:
        simulator.reset("sim-no-such-robot")
    assert "sim-no-such-robot" in unknown.value.message
    assert simulator.get_robot(robot_id).pose.x == 0.0  # the refusals changed nothing


def test_connect_refusals(simulator: rumbo.Simulator, spawned: list[str]) -> None:
    with pytest.raises(rumbo.NotFound):
        simulator.connect("sim-no-such-robot")
    realtime = spawn(simulator, spawned, "sim-connect-rt", clock="realtime")
    with pytest.raises(rumbo.FailedPrecondition, match="real time"):
        simulator.connect(realtime)

    robot_id = spawn(simulator, spawned, "sim-connect")
    with simulator.connect(robot_id, timeout=30.0) as session:
        with pytest.raises(rumbo.InvalidArgument) as bad:
            session.twist(0.1, 0.0, 11.0)
        assert bad.value.message.startswith("command.hold:"), bad.value.message
        with pytest.raises(RuntimeError, match="closed"):
            session.twist(0.1, 0.0, 0.1)  # the error ended the stream
    with simulator.connect(robot_id, timeout=30.0) as session:
        with pytest.raises(rumbo.InvalidArgument) as torque:
            session.wheel_torques(0.1, 0.1, 0.1)  # a wheel-speed robot
        assert torque.value.message.startswith("command.wheel_torques:"), torque.value.message
    with simulator.connect(robot_id, timeout=30.0) as session:
        session.twist(0.1, 0.0, 0.1)
        simulator.delete_robot(robot_id)
        with pytest.raises(rumbo.NotFound):
            session.twist(0.1, 0.0, 0.1)
