"""Client of ``rumbo.controller.v1.ControllerService``."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Optional, Union

from rumbo._base import Client, call, enum_name, enum_value, stream
from rumbo.common.v1 import robot_pb2, trajectory_pb2
from rumbo.controller.v1 import controller_pb2, controller_pb2_grpc
from rumbo.types import (
    Command,
    Pose,
    RobotState,
    Sample,
    TrajectoryLike,
    robot_state_proto,
    trajectory_proto,
)

ControllerLike = Union[str, controller_pb2.ControllerSpec, None]
"""A law by name (``"potential"``, ``"de_luca"``, ``"open_loop"``, ``"kanayama"``, with
their defaults), a full ``ControllerSpec`` message, or None for the server's default."""


def controller_spec(c: ControllerLike, output: Optional[str] = None) -> Optional[controller_pb2.ControllerSpec]:
    """A ``ControllerSpec`` from a law name (its defaults), or the message itself.

    ``output`` (``"wheel_torques"``, ``"wheel_speeds"``, ``"twist"``) sets what the law
    commands.
    """
    if c is None and output is None:
        return None
    if isinstance(c, controller_pb2.ControllerSpec):
        spec = controller_pb2.ControllerSpec()
        spec.CopyFrom(c)
    else:
        spec = controller_pb2.ControllerSpec()
        laws = {
            "potential": controller_pb2.PotentialLaw,
            "de_luca": controller_pb2.DeLucaLaw,
            "open_loop": controller_pb2.OpenLoopLaw,
            "kanayama": controller_pb2.KanayamaLaw,
        }
        if c is not None:
            if c not in laws:
                raise ValueError(f"controller: unknown law {c!r}; one of {sorted(laws)}")
            getattr(spec, c).CopyFrom(laws[c]())
    if output is not None:
        spec.output = enum_value(robot_pb2.CommandMode, output, "COMMAND_MODE_", "output")
    return spec


@dataclass(frozen=True)
class TrackingError:
    """Errors of the robot against its reference (m, rad); see the proto for signs."""

    position: float
    along_track: float
    cross_track: float
    heading: float

    @classmethod
    def from_proto(cls, e: controller_pb2.TrackingError) -> "TrackingError":
        return cls(e.position, e.along_track, e.cross_track, e.heading)


@dataclass
class StepResult:
    """One step of a law: the command to send (held for dt), the state to pass to the next
    step, the tracking error, and the next step's lookahead (s)."""

    command: Command
    state: controller_pb2.ControllerState
    error: TrackingError
    next_lookahead: float
    raw: controller_pb2.StepResponse = field(repr=False)


@dataclass
class FollowFeedback:
    """Progress of :meth:`Controller.follow` at one control step."""

    t: float
    pose: Pose
    reference: Sample
    error: TrackingError
    command: Command
    progress: float


@dataclass
class FollowResult:
    """How a follow ended: ``status`` ARRIVED, ABORTED or CANCELLED, with ``metrics``
    (``rumbo.controller.v1.FollowMetrics``)."""

    status: str
    reason: str
    metrics: controller_pb2.FollowMetrics

    @property
    def arrived(self) -> bool:
        return self.status == "ARRIVED"


class Controller(Client):
    """Client of the pilot (``rumbo-controller``, default port 50053)."""

    def __init__(self, address: "str | object", **kwargs: object) -> None:
        super().__init__(address, **kwargs)  # type: ignore[arg-type]
        self._stub = controller_pb2_grpc.ControllerServiceStub(self.channel)

    def step(
        self,
        robot: Union[RobotState, robot_pb2.RobotState, Pose],
        reference: Union[Sample, trajectory_pb2.TrajectorySample],
        dt: float = 0.1,
        controller: ControllerLike = None,
        state: Optional[controller_pb2.ControllerState] = None,
        lookahead_reference: Optional[Union[Sample, trajectory_pb2.TrajectorySample]] = None,
        *,
        output: Optional[str] = None,
        timeout: Optional[float] = None,
    ) -> StepResult:
        """Runs one step of a law for a caller that runs its own loop.

        Pass the returned ``state`` to the next call. Raises InvalidArgument naming the
        field on bad input.
        """
        req = controller_pb2.StepRequest(robot=robot_state_proto(robot), dt=dt)
        req.reference.CopyFrom(_sample_proto(reference))
        spec = controller_spec(controller, output)
        if spec is not None:
            req.controller.CopyFrom(spec)
        if state is not None:
            req.state.CopyFrom(state)
        if lookahead_reference is not None:
            req.lookahead_reference.CopyFrom(_sample_proto(lookahead_reference))
        r = call(self._stub.Step, req, **self._opts(timeout))
        return StepResult(
            command=Command.from_proto(r.command),
            state=r.state,
            error=TrackingError.from_proto(r.error),
            next_lookahead=r.next_lookahead,
            raw=r,
        )

    def follow(
        self,
        robot_id: str,
        trajectory: TrajectoryLike,
        controller: ControllerLike = None,
        rate_hz: float = 0.0,
        goal_tolerance: float = 0.0,
        max_position_error: float = 0.0,
        settle_time: float = 0.0,
        recording_path: str = "",
        *,
        output: Optional[str] = None,
        timeout: Optional[float] = None,
    ) -> Iterator[Union[FollowFeedback, FollowResult]]:
        """Has ``robot_id`` track ``trajectory``; yields a :class:`FollowFeedback` per
        control step and, last, the :class:`FollowResult`. Zero values mean the server's
        defaults (10 Hz, 5 cm, ...). Leaving the loop early cancels the call (the robot
        is stopped). ``timeout`` bounds the whole run (default: no deadline).

        ``recording_path`` asks the pilot to record the run on its host: a plain file name
        inside its ``controller.recording_dir`` (FailedPrecondition when it has none,
        InvalidArgument for an absolute path, ``..`` or an existing file).
        """
        req = controller_pb2.FollowRequest(
            robot_id=robot_id,
            rate_hz=rate_hz,
            goal_tolerance=goal_tolerance,
            max_position_error=max_position_error,
            settle_time=settle_time,
            recording_path=recording_path,
        )
        req.trajectory.CopyFrom(trajectory_proto(trajectory))
        spec = controller_spec(controller, output)
        if spec is not None:
            req.controller.CopyFrom(spec)
        responses = call(
            self._stub.Follow, req, timeout=timeout, metadata=self._opts(None)["metadata"]
        )
        for r in stream(responses):
            if r.HasField("feedback"):
                f = r.feedback
                yield FollowFeedback(
                    t=f.t,
                    pose=Pose.from_proto(f.pose),
                    reference=Sample.from_proto(f.reference),
                    error=TrackingError.from_proto(f.error),
                    command=Command.from_proto(f.command),
                    progress=f.progress,
                )
            if r.HasField("result"):
                yield FollowResult(
                    status=enum_name(controller_pb2.FollowStatus, r.result.status, "FOLLOW_STATUS_"),
                    reason=r.result.reason,
                    metrics=r.result.metrics,
                )


def _sample_proto(s: Union[Sample, trajectory_pb2.TrajectorySample]) -> trajectory_pb2.TrajectorySample:
    return s if isinstance(s, trajectory_pb2.TrajectorySample) else s.to_proto()


