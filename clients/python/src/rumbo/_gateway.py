"""Client of ``rumbo.gateway.v1.RobotGatewayService`` (the read side)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Optional

from rumbo._base import Client, call, enum_name, stream
from rumbo.common.v1 import robot_pb2
from rumbo.gateway.v1 import gateway_pb2, gateway_pb2_grpc
from rumbo.types import RobotState


@dataclass
class RobotInfo:
    """A robot as the gateway lists it."""

    robot_id: str
    backend: str
    capabilities: list[str]
    params: robot_pb2.RobotParams
    link: str
    clock: str
    lease_holder: str
    watchdog: float
    raw: gateway_pb2.RobotInfo = field(repr=False)

    @classmethod
    def from_proto(cls, r: gateway_pb2.RobotInfo) -> "RobotInfo":
        return cls(
            robot_id=r.robot_id,
            backend=enum_name(gateway_pb2.Backend, r.backend, "BACKEND_"),
            capabilities=[enum_name(robot_pb2.CommandMode, c, "COMMAND_MODE_") for c in r.capabilities],
            params=r.params,
            link=enum_name(gateway_pb2.LinkStatus, r.link, "LINK_STATUS_"),
            clock=enum_name(gateway_pb2.ClockMode, r.clock, "CLOCK_MODE_"),
            lease_holder=r.lease_holder,
            watchdog=r.watchdog,
            raw=r,
        )


@dataclass(frozen=True)
class Health:
    """Conditions the gateway reports beside each state."""

    link: str
    watchdog_stopped: bool
    collided: bool
    lease_holder: str
    message: str


@dataclass(frozen=True)
class StateUpdate:
    """One message of :meth:`Gateway.stream_state`; ``state`` is None before the robot's
    first observation."""

    state: Optional[RobotState]
    health: Health


class Gateway(Client):
    """Client of the robot gateway (``rumbo-gateway``, default port 50054).

    Args:
        token: sent as ``authorization: Bearer <token>`` on every call (role ``observer``
            suffices for these methods); None when the gateway runs with auth off.
    """

    def __init__(self, address: "str | object", token: Optional[str] = None, **kwargs: object) -> None:
        metadata = list(kwargs.pop("metadata", None) or [])  # type: ignore[call-overload]
        if token:
            metadata.append(("authorization", f"Bearer {token}"))
        super().__init__(address, metadata=metadata, **kwargs)  # type: ignore[arg-type]
        self._stub = gateway_pb2_grpc.RobotGatewayServiceStub(self.channel)

    def list_robots(self, *, timeout: Optional[float] = None) -> list[RobotInfo]:
        """The robots this gateway serves, ordered by id."""
        r = call(self._stub.ListRobots, gateway_pb2.ListRobotsRequest(), **self._opts(timeout))
        return [RobotInfo.from_proto(i) for i in r.robots]

    def stream_state(self, robot_id: str, *, timeout: Optional[float] = None) -> Iterator[StateUpdate]:
        """Yields the robot's state as it arrives (the first is the current one). The
        stream is endless: break out of the loop (which cancels it) or pass ``timeout``."""
        responses = call(
            self._stub.StreamState,
            gateway_pb2.StreamStateRequest(robot_id=robot_id),
            timeout=timeout,
            metadata=self._opts(None)["metadata"],
        )
        for r in stream(responses):
            h = r.health
            yield StateUpdate(
                state=RobotState.from_proto(r.state) if r.HasField("state") else None,
                health=Health(
                    link=enum_name(gateway_pb2.LinkStatus, h.link, "LINK_STATUS_"),
                    watchdog_stopped=h.watchdog_stopped,
                    collided=h.collided,
                    lease_holder=h.lease_holder,
                    message=h.message,
                ),
            )
