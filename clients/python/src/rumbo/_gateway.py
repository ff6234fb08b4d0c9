"""Client of ``rumbo.gateway.v1.RobotGatewayService``: robots, states, leases, control."""

from __future__ import annotations

import queue
import threading
import time
from collections import deque
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, Optional, Union

import grpc

from rumbo._base import Client, Requests, call, enum_name, stream
from rumbo._simulator import PoseLike, pose_proto
from rumbo.common.v1 import robot_pb2
from rumbo.errors import DeadlineExceeded, RumboError, from_rpc_error, from_status
from rumbo.gateway.v1 import gateway_pb2, gateway_pb2_grpc
from rumbo.types import Command, CommandShortcuts, RobotState

CommandLike = Union[Command, robot_pb2.MotionCommand]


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
    #: The last command was beyond the robot's limits and the gateway cut it down to them.
    command_limited: bool = False

    @classmethod
    def from_proto(cls, h: gateway_pb2.RobotHealth) -> "Health":
        return cls(
            link=enum_name(gateway_pb2.LinkStatus, h.link, "LINK_STATUS_"),
            watchdog_stopped=h.watchdog_stopped,
            collided=h.collided,
            lease_holder=h.lease_holder,
            message=h.message,
            command_limited=h.command_limited,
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



class ControlSession(CommandShortcuts[StateUpdate]):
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
        self._requests: Requests[gateway_pb2.ControlRequest] = Requests()
        self._replies = stream(stub.Control(iter(self._requests), timeout=timeout, metadata=metadata))
        self._closed = False

    def send(self, command: CommandLike) -> StateUpdate:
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

    _apply = send

    def close(self) -> None:
        """Ends the stream: the gateway stops the robot."""
        if self._closed:
            return
        self._closed = True
        self._requests.end()
        # Drain to the stream's end, so the gateway has seen it end when this returns.
        for _ in self._replies:
            pass

    def __enter__(self) -> "ControlSession":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# What the fleet reader puts in the inbox when the stream ends normally.
_INBOX_END = object()


@dataclass(frozen=True)
class FleetUpdate:
    """One robot's update on a :class:`FleetSession`: its ``state`` (None before its
    first observation) and ``health``, or -- when a subscription or command of the robot
    was refused -- ``error``, the :class:`~rumbo.RumboError` the one-robot RPC would have
    raised (e.g. :class:`~rumbo.FailedPrecondition` for a lease that is not current,
    :class:`~rumbo.InvalidArgument` naming ``commands[2].command.hold``), with ``state``
    and ``health`` None."""

    robot_id: str
    state: Optional[RobotState]
    health: Optional[Health]
    error: Optional[RumboError] = None
    raw: gateway_pb2.FleetUpdate = field(default_factory=gateway_pb2.FleetUpdate, repr=False, compare=False)

    @property
    def ok(self) -> bool:
        """False for a refusal (``error`` set)."""
        return self.error is None

    @classmethod
    def from_proto(cls, u: gateway_pb2.FleetUpdate) -> "FleetUpdate":
        return cls(
            robot_id=u.robot_id,
            state=RobotState.from_proto(u.state) if u.HasField("state") else None,
            health=Health.from_proto(u.health) if u.HasField("health") else None,
            error=from_status(u.error.code, u.error.message) if u.HasField("error") else None,
            raw=u,
        )


class FleetSession:
    """One ``ControlFleet`` stream (:meth:`Gateway.control_fleet`): many real-time robots'
    states and commands over one stream.

    Every method that sends (:meth:`send`, :meth:`subscribe`, :meth:`command`,
    :meth:`twist`, :meth:`end_control`, ...) sends one request message and returns at
    once; the gateway applies a message's parts in field order -- ``subscribe``,
    ``unsubscribe``, ``commands``, ``end_control``. Commands are not answered one by one:
    each applies when it arrives, stays valid for its hold and renews the lease; the
    robots' states show their effect. Updates (:class:`FleetUpdate`) of the subscribed
    robots arrive as :meth:`Gateway.stream_state` sends them (the current state and
    health first, then one per frame and per change of health); read them with
    :meth:`receive`, :meth:`updates` (or iterate the session) or :meth:`poll`. A reader
    thread takes them off the stream into a buffer of ``buffer`` messages; a session that
    does not read falls behind and the gateway skips ahead.

    A refused subscription or command does not end the stream: it comes back as an
    update with ``error`` set, and a refused command ends that robot's control on this
    stream as :meth:`end_control` does. A broken stream (e.g.
    :class:`~rumbo.PermissionDenied` for a token without role ``pilot``) raises from the
    next read or send.

    Leaving the ``with`` block (or :meth:`close`) ends the stream: the gateway commands
    every robot commanded on it to stop at once and reports it ``watchdog_stopped``; the
    leases stay held until released or lapsed.
    """

    def __init__(
        self,
        stub: Any,
        leases: Iterable[Lease],
        subscribe: Iterable[str],
        timeout: Optional[float],
        metadata: Any,
        buffer: int = 64,
    ) -> None:
        self.leases: dict[str, Lease] = {lease.robot_id: lease for lease in leases}
        """The leases of the robots this session commands, by robot id."""
        self._requests: Requests[gateway_pb2.ControlFleetRequest] = Requests()
        self._inbox: "queue.Queue[object]" = queue.Queue(maxsize=max(1, buffer))
        self._pending: "deque[FleetUpdate]" = deque()
        self._latest: dict[str, FleetUpdate] = {}
        self._subscribed: dict[str, None] = {}
        self._closed = False
        self._ended = False  # the reader saw the stream end (normally or not)
        self._error: Optional[RumboError] = None
        self._call = stub.ControlFleet(iter(self._requests), timeout=timeout, metadata=metadata)
        self._reader = threading.Thread(target=self._read, name="rumbo-fleet-reader", daemon=True)
        self._reader.start()
        ids = list(subscribe)
        if ids:
            # Queued unchecked: a stream refused at once (e.g. PERMISSION_DENIED) raises
            # from the first read or send, not from here.
            self._put(gateway_pb2.ControlFleetRequest(subscribe=ids))

    # ------------------------------------------------------------------ the stream

    def _read(self) -> None:
        try:
            for response in self._call:
                self._inbox.put(response)
            end: object = _INBOX_END
        except grpc.RpcError as e:
            end = from_rpc_error(e)
        except BaseException as e:  # pragma: no cover - a bug, reported to the reader
            end = RumboError(f"the fleet stream's reader failed: {e!r}")
        self._error = end if isinstance(end, RumboError) else None
        self._ended = True
        self._inbox.put(end)

    def _take(self, item: object) -> None:
        if isinstance(item, gateway_pb2.ControlFleetResponse):
            self._pending.extend(FleetUpdate.from_proto(u) for u in item.updates)

    def _next(self, timeout: Optional[float]) -> Optional[FleetUpdate]:
        """The next update; None once the stream has ended normally."""
        if self._closed:
            raise RuntimeError("the fleet session is closed")
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self._pending:
            if self._inbox.empty() and self._ended:
                if self._error is not None:
                    raise self._error
                return None
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                item = self._inbox.get(timeout=left)
            except queue.Empty:
                raise DeadlineExceeded(f"no fleet update within {timeout} s") from None
            self._take(item)
        update = self._pending.popleft()
        if update.state is not None:
            self._latest[update.robot_id] = update
        return update

    def receive(self, timeout: Optional[float] = None) -> FleetUpdate:
        """The next update, waiting at most ``timeout`` s (None: no bound).

        Raises:
            DeadlineExceeded: none arrived within ``timeout``.
            RumboError: the stream broke (e.g. PermissionDenied, Unauthenticated).
            RuntimeError: the stream has ended, or the session is closed.
        """
        update = self._next(timeout)
        if update is None:
            raise RuntimeError("the gateway ended the fleet stream")
        return update

    def updates(self, timeout: Optional[float] = None) -> Iterator[FleetUpdate]:
        """Yields updates until the stream ends; ``timeout`` bounds the wait for each
        one (DeadlineExceeded). Iterating the session is ``updates()``."""
        while True:
            update = self._next(timeout)
            if update is None:
                return
            yield update

    def __iter__(self) -> Iterator[FleetUpdate]:
        return self.updates()

    def poll(self) -> list[FleetUpdate]:
        """The updates that have arrived, without waiting (maybe none)."""
        out: list[FleetUpdate] = []
        while True:
            try:
                update = self._next(0.0)
            except DeadlineExceeded:
                return out
            except RumboError:
                if out:
                    return out  # the error is raised by the next read
                raise
            if update is None:
                return out
            out.append(update)

    def latest(self, robot_id: str) -> Optional[FleetUpdate]:
        """The newest update with a state of ``robot_id`` read so far (by :meth:`receive`,
        :meth:`updates` or :meth:`poll`), or None."""
        return self._latest.get(robot_id)

    @property
    def subscribed(self) -> frozenset[str]:
        """The robots this session asked to subscribe to (and did not unsubscribe); a
        refused subscription answers with an error update but stays listed."""
        return frozenset(self._subscribed)

    # ------------------------------------------------------------------ requests

    def add_lease(self, lease: Lease) -> None:
        """Adds (or replaces) the lease of a robot to command on this session."""
        self.leases[lease.robot_id] = lease

    def _command(self, robot_id: str, command: CommandLike) -> gateway_pb2.ControlRequest:
        lease = self.leases.get(robot_id)
        if lease is None:
            raise ValueError(
                f"command: this session has no lease of robot {robot_id!r}; pass it to "
                f"control_fleet() or add_lease() (it has {sorted(self.leases)})"
            )
        c = command if isinstance(command, robot_pb2.MotionCommand) else command.to_proto()
        return gateway_pb2.ControlRequest(robot_id=robot_id, lease=lease.token, command=c)

    def send(
        self,
        *,
        subscribe: Iterable[str] = (),
        unsubscribe: Iterable[str] = (),
        commands: Union[Mapping[str, CommandLike], Iterable[tuple[str, CommandLike]]] = (),
        end_control: Iterable[str] = (),
    ) -> None:
        """Sends one request, applied in field order: ``subscribe``, ``unsubscribe``,
        ``commands`` (robot id -> command, each sent with the session's lease of that
        robot), then ``end_control``.

        Raises:
            ValueError: a command for a robot whose lease the session does not have.
            RumboError: the stream broke.
            RuntimeError: the session is closed.
        """
        if self._closed:
            raise RuntimeError("the fleet session is closed")
        if self._error is not None:
            raise self._error
        pairs = commands.items() if isinstance(commands, Mapping) else commands
        req = gateway_pb2.ControlFleetRequest(
            subscribe=list(subscribe),
            unsubscribe=list(unsubscribe),
            commands=[self._command(robot_id, c) for robot_id, c in pairs],
            end_control=list(end_control),
        )
        self._put(req)

    def _put(self, req: gateway_pb2.ControlFleetRequest) -> None:
        for robot_id in req.subscribe:
            self._subscribed[robot_id] = None
        for robot_id in req.unsubscribe:
            self._subscribed.pop(robot_id, None)
        self._requests.put(req)

    def subscribe(self, *robot_ids: str) -> None:
        """Starts streaming these robots' updates (already subscribed ones are left as
        they are). An unknown robot answers an error update (NotFound)."""
        self.send(subscribe=robot_ids)

    def unsubscribe(self, *robot_ids: str) -> None:
        """Stops streaming these robots' updates."""
        self.send(unsubscribe=robot_ids)

    def command(self, commands: Union[Mapping[str, CommandLike], Iterable[tuple[str, CommandLike]]]) -> None:
        """Sends commands to several robots in one message, e.g.
        ``session.command({"a": Command("twist", (0.2, 0.0), 0.3), "b": ...})``."""
        self.send(commands=commands)

    def twist(self, robot_id: str, v: float, omega: float, hold: float) -> None:
        """Forward speed ``v`` (m/s) and turn rate ``omega`` (rad/s) for ``hold`` s."""
        self.send(commands=[(robot_id, Command("twist", (v, omega), hold))])

    def wheel_speeds(self, robot_id: str, left: float, right: float, hold: float) -> None:
        """Wheel speeds (rad/s) for ``hold`` s."""
        self.send(commands=[(robot_id, Command("wheel_speeds", (left, right), hold))])

    def wheel_torques(self, robot_id: str, left: float, right: float, hold: float) -> None:
        """Wheel torques (N·m) for ``hold`` s."""
        self.send(commands=[(robot_id, Command("wheel_torques", (left, right), hold))])

    def end_control(self, *robot_ids: str) -> None:
        """Ends these robots' control on this stream, as when a Control stream ends: each
        is commanded to stop at once and reported ``watchdog_stopped``; its lease stays
        held (a later command takes control again)."""
        self.send(end_control=robot_ids)

    # ------------------------------------------------------------------ the end

    def close(self, timeout: float = 5.0) -> None:
        """Ends the stream: unsubscribes every robot and half-closes, then waits (at
        most ``timeout`` s, after which it cancels the call) for the gateway to end it,
        which it does once it has commanded every robot commanded here to stop."""
        if self._closed:
            return
        self._closed = True
        if not self._ended and self._subscribed:
            # The gateway ends the response stream once no robot is subscribed.
            self._requests.put(gateway_pb2.ControlFleetRequest(unsubscribe=list(self._subscribed)))
        self._requests.end()
        deadline = time.monotonic() + timeout
        cancelled = False
        while self._reader.is_alive():
            if not cancelled and time.monotonic() >= deadline:
                self._call.cancel()  # the gateway stops the robots as when the stream breaks
                cancelled = True
                deadline = time.monotonic() + 5.0
            elif cancelled and time.monotonic() >= deadline:
                break  # pragma: no cover - grpc never answered the cancellation
            try:
                self._inbox.get(timeout=0.05)  # unblocks a reader waiting on a full inbox
            except queue.Empty:
                pass
        self._pending.clear()

    def __enter__(self) -> "FleetSession":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Gateway(Client):
    """Client of the robot gateway (``rumbo-gateway``, default port 50054).

    Args:
        token: sent as ``authorization: Bearer <token>`` on every call (role ``observer``
            suffices for :meth:`list_robots` and :meth:`stream_state`; leases, control,
            control_fleet and stop need ``pilot``); None when the gateway runs with auth off.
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

    def set_pose(self, robot_id: str, pose: PoseLike, *, timeout: Optional[float] = None) -> None:
        """Places a robot in the map: it stands at ``pose`` (m, rad) now, and its odometry
        continues from there (an ARCOS robot; its states' ``pose_frame`` says it was
        placed). Role ``pilot``. FailedPrecondition for a robot whose pose is not the
        gateway's (a simulated or motion-capture one); InvalidArgument naming ``pose.x``,
        ``pose.y`` or ``pose.theta`` when not finite."""
        req = gateway_pb2.SetPoseRequest(robot_id=robot_id, pose=pose_proto(pose))
        call(self._stub.SetPose, req, **self._opts(timeout))

    def control(self, lease: Lease, *, timeout: Optional[float] = None) -> ControlSession:
        """Opens a ``Control`` stream for the lease's robot: use it as a context manager
        and send commands with :meth:`ControlSession.twist` and its siblings. ``timeout``
        bounds the whole stream (None: no deadline, as for :meth:`stream_state`)."""
        return ControlSession(self._stub, lease, timeout, self._opts(None)["metadata"])

    def control_fleet(
        self,
        leases: Union[Lease, Iterable[Lease]] = (),
        *,
        subscribe: Union[bool, Iterable[str]] = True,
        timeout: Optional[float] = None,
        buffer: int = 64,
    ) -> FleetSession:
        """Opens a ``ControlFleet`` stream to drive the leases' robots (real-time ones:
        a lock-step robot's commands are refused, FailedPrecondition, and go on
        :meth:`control`). Role ``pilot``. Use it as a context manager.

        Args:
            leases: the leases of the robots to command (more with
                :meth:`FleetSession.add_lease`).
            subscribe: True subscribes to the leased robots' updates at once, False to
                none, or the robot ids to subscribe to (leased or not).
            timeout: bounds the whole stream (None: no deadline).
            buffer: response messages buffered before the session stops reading.
        """
        leases = [leases] if isinstance(leases, Lease) else list(leases)
        if subscribe is True:
            ids = [lease.robot_id for lease in leases]
        elif subscribe is False:
            ids = []
        else:
            ids = list(subscribe)  # type: ignore[arg-type]
        return FleetSession(self._stub, leases, ids, timeout, self._opts(None)["metadata"], buffer)
