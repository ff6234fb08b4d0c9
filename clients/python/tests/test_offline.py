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
