"""Parts of the client that need no server: maps, errors, conversions, stubs."""

from __future__ import annotations

import json
from pathlib import Path

import grpc
import pytest

import rumbo
from rumbo.common.v1 import geometry_pb2
from rumbo.errors import from_rpc_error

MAPS = Path(__file__).resolve().parents[3] / "scenarios" / "maps"


def test_generated_modules_import_each_other() -> None:
    from rumbo.planner.v1 import planner_pb2, planner_pb2_grpc

    req = planner_pb2.PlanRequest(start=geometry_pb2.Vec2(x=1.0, y=2.0))
    assert req.start.y == 2.0
    assert hasattr(planner_pb2_grpc, "PlannerServiceStub")


def test_load_bench_map(tmp_path: Path) -> None:
    bench = rumbo.load_bench_map(MAPS / "thesis.json")
    assert bench.map.id == "thesis"
    assert bench.map.bounds == [(-2.0, -2.0), (2.0, -2.0), (2.0, 2.0), (-2.0, 2.0)]
    assert bench.start == (1.2, 0.0) and bench.goal == (-1.0, 0.0)
    assert [o.id for o in bench.map.obstacles] == ["obstacle-0", "obstacle-1"]
    assert bench.map.obstacles[0].polygon == [(0.35, -0.3), (0.7, 0.05), (0.3, 0.25)]
    proto = bench.map.to_proto()
    assert len(proto.bounds.points) == 4 and proto.obstacles[1].polygon.points[2].y == 0.3

    path = tmp_path / "tiny.json"
    path.write_text(json.dumps({"bounds": [0, 0, 1, 1], "obstacles": []}))
    tiny = rumbo.load_bench_map(path, map_id="t")
    assert tiny.map.id == "t" and tiny.start is None and tiny.map.obstacles == []
    path.write_text(json.dumps({"bounds": [0, 0, 1]}))
    with pytest.raises(ValueError, match="bounds"):
        rumbo.load_bench_map(path)


@pytest.mark.parametrize("name", sorted(p.name for p in MAPS.glob("*.json") if p.name != "manifest.json"))
def test_every_shipped_map_loads(name: str) -> None:
    bench = rumbo.load_bench_map(MAPS / name)
    assert len(bench.map.bounds) == 4


class FakeRpcError(grpc.RpcError):
    def __init__(self, code: grpc.StatusCode, details: str) -> None:
        self._code, self._details = code, details

    def code(self) -> grpc.StatusCode:
        return self._code

    def details(self) -> str:
        return self._details


@pytest.mark.parametrize(
    ("code", "cls"),
    [
        (grpc.StatusCode.INVALID_ARGUMENT, rumbo.InvalidArgument),
        (grpc.StatusCode.NOT_FOUND, rumbo.NotFound),
        (grpc.StatusCode.FAILED_PRECONDITION, rumbo.FailedPrecondition),
        (grpc.StatusCode.UNAUTHENTICATED, rumbo.Unauthenticated),
        (grpc.StatusCode.PERMISSION_DENIED, rumbo.PermissionDenied),
        (grpc.StatusCode.UNAVAILABLE, rumbo.Unavailable),
        (grpc.StatusCode.RESOURCE_EXHAUSTED, rumbo.ResourceExhausted),
        (grpc.StatusCode.DEADLINE_EXCEEDED, rumbo.DeadlineExceeded),
        (grpc.StatusCode.UNIMPLEMENTED, rumbo.Unimplemented),
        (grpc.StatusCode.INTERNAL, rumbo.Internal),
    ],
)
def test_status_codes_map_to_error_classes(code: grpc.StatusCode, cls: type) -> None:
    err = from_rpc_error(FakeRpcError(code, "start.x: NaN"))
    assert type(err) is cls and isinstance(err, rumbo.RumboError)
    assert err.code == code and err.message == "start.x: NaN"
    assert str(err) == f"{code.name}: start.x: NaN"


def test_footprint_conversions() -> None:
    assert rumbo.Footprint(radius=0.2, margin=0.01).to_proto().radius == 0.2
    square = rumbo.Footprint(polygon=[(-1, -1), (1, -1), (1, 1), (-1, 1)]).to_proto()
    assert square.WhichOneof("shape") == "polygon" and len(square.polygon.points) == 4
    assert rumbo.Footprint().to_proto().WhichOneof("shape") is None
    with pytest.raises(ValueError):
        rumbo.Footprint(radius=1.0, polygon=[(0, 0), (1, 0), (0, 1)]).to_proto()


def test_missing_binary_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(rumbo.server.ServerError, match="cannot find rumbo-nothing"):
        rumbo.start_server("rumbo-nothing", bin_dir=tmp_path)


def test_fleet_errors_map_to_error_classes() -> None:
    from rumbo.common.v1 import robot_pb2
    from rumbo.gateway.v1 import gateway_pb2

    err = rumbo.from_status(9, 'robot "a": the robot has no lease')
    assert type(err) is rumbo.FailedPrecondition and err.code == grpc.StatusCode.FAILED_PRECONDITION
    assert type(rumbo.from_status(3, "x")) is rumbo.InvalidArgument
    assert type(rumbo.from_status(5, "x")) is rumbo.NotFound
    odd = rumbo.from_status(999, "?")
    assert type(odd) is rumbo.Unknown and odd.code == grpc.StatusCode.UNKNOWN

    refused = rumbo.FleetUpdate.from_proto(
        gateway_pb2.FleetUpdate(robot_id="a", error=robot_pb2.FleetError(code=3, message="commands[0].command.hold: -1"))
    )
    assert refused.robot_id == "a" and not refused.ok and refused.state is None and refused.health is None
    assert isinstance(refused.error, rumbo.InvalidArgument) and refused.error.message.startswith("commands[0]")
    fine = rumbo.FleetUpdate.from_proto(
        gateway_pb2.FleetUpdate(
            robot_id="b",
            state=robot_pb2.RobotState(robot_id="b", t=1.5, v=0.2),
            health=gateway_pb2.RobotHealth(link=gateway_pb2.LINK_STATUS_CONNECTED, lease_holder="me"),
        )
    )
    assert fine.ok and fine.state is not None and fine.state.v == 0.2
    assert fine.health is not None and fine.health.link == "CONNECTED" and fine.health.lease_holder == "me"


def test_simulator_conversions() -> None:
    from rumbo._simulator import params_proto, pose_proto
    from rumbo.simulator.v1 import simulator_pb2

    p = params_proto({"mass": 4.0, "max_wheel_speed": 8})
    assert (p.mass, p.inertia, p.wheel_radius, p.half_track, p.max_wheel_speed) == (4.0, 0.04, 0.05, 0.09, 8.0)
    assert rumbo.AMIGOBOT.mass == 3.6  # the defaults are not changed by an override
    with pytest.raises(ValueError, match="unknown 'weight'"):
        params_proto({"weight": 1.0})
    assert pose_proto((1, 2)) == geometry_pb2.Pose2(x=1.0, y=2.0)
    assert pose_proto(rumbo.Pose(1, 2, 3)).theta == 3.0
    with pytest.raises(ValueError):
        pose_proto((1.0,))
    noise = rumbo.PoseNoise(position_stddev=0.01, rate_hz=240).to_proto()
    assert isinstance(noise, simulator_pb2.PoseNoise) and noise.rate_hz == 240 and noise.latency == 0

    states = [rumbo.RobotState("r", t, rumbo.Pose(t, 0.0), source=s)
              for t, s in ((0.05, "MOCAP"), (0.1, "MOCAP"), (0.1, "ODOMETRY"), (0.1, "TRUTH"))]  # fmt: skip
    step = rumbo.SimStep(states, collided=False, raw=[])
    assert [m.t for m in step.mocap] == [0.05, 0.1] and step.t == 0.1
    assert step.odometry.source == "ODOMETRY" and step.truth is not None and step.truth.source == "TRUTH"
    assert rumbo.SimStep(states[:3], collided=False, raw=[]).truth is None


def test_a_replanning_event_carries_the_sensed_obstacle() -> None:
    from rumbo._planner import MissionEvent
    from rumbo.planner.v1 import planner_pb2

    e = planner_pb2.MissionEvent(elapsed=1.5)
    e.replanning.reason = "obstacle sensed: an echo the map does not explain at (1.000, 2.000)"
    e.replanning.attempt = 1
    for x, y in [(1.0, 2.0), (1.3, 2.0), (1.3, 2.3)]:
        p = e.replanning.sensed_obstacle.points.add()
        p.x, p.y = x, y
    ev = MissionEvent.from_proto(e)
    assert ev.kind == "replanning" and ev.attempt == 1
    assert ev.reason is not None and ev.reason.startswith("obstacle sensed")
    assert ev.sensed_obstacle is not None
    assert ev.sensed_obstacle == [(1.0, 2.0), (1.3, 2.0), (1.3, 2.3)]
    plain = planner_pb2.MissionEvent()
    plain.replanning.reason = "tracking error 0.2 m"
    assert MissionEvent.from_proto(plain).sensed_obstacle is None
