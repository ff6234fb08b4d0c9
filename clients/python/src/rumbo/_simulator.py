"""Client of ``rumbo.simulator.v1.SimulatorService``: spawn, list, reset and delete
simulated robots, and drive a lock-step robot step by step (:meth:`Simulator.connect`).

``ConnectFleet`` (the gateway's link to a fleet) is not wrapped: drive real-time robots
through the gateway (:meth:`rumbo.Gateway.control`, :meth:`rumbo.Gateway.control_fleet`),
or use the generated ``rumbo.simulator.v1.simulator_pb2_grpc`` stub.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Optional, Union

from rumbo._base import Client, Requests, call, enum_name, enum_value, stream
from rumbo.common.v1 import geometry_pb2, robot_pb2
from rumbo.errors import FailedPrecondition, NotFound
from rumbo.simulator.v1 import simulator_pb2, simulator_pb2_grpc
from rumbo.types import (
    Command,
    CommandShortcuts,
    FootprintLike,
    MapLike,
    Pose,
    RobotState,
    footprint_proto,
    map_proto,
)

PoseLike = Union[Pose, geometry_pb2.Pose2, Sequence[float]]
"""A pose: a :class:`Pose`, a ``Pose2`` message, ``(x, y)`` or ``(x, y, theta)`` (m, rad)."""

ParamsLike = Union[robot_pb2.RobotParams, Mapping[str, float]]
"""Robot parameters: a full ``RobotParams`` message (sent as is), or a mapping of
overrides of the AmigoBot's (e.g. ``{"mass": 4.0}``; see :data:`AMIGOBOT`)."""

AMIGOBOT = robot_pb2.RobotParams(mass=3.6, inertia=0.04, com_offset=0.0, wheel_radius=0.05, half_track=0.09)
"""The AmigoBot's parameters as ``rumbo.common.v1.RobotParams`` documents them (limits
0: the server's defaults, 10 rad/s and 0.8 N·m). A ``params=`` mapping overrides these."""


def pose_proto(p: PoseLike, what: str = "pose") -> geometry_pb2.Pose2:
    """A ``Pose2`` from a :class:`Pose`, a message, ``(x, y)`` or ``(x, y, theta)``."""
    if isinstance(p, geometry_pb2.Pose2):
        return p
    if isinstance(p, Pose):
        return p.to_proto()
    values = [float(v) for v in p]
    if len(values) not in (2, 3):
        raise ValueError(f"{what}: give (x, y) or (x, y, theta), not {len(values)} values")
    return geometry_pb2.Pose2(x=values[0], y=values[1], theta=values[2] if len(values) == 3 else 0.0)


def params_proto(p: ParamsLike) -> robot_pb2.RobotParams:
    """A ``RobotParams`` message: the message itself, or :data:`AMIGOBOT` with the
    mapping's overrides (unknown names are a ValueError)."""
    if isinstance(p, robot_pb2.RobotParams):
        return p
    out = robot_pb2.RobotParams()
    out.CopyFrom(AMIGOBOT)
    names = [f.name for f in robot_pb2.RobotParams.DESCRIPTOR.fields]
    for name, value in p.items():
        if name not in names:
            raise ValueError(f"params: unknown {name!r}; one of {names}")
        setattr(out, name, float(value))
    return out


@dataclass(frozen=True)
class PoseNoise:
    """The motion-capture model of a robot's pose observations (``PoseNoise``): position
    and heading noise (standard deviations, m and rad), ``latency`` (s, robot time),
    ``dropout_probability`` in [0, 1), frame rate ``rate_hz`` (0: the default, 120) and
    position quantisation ``resolution`` (m, 0: none). A robot spawned with a noise model
    also gets odometry with systematic errors, which drifts."""

    position_stddev: float = 0.0
    heading_stddev: float = 0.0
    latency: float = 0.0
    dropout_probability: float = 0.0
    rate_hz: float = 0.0
    resolution: float = 0.0

    def to_proto(self) -> simulator_pb2.PoseNoise:
        return simulator_pb2.PoseNoise(
            position_stddev=self.position_stddev, heading_stddev=self.heading_stddev,
            latency=self.latency, dropout_probability=self.dropout_probability,
            rate_hz=self.rate_hz, resolution=self.resolution,
        )  # fmt: skip


@dataclass(frozen=True)
class Slope:
    """A tilted floor: inclination ``angle`` (rad, in [0, pi/2)) and the ``downhill``
    direction of steepest descent in the ``map`` frame (rad)."""

    angle: float
    downhill: float = 0.0

    def to_proto(self) -> simulator_pb2.Slope:
        return simulator_pb2.Slope(angle=self.angle, downhill=self.downhill)


@dataclass
class SimRobotInfo:
    """A robot as the simulator lists it; ``truth`` is its exact state now (source
    TRUTH), ``pose`` a shortcut to ``truth.pose``. ``model``, ``input_mode`` and ``clock``
    are enum names (``"DYNAMIC"``, ``"WHEEL_SPEED"``, ``"LOCKSTEP"``, ...)."""

    robot_id: str
    params: robot_pb2.RobotParams
    model: str
    input_mode: str
    clock: str
    truth: RobotState
    collided: bool
    raw: simulator_pb2.RobotInfo = field(repr=False)

    @property
    def pose(self) -> Pose:
        return self.truth.pose

    @classmethod
    def from_proto(cls, r: simulator_pb2.RobotInfo) -> "SimRobotInfo":
        return cls(
            robot_id=r.robot_id,
            params=r.params,
            model=enum_name(simulator_pb2.Model, r.model, "MODEL_"),
            input_mode=enum_name(simulator_pb2.InputMode, r.input_mode, "INPUT_MODE_"),
            clock=enum_name(simulator_pb2.Clock, r.clock, "CLOCK_"),
            truth=RobotState.from_proto(r.truth),
            collided=r.collided,
            raw=r,
        )


@dataclass
class SimStep:
    """The answer to one lock-step actuation (:meth:`LockstepSession.step`): the
    observations of the step in the order the simulator sends them -- the motion-capture
    frames delivered during the hold (capture order; with latency or dropouts there may
    be none), then ODOMETRY and, if the session includes truth, TRUTH, both at the end of
    the hold."""

    observations: list[RobotState]
    collided: bool
    raw: list[simulator_pb2.ConnectResponse] = field(repr=False)

    @property
    def mocap(self) -> list[RobotState]:
        """The motion-capture frames (pose only: ``v``, ``omega`` are 0)."""
        return [o for o in self.observations if o.source == "MOCAP"]

    @property
    def odometry(self) -> RobotState:
        """The robot's dead reckoning at the end of the hold (with its measured twist)."""
        return next(o for o in self.observations if o.source == "ODOMETRY")

    @property
    def truth(self) -> Optional[RobotState]:
        """The exact state at the end of the hold (None unless the session includes truth)."""
        return next((o for o in self.observations if o.source == "TRUTH"), None)

    @property
    def t(self) -> float:
        """The robot's clock at the end of the hold (s)."""
        return self.observations[-1].t




class LockstepSession(CommandShortcuts["SimStep"]):
    """One ``Connect`` stream of one lock-step robot (:meth:`Simulator.connect`): each
    :meth:`step` advances the robot's clock by the command's hold and returns what was
    observed during it (:class:`SimStep`). The same spawn request (seed included) and the
    same steps give the same observations, bit for bit.

    It assumes this stream is the robot's only actuator: the steps another stream makes
    the robot take would also be observed here. An error (e.g.
    :class:`~rumbo.InvalidArgument` naming ``command.hold``, :class:`~rumbo.NotFound`
    once the robot is deleted) raises and ends the stream. Leaving the ``with`` block (or
    :meth:`close`) half-closes it; the robot stays where it is.
    """

    def __init__(self, stub: Any, robot_id: str, include_truth: bool, timeout: Optional[float], metadata: Any) -> None:
        self.robot_id = robot_id
        self.include_truth = include_truth
        self._last = "TRUTH" if include_truth else "ODOMETRY"
        self._requests: Requests[simulator_pb2.ConnectRequest] = Requests()
        # The first message names the robot and only subscribes (no command).
        self._requests.put(simulator_pb2.ConnectRequest(robot_id=robot_id, include_truth=include_truth))
        self._replies = stream(stub.Connect(iter(self._requests), timeout=timeout, metadata=metadata))
        self._closed = False

    def step(self, command: Union[Command, robot_pb2.MotionCommand]) -> SimStep:
        """Applies ``command`` for its hold (s, in (0, 10]) and returns the step's
        observations."""
        if self._closed:
            raise RuntimeError("the lock-step session is closed")
        c = command if isinstance(command, robot_pb2.MotionCommand) else command.to_proto()
        self._requests.put(simulator_pb2.ConnectRequest(command=c, include_truth=self.include_truth))
        raw: list[simulator_pb2.ConnectResponse] = []
        try:
            for r in self._replies:
                raw.append(r)
                if robot_pb2.PoseSource.Name(r.observation.source) == "POSE_SOURCE_" + self._last:
                    break
            else:
                raise RuntimeError("the simulator ended the Connect stream")
        except BaseException:
            self.close()
            raise
        return SimStep([RobotState.from_proto(r.observation) for r in raw], raw[-1].collided, raw)

    _apply = step

    def close(self) -> None:
        """Half-closes the stream; the simulator ends it after the last answer."""
        if self._closed:
            return
        self._closed = True
        self._requests.end()
        try:
            for _ in self._replies:
                pass
        except Exception:
            pass  # an error after the last step (e.g. the robot was deleted) changes nothing

    def __enter__(self) -> "LockstepSession":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Simulator(Client):
    """Client of the robot simulator (``rumbo-simulator``, default port 50055)."""

    def __init__(self, address: "str | object", **kwargs: object) -> None:
        super().__init__(address, **kwargs)  # type: ignore[arg-type]
        self._stub = simulator_pb2_grpc.SimulatorServiceStub(self.channel)

    def spawn_robot(
        self,
        robot_id: str = "",
        pose: Optional[PoseLike] = None,
        *,
        clock: str = "lockstep",
        model: str = "dynamic",
        input_mode: str = "wheel_speed",
        params: Optional[ParamsLike] = None,
        noise: Optional[Union[PoseNoise, simulator_pb2.PoseNoise]] = None,
        slope: Optional[Union[Slope, simulator_pb2.Slope]] = None,
        seed: int = 0,
        map: Optional[MapLike] = None,
        footprint: Optional[FootprintLike] = None,
        velocity_loop_bandwidth: float = 0.0,
        timeout: Optional[float] = None,
    ) -> str:
        """Creates a robot and returns its id (``robot_id`` empty: the server picks one).

        Args:
            robot_id: 1-128 characters of ``[A-Za-z0-9._-]``, or ``""``.
            pose: the initial pose (m, rad); None is the origin, heading 0.
            clock: ``"lockstep"`` (time advances only by each actuation's hold) or
                ``"realtime"`` (wall time).
            model: ``"dynamic"`` (2.15) or ``"kinematic"`` (2.17).
            input_mode: ``"wheel_speed"`` (the robot's own velocity loop; twists are
                mapped to wheel speeds) or ``"torque"`` (dynamic model only).
            params: see :data:`ParamsLike`; None is the AmigoBot.
            noise: the motion-capture model; None observes exactly at 120 Hz.
            slope: a tilted floor; None is level.
            seed: seed of the noise and dropouts (a reset restarts them from it).
            map: obstacles and bounds that stop the robot when its footprint touches them.
            footprint: the robot's collision footprint (None: a disc of 0.18 m).
            velocity_loop_bandwidth: of the wheel velocity loop (rad/s; 0: default 20).

        Raises:
            InvalidArgument: a bad parameter or a colliding pose (the message names the
                field, e.g. ``initial_pose.x``, ``params.mass``, ``noise.latency``).
            AlreadyExists: the id is taken.
            ValueError: an unknown ``clock``, ``model``, ``input_mode`` or params name.
        """
        req = simulator_pb2.SpawnRobotRequest(
            robot_id=robot_id,
            model=enum_value(simulator_pb2.Model, model, "MODEL_", "model"),
            input_mode=enum_value(simulator_pb2.InputMode, input_mode, "INPUT_MODE_", "input_mode"),
            clock=enum_value(simulator_pb2.Clock, clock, "CLOCK_", "clock"),
            seed=seed,
            velocity_loop_bandwidth=velocity_loop_bandwidth,
        )
        if pose is not None:
            req.initial_pose.CopyFrom(pose_proto(pose, "pose"))
        if params is not None:
            req.params.CopyFrom(params_proto(params))
        if noise is not None:
            req.noise.CopyFrom(noise if isinstance(noise, simulator_pb2.PoseNoise) else noise.to_proto())
        if slope is not None:
            req.slope.CopyFrom(slope if isinstance(slope, simulator_pb2.Slope) else slope.to_proto())
        if map is not None:
            req.map.CopyFrom(map_proto(map))
        if footprint is not None:
            req.footprint.CopyFrom(footprint_proto(footprint))
        return call(self._stub.SpawnRobot, req, **self._opts(timeout)).robot_id

    def delete_robot(self, robot_id: str, *, timeout: Optional[float] = None) -> None:
        """Removes a robot (its Connect streams end with NOT_FOUND). NotFound for an
        unknown id."""
        call(self._stub.DeleteRobot, simulator_pb2.DeleteRobotRequest(robot_id=robot_id), **self._opts(timeout))

    def list_robots(
        self, robot_ids: Optional[Iterable[str]] = None, *, timeout: Optional[float] = None
    ) -> list[SimRobotInfo]:
        """The robots, ordered by id; with ``robot_ids``, only those (unknown ids are
        left out)."""
        req = simulator_pb2.ListRobotsRequest(robot_ids=list(robot_ids or []))
        r = call(self._stub.ListRobots, req, **self._opts(timeout))
        return [SimRobotInfo.from_proto(i) for i in r.robots]

    def get_robot(self, robot_id: str, *, timeout: Optional[float] = None) -> SimRobotInfo:
        """One robot (:meth:`list_robots` of its id); NotFound when there is none."""
        robots = self.list_robots([robot_id], timeout=timeout)
        if not robots:
            raise NotFound(f"robot {robot_id!r} not found")
        return robots[0]

    def reset(self, robot_id: str, pose: Optional[PoseLike] = None, *, timeout: Optional[float] = None) -> None:
        """Puts the robot back at ``pose`` (None: its initial pose), at rest, with its
        clock at 0, not collided, its odometry restarted at that pose and its noise
        restarted from its seed.

        Raises:
            NotFound: unknown robot.
            InvalidArgument: a non-finite (``pose.x``, ...) or colliding (``pose``) pose.
        """
        req = simulator_pb2.ResetRequest(robot_id=robot_id)
        if pose is not None:
            req.pose.CopyFrom(pose_proto(pose, "pose"))
        call(self._stub.Reset, req, **self._opts(timeout))

    def connect(
        self, robot_id: str, *, include_truth: bool = False, timeout: Optional[float] = None
    ) -> LockstepSession:
        """Opens a ``Connect`` stream to a lock-step robot: use it as a context manager
        and step the robot with :meth:`LockstepSession.twist` and its siblings.
        ``include_truth`` adds the exact state (TRUTH) to every step's observations;
        ``timeout`` bounds the whole stream (None: no deadline).

        Raises:
            NotFound: unknown robot.
            FailedPrecondition: a real-time robot (drive those through the gateway).
        """
        robot = self.get_robot(robot_id)
        if robot.clock != "LOCKSTEP":
            raise FailedPrecondition(
                f"robot {robot_id!r} runs in real time (clock {robot.clock}): connect() steps lock-step "
                "robots; drive real-time ones through the gateway (Gateway.control, Gateway.control_fleet)"
            )
        return LockstepSession(self._stub, robot_id, include_truth, timeout, self._opts(None)["metadata"])
