"""Plain, typed values of the rumbo client, and their conversion to and from protobuf.

Points are ``(x, y)`` tuples in metres in the ``map`` frame; angles are radians,
counter-clockwise positive; times are seconds (docs/design.md, "Conventions"). Every result
keeps the protobuf message it came from in ``raw`` for fields this wrapper does not surface.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Generic, Optional, TypeVar, Union

from rumbo.common.v1 import geometry_pb2, robot_pb2, trajectory_pb2

Point = tuple[float, float]
"""A point or vector (m), ``(x, y)``."""

PointLike = Union[Sequence[float], geometry_pb2.Vec2]


# --------------------------------------------------------------------------- geometry


def to_point(p: PointLike) -> Point:
    """``(x, y)`` from a pair, a list or a ``Vec2``."""
    if isinstance(p, geometry_pb2.Vec2):
        return (p.x, p.y)
    x, y = p
    return (float(x), float(y))


def vec2(p: PointLike) -> geometry_pb2.Vec2:
    """A ``rumbo.common.v1.Vec2`` from a pair."""
    x, y = to_point(p)
    return geometry_pb2.Vec2(x=x, y=y)


def polygon(points: Iterable[PointLike]) -> geometry_pb2.Polygon:
    """A ``rumbo.common.v1.Polygon`` from its vertices (listed once)."""
    return geometry_pb2.Polygon(points=[vec2(p) for p in points])


def points_of(poly: geometry_pb2.Polygon) -> list[Point]:
    return [(p.x, p.y) for p in poly.points]


@dataclass(frozen=True)
class Pose:
    """A planar pose: position (m) and heading ``theta`` (rad)."""

    x: float
    y: float
    theta: float = 0.0

    def to_proto(self) -> geometry_pb2.Pose2:
        return geometry_pb2.Pose2(x=self.x, y=self.y, theta=self.theta)

    @classmethod
    def from_proto(cls, p: geometry_pb2.Pose2) -> "Pose":
        return cls(p.x, p.y, p.theta)


@dataclass
class Obstacle:
    """An obstacle: a simple polygon (m); ``id`` may be empty (the server names it)."""

    polygon: list[Point]
    id: str = ""

    def to_proto(self) -> geometry_pb2.Obstacle:
        return geometry_pb2.Obstacle(id=self.id, polygon=polygon(self.polygon))

    @classmethod
    def from_proto(cls, o: geometry_pb2.Obstacle) -> "Obstacle":
        return cls(points_of(o.polygon), o.id)


@dataclass
class Map:
    """A workspace: convex ``bounds`` and ``obstacles`` (m, ``map`` frame)."""

    id: str
    bounds: list[Point]
    obstacles: list[Obstacle] = field(default_factory=list)

    def to_proto(self) -> geometry_pb2.Map:
        return geometry_pb2.Map(
            id=self.id,
            bounds=polygon(self.bounds),
            obstacles=[o.to_proto() for o in self.obstacles],
        )

    @classmethod
    def from_proto(cls, m: geometry_pb2.Map) -> "Map":
        return cls(m.id, points_of(m.bounds), [Obstacle.from_proto(o) for o in m.obstacles])


MapLike = Union[Map, geometry_pb2.Map]


def map_proto(m: MapLike) -> geometry_pb2.Map:
    return m if isinstance(m, geometry_pb2.Map) else m.to_proto()


@dataclass(frozen=True)
class Footprint:
    """The robot's footprint: a disc of ``radius`` or a convex ``polygon`` in the robot
    frame (m), plus a safety ``margin``. ``Footprint()`` is a point robot."""

    radius: Optional[float] = None
    polygon: Optional[Sequence[Point]] = None
    margin: float = 0.0

    def to_proto(self) -> geometry_pb2.Footprint:
        if self.radius is not None and self.polygon is not None:
            raise ValueError("Footprint: give radius or polygon, not both")
        fp = geometry_pb2.Footprint(margin=self.margin)
        if self.polygon is not None:
            fp.polygon.CopyFrom(polygon(self.polygon))
        elif self.radius is not None:
            fp.radius = self.radius
        return fp


FootprintLike = Union[Footprint, geometry_pb2.Footprint, float]


def footprint_proto(fp: FootprintLike) -> geometry_pb2.Footprint:
    """A ``Footprint`` message from a Footprint, a message, or a radius (m)."""
    if isinstance(fp, geometry_pb2.Footprint):
        return fp
    if isinstance(fp, (int, float)):
        return Footprint(radius=float(fp)).to_proto()
    return fp.to_proto()


# --------------------------------------------------------------------------- trajectories


@dataclass(frozen=True)
class Sample:
    """One sample of a reference with exact derivatives (TrajectorySample)."""

    t: float
    x: float
    y: float
    theta: float
    v: float
    omega: float
    dx: float
    dy: float
    ddx: float
    ddy: float
    dv: float
    domega: float

    @classmethod
    def from_proto(cls, s: trajectory_pb2.TrajectorySample) -> "Sample":
        return cls(s.t, s.x, s.y, s.theta, s.v, s.omega, s.dx, s.dy, s.ddx, s.ddy, s.dv, s.domega)

    def to_proto(self) -> trajectory_pb2.TrajectorySample:
        return trajectory_pb2.TrajectorySample(
            t=self.t, x=self.x, y=self.y, theta=self.theta, v=self.v, omega=self.omega,
            dx=self.dx, dy=self.dy, ddx=self.ddx, ddy=self.ddy, dv=self.dv, domega=self.domega,
        )  # fmt: skip


@dataclass(frozen=True)
class Segment:
    """One cubic piece on ``[t0, t1]``: ``x(t) = cx[0] + cx[1] s + cx[2] s² + cx[3] s³``,
    ``s = t - t0``, and likewise ``y``."""

    t0: float
    t1: float
    cx: tuple[float, ...]
    cy: tuple[float, ...]

    def position(self, t: float) -> Point:
        s = t - self.t0
        return (
            sum(c * s**k for k, c in enumerate(self.cx)),
            sum(c * s**k for k, c in enumerate(self.cy)),
        )


@dataclass(frozen=True)
class Piece:
    """One piece of a trajectory timed by limits on ``[t0, t1]``: a motion (``x(t) = sum
    cx[k] s^k``, ``s = t - t0``, degree ≤ 6) or, when ``ctheta`` is not empty, an in-place
    turn at ``(cx[0], cy[0])`` with heading ``sum ctheta[k] s^k``."""

    t0: float
    t1: float
    cx: tuple[float, ...]
    cy: tuple[float, ...]
    ctheta: tuple[float, ...] = ()

    @property
    def is_turn(self) -> bool:
        return bool(self.ctheta)

    def position(self, t: float) -> Point:
        s = t - self.t0
        return (
            sum(c * s**k for k, c in enumerate(self.cx)),
            sum(c * s**k for k, c in enumerate(self.cy)),
        )


@dataclass(frozen=True)
class TrajectorySummary:
    """Figures of the continuous curve; ``min_clearance`` only when a map was given."""

    duration: float
    length: float
    max_speed: float
    max_turn_rate: float
    max_acceleration: float
    min_clearance: Optional[float]

    @classmethod
    def from_proto(cls, s: trajectory_pb2.TrajectorySummary) -> "TrajectorySummary":
        return cls(
            s.duration,
            s.length,
            s.max_speed,
            s.max_turn_rate,
            s.max_acceleration,
            s.min_clearance if s.HasField("min_clearance") else None,
        )


@dataclass
class TrajectoryResult:
    """A time-parametrised reference: samples, its exact form (``segments`` for a spline timed
    by a duration, ``pieces`` for one timed by limits) and summary.

    Pass it (or ``raw``) to :meth:`rumbo.Controller.follow`.
    """

    samples: list[Sample]
    segments: list[Segment]
    summary: TrajectorySummary
    pieces: list[Piece] = field(default_factory=list)
    repair_knots: int = 0
    unrepaired_min_clearance: Optional[float] = None
    raw: trajectory_pb2.Trajectory = field(default_factory=trajectory_pb2.Trajectory, repr=False)

    @classmethod
    def from_proto(cls, t: trajectory_pb2.Trajectory, **extra: Any) -> "TrajectoryResult":
        return cls(
            samples=[Sample.from_proto(s) for s in t.samples],
            segments=[Segment(g.t0, g.t1, tuple(g.cx), tuple(g.cy)) for g in t.segments],
            summary=TrajectorySummary.from_proto(t.summary),
            pieces=[Piece(p.t0, p.t1, tuple(p.cx), tuple(p.cy), tuple(p.ctheta)) for p in t.pieces],
            raw=t,
            **extra,
        )


@dataclass(frozen=True)
class Epicycle:
    """The thesis's test curve (4.1)-(4.2):
    ``x = cx + a1 cos(w1 t + phi1) + a2 cos(w2 t + phi2)``, ``y`` likewise with sin."""

    a1: float
    a2: float
    w1: float
    w2: float
    phi1: float = 0.0
    phi2: float = 0.0
    center: Point = (0.0, 0.0)

    def to_proto(self) -> trajectory_pb2.ReferenceCurve:
        return trajectory_pb2.ReferenceCurve(
            epicycle=trajectory_pb2.Epicycle(
                a1=self.a1, a2=self.a2, w1=self.w1, w2=self.w2,
                phi1=self.phi1, phi2=self.phi2, center=vec2(self.center),
            )
        )  # fmt: skip

    def position(self, t: float) -> Point:
        """The exact position at ``t`` (for checking samples)."""
        u1, u2 = self.w1 * t + self.phi1, self.w2 * t + self.phi2
        return (
            self.center[0] + self.a1 * math.cos(u1) + self.a2 * math.cos(u2),
            self.center[1] + self.a1 * math.sin(u1) + self.a2 * math.sin(u2),
        )


@dataclass(frozen=True)
class Circle:
    """``p(t) = center + radius (cos(angular_rate t + phase), sin(...))``."""

    radius: float
    angular_rate: float
    center: Point = (0.0, 0.0)
    phase: float = 0.0

    def to_proto(self) -> trajectory_pb2.ReferenceCurve:
        return trajectory_pb2.ReferenceCurve(
            circle=trajectory_pb2.Circle(
                center=vec2(self.center), radius=self.radius,
                angular_rate=self.angular_rate, phase=self.phase,
            )
        )  # fmt: skip


@dataclass(frozen=True)
class Line:
    """``p(t) = start + speed t (cos heading, sin heading)``."""

    speed: float
    heading: float = 0.0
    start: Point = (0.0, 0.0)

    def to_proto(self) -> trajectory_pb2.ReferenceCurve:
        return trajectory_pb2.ReferenceCurve(
            line=trajectory_pb2.Line(start=vec2(self.start), heading=self.heading, speed=self.speed)
        )


Curve = Union[Epicycle, Circle, Line, trajectory_pb2.ReferenceCurve]


# --------------------------------------------------------------------------- robots


@dataclass(frozen=True)
class RobotState:
    """A robot's state at time ``t`` (s, robot clock)."""

    robot_id: str
    t: float
    pose: Pose
    v: float = 0.0
    omega: float = 0.0
    wheel_speeds: Point = (0.0, 0.0)
    wheel_torques: Point = (0.0, 0.0)
    source: str = "UNSPECIFIED"

    @classmethod
    def from_proto(cls, s: robot_pb2.RobotState) -> "RobotState":
        return cls(
            robot_id=s.robot_id,
            t=s.t,
            pose=Pose.from_proto(s.pose),
            v=s.v,
            omega=s.omega,
            wheel_speeds=(s.wheel_speeds.left, s.wheel_speeds.right),
            wheel_torques=(s.wheel_torques.left, s.wheel_torques.right),
            source=robot_pb2.PoseSource.Name(s.source).removeprefix("POSE_SOURCE_"),
        )

    def to_proto(self) -> robot_pb2.RobotState:
        return robot_pb2.RobotState(
            robot_id=self.robot_id,
            t=self.t,
            pose=self.pose.to_proto(),
            v=self.v,
            omega=self.omega,
            wheel_speeds=robot_pb2.WheelPair(left=self.wheel_speeds[0], right=self.wheel_speeds[1]),
            wheel_torques=robot_pb2.WheelPair(
                left=self.wheel_torques[0], right=self.wheel_torques[1]
            ),
            source=robot_pb2.PoseSource.Value("POSE_SOURCE_" + self.source),
        )


@dataclass(frozen=True)
class Command:
    """A motion command: ``mode`` is ``"wheel_torques"`` (N·m, left/right),
    ``"wheel_speeds"`` (rad/s, left/right) or ``"twist"`` (v m/s, omega rad/s), held for
    ``hold`` seconds; ``values`` is the pair."""

    mode: str
    values: Point
    hold: float

    @classmethod
    def from_proto(cls, c: robot_pb2.MotionCommand) -> "Command":
        mode = c.WhichOneof("command") or ""
        if mode == "twist":
            values = (c.twist.v, c.twist.omega)
        elif mode:
            pair = getattr(c, mode)
            values = (pair.left, pair.right)
        else:
            values = (0.0, 0.0)
        return cls(mode, values, c.hold)

    def to_proto(self) -> robot_pb2.MotionCommand:
        a, b = self.values
        if self.mode == "twist":
            return robot_pb2.MotionCommand(twist=robot_pb2.Twist(v=a, omega=b), hold=self.hold)
        if self.mode in ("wheel_speeds", "wheel_torques"):
            pair = robot_pb2.WheelPair(left=a, right=b)
            return robot_pb2.MotionCommand(hold=self.hold, **{self.mode: pair})
        raise ValueError(f"Command.mode: {self.mode!r} is not twist, wheel_speeds or wheel_torques")


R = TypeVar("R")


class CommandShortcuts(Generic[R]):
    """``twist``, ``wheel_speeds`` and ``wheel_torques`` for a session whose ``_apply``
    sends one :class:`Command` and answers what the session answers (an ``R``)."""

    def _apply(self, command: Command) -> R:
        raise NotImplementedError

    def twist(self, v: float, omega: float, hold: float) -> R:
        """Forward speed ``v`` (m/s) and turn rate ``omega`` (rad/s) for ``hold`` s."""
        return self._apply(Command("twist", (v, omega), hold))

    def wheel_speeds(self, left: float, right: float, hold: float) -> R:
        """Wheel speeds (rad/s) for ``hold`` s."""
        return self._apply(Command("wheel_speeds", (left, right), hold))

    def wheel_torques(self, left: float, right: float, hold: float) -> R:
        """Wheel torques (N·m) for ``hold`` s (a robot that takes torques)."""
        return self._apply(Command("wheel_torques", (left, right), hold))


def robot_state_proto(s: Union[RobotState, robot_pb2.RobotState, Pose]) -> robot_pb2.RobotState:
    if isinstance(s, robot_pb2.RobotState):
        return s
    if isinstance(s, Pose):
        return robot_pb2.RobotState(pose=s.to_proto())
    return s.to_proto()


TrajectoryLike = Union[TrajectoryResult, trajectory_pb2.Trajectory]


def trajectory_proto(t: TrajectoryLike) -> trajectory_pb2.Trajectory:
    return t if isinstance(t, trajectory_pb2.Trajectory) else t.raw
