"""Client of ``rumbo.gateway.v1.RobotGatewayService``: robots, states, leases, control."""

from __future__ import annotations

import queue
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, Optional, Union

from rumbo._base import Client, call, enum_name, stream
from rumbo.common.v1 import robot_pb2
from rumbo.gateway.v1 import gateway_pb2, gateway_pb2_grpc
from rumbo.types import Command, RobotState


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

    @classmethod
    def from_proto(cls, h: gateway_pb2.RobotHealth) -> "Health":
        return cls(
            link=enum_name(gateway_pb2.LinkStatus, h.link, "LINK_STATUS_"),
            watchdog_stopped=h.watchdog_stopped,
            collided=h.collided,
            lease_holder=h.lease_holder,
            message=h.message,
        )


@dataclass(frozen=True)
class StateUpdate:
    """One message of :meth:`Gateway.stream_state` or answer of a :class:`ControlSession`
    command; ``state`` is None before the robot's first observation."""

    state: Optional[RobotState]
    health: Health

    @classmethod
    def from_proto(cls, r: Union[gateway_pb2.StreamStateResponse, gateway_pb2.ControlResponse]) -> "StateUpdate":
        return cls(
            state=RobotState.from_proto(r.state) if r.HasField("state") else None,
            health=Health.from_proto(r.health),
        )


@dataclass(frozen=True)
class Lease:
    """A robot's control lease (:meth:`Gateway.acquire_lease`): ``token`` goes on every
    command, and commands renew it; it lapses after ``ttl`` seconds (s) without one."""

    robot_id: str
    holder: str
    token: str
    ttl: float

    @classmethod
    def from_proto(cls, lease: gateway_pb2.Lease) -> "Lease":
        return cls(lease.robot_id, lease.holder, lease.token, lease.ttl)


_END = object()


class ControlSession:
    """One ``Control`` stream of one robot (:meth:`Gateway.control`): each command is
    answered, in order, with the robot's state (lock-step: at the end of the command's
    hold; real time: once the robot has taken the command).

    Leaving the ``with`` block (or :meth:`close`) ends the stream, and the gateway
    commands the robot to stop at once; the lease stays held until released or lapsed. A
    refused command (e.g. :class:`~rumbo.InvalidArgument` naming ``command.hold``,
    :class:`~rumbo.FailedPrecondition` for a lease that is not current) raises and ends
    the stream too.
    """

    def __init__(self, stub: Any, lease: Lease, timeout: Optional[float], metadata: Any) -> None:
        self._lease = lease
        self._requests: "queue.Queue[object]" = queue.Queue()
        self._replies = stream(stub.Control(self._outgoing(), timeout=timeout, metadata=metadata))
        self._closed = False

    def _outgoing(self) -> Iterator[gateway_pb2.ControlRequest]:
        while True:
            r = self._requests.get()
            if r is _END:
                return
            yield r  # type: ignore[misc]

    def send(self, command: Union[Command, robot_pb2.MotionCommand]) -> StateUpdate:
        """Sends one command and waits for its answer."""
        if self._closed:
            raise RuntimeError("the control session is closed")
        c = command if isinstance(command, robot_pb2.MotionCommand) else command.to_proto()
        self._requests.put(gateway_pb2.ControlRequest(robot_id=self._lease.robot_id, lease=self._lease.token, command=c))
        try:
            return StateUpdate.from_proto(next(self._replies))
        except StopIteration:
            self._closed = True
            raise RuntimeError("the gateway ended the control stream") from None
        except BaseException:
            self.close()
            raise

    def twist(self, v: float, omega: float, hold: float) -> StateUpdate:
        """Forward speed ``v`` (m/s) and turn rate ``omega`` (rad/s) for ``hold`` s."""
        return self.send(Command("twist", (v, omega), hold))

    def wheel_speeds(self, left: float, right: float, hold: float) -> StateUpdate:
        """Wheel speeds (rad/s) for ``hold`` s."""
        return self.send(Command("wheel_speeds", (left, right), hold))

    def wheel_torques(self, left: float, right: float, hold: float) -> StateUpdate:
        """Wheel torques (N·m) for ``hold`` s."""
        return self.send(Command("wheel_torques", (left, right), hold))

    def close(self) -> None:
        """Ends the stream: the gateway stops the robot."""
        if self._closed:
            return
        self._closed = True
        self._requests.put(_END)
        # Drain to the stream's end, so the gateway has seen it end when this returns.
        for _ in self._replies:
            pass

    def __enter__(self) -> "ControlSession":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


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
            yield StateUpdate.from_proto(r)

    def acquire_lease(self, robot_id: str, holder: str, ttl: float = 0.0, *, timeout: Optional[float] = None) -> Lease:
        """Takes the robot's control lease for ``holder`` (a name shown to others);
        ``ttl`` (s) 0 means the server's default (5 s). Role ``pilot``.

        Raises:
            FailedPrecondition: another pilot holds it (the message names the holder).
            NotFound: unknown robot.
            InvalidArgument: bad ``holder`` or ``ttl`` (the message names it).
        """
        req = gateway_pb2.AcquireLeaseRequest(robot_id=robot_id, holder=holder, ttl=ttl)
        return Lease.from_proto(call(self._stub.AcquireLease, req, **self._opts(timeout)).lease)

    def release_lease(self, lease: Lease, *, timeout: Optional[float] = None) -> None:
        """Gives the lease back; the robot is commanded to stop. FailedPrecondition when
        it is no longer the current lease."""
        req = gateway_pb2.ReleaseLeaseRequest(robot_id=lease.robot_id, token=lease.token)
        call(self._stub.ReleaseLease, req, **self._opts(timeout))

    def stop(self, robot_id: str, *, timeout: Optional[float] = None) -> None:
        """Stops the robot now (a pilot may, lease or not); returns once the robot has
        taken the stop. Unavailable while its link is down."""
        call(self._stub.Stop, gateway_pb2.StopRequest(robot_id=robot_id), **self._opts(timeout))

    def control(self, lease: Lease, *, timeout: Optional[float] = None) -> ControlSession:
        """Opens a ``Control`` stream for the lease's robot: use it as a context manager
        and send commands with :meth:`ControlSession.twist` and its siblings. ``timeout``
        bounds the whole stream (None: no deadline, as for :meth:`stream_state`)."""
        return ControlSession(self._stub, lease, timeout, self._opts(None)["metadata"])
