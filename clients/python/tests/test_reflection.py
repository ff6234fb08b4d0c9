"""Server reflection: a client with no .proto files discovers every rumbo service.

The descriptors are fetched over gRPC server reflection into a fresh DescriptorPool
(not the generated modules' default pool), as grpcurl or Postman would.
"""

from __future__ import annotations

from collections.abc import Iterator

import grpc
import pytest
from google.protobuf.descriptor_pool import DescriptorPool
from grpc_reflection.v1alpha.proto_reflection_descriptor_database import (
    ProtoReflectionDescriptorDatabase,
)

from rumbo.server import Server

SERVICES = {
    "rumbo.planner.v1.PlannerService": {"PutMap", "GetMap", "ListMaps", "DeleteMap", "Plan", "Navigate"},
    "rumbo.trajectory.v1.TrajectoryService": {"Generate", "Reference"},
    "rumbo.controller.v1.ControllerService": {"Follow", "Step"},
    "rumbo.gateway.v1.RobotGatewayService": {
        "ListRobots", "AcquireLease", "ReleaseLease", "StreamState", "Control", "Stop",
        "ControlFleet", "SetPose",
    },
    "rumbo.simulator.v1.SimulatorService": {
        "SpawnRobot", "DeleteRobot", "ListRobots", "Reset", "PutObstacle", "DeleteObstacle",
        "Connect", "ConnectFleet",
    },
}  # fmt: skip


@pytest.fixture(params=["planner_server", "trajectory_server"])
def channel(request: pytest.FixtureRequest) -> Iterator[grpc.Channel]:
    server: Server = request.getfixturevalue(request.param)
    with grpc.insecure_channel(server.address) as ch:
        yield ch


def test_reflection_lists_the_five_services(channel: grpc.Channel) -> None:
    db = ProtoReflectionDescriptorDatabase(channel)
    names = set(db.get_services())
    assert set(SERVICES) <= names, names
    assert "grpc.health.v1.Health" in names
    pool = DescriptorPool(db)
    for service, rpcs in SERVICES.items():
        desc = pool.FindServiceByName(service)
        assert rpcs <= {m.name for m in desc.methods}, (service, [m.name for m in desc.methods])


def test_reflection_describes_messages(channel: grpc.Channel) -> None:
    pool = DescriptorPool(ProtoReflectionDescriptorDatabase(channel))
    plan = pool.FindServiceByName("rumbo.planner.v1.PlannerService").methods_by_name["Plan"]
    assert plan.input_type.full_name == "rumbo.planner.v1.PlanRequest"
    fields = {f.name for f in plan.input_type.fields}
    assert {"map_id", "map", "start", "goal", "footprint", "algorithm", "include_graph"} <= fields
    vec2 = pool.FindMessageTypeByName("rumbo.common.v1.Vec2")
    assert [f.name for f in vec2.fields] == ["x", "y"]
