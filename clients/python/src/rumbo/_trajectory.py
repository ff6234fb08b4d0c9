"""Client of ``rumbo.trajectory.v1.TrajectoryService``."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Optional, Union

from rumbo._base import Client, call, enum_value
from rumbo.common.v1 import trajectory_pb2 as common_trajectory_pb2
from rumbo.trajectory.v1 import trajectory_pb2, trajectory_pb2_grpc
from rumbo.types import (
    Curve,
    FootprintLike,
    MapLike,
    PointLike,
    TrajectoryResult,
    footprint_proto,
    map_proto,
    vec2,
)


@dataclass(frozen=True)
class Limits:
    """Motion limits (0 = unset); the trajectory gets the fastest timing along its path that
    respects every limit set, from rest to rest (``max_acceleration`` is required).
    ``max_wheel_speed`` (rad/s) needs ``wheel_radius`` and ``half_track``;
    ``max_angular_acceleration`` (rad/s²) bounds in-place turns."""

    max_speed: float = 0.0
    max_acceleration: float = 0.0
    max_turn_rate: float = 0.0
    max_wheel_speed: float = 0.0
    wheel_radius: float = 0.0
    half_track: float = 0.0
    max_angular_acceleration: float = 0.0

    def to_proto(self) -> trajectory_pb2.Limits:
        return trajectory_pb2.Limits(
            max_speed=self.max_speed,
            max_acceleration=self.max_acceleration,
            max_turn_rate=self.max_turn_rate,
            max_wheel_speed=self.max_wheel_speed,
            wheel_radius=self.wheel_radius,
            half_track=self.half_track,
            max_angular_acceleration=self.max_angular_acceleration,
        )


class Trajectory(Client):
    """Client of the navigator (``rumbo-trajectory``, default port 50052).

    Its methods return :class:`~rumbo.TrajectoryResult`.
    """

    def __init__(self, address: "str | object", **kwargs: object) -> None:
        super().__init__(address, **kwargs)  # type: ignore[arg-type]
        self._stub = trajectory_pb2_grpc.TrajectoryServiceStub(self.channel)

    def generate(
        self,
        waypoints: Sequence[PointLike],
        duration: Optional[float] = None,
        limits: Optional[Union[Limits, trajectory_pb2.Limits]] = None,
        spline: str = "clamped",
        sample_period: float = 0.1,
        map: Optional[MapLike] = None,
        footprint: Optional[FootprintLike] = None,
        *,
        knot_spacing: str = "chord_length",
        clearance_policy: str = "repair",
        merge_repeated_waypoints: bool = False,
        start_heading: Optional[float] = None,
        end_heading: Optional[float] = None,
        timeout: Optional[float] = None,
    ) -> TrajectoryResult:
        """Fits a cubic spline through ``waypoints`` (m) and times it.

        Give exactly one of ``duration`` (s) or ``limits``. ``spline`` is ``"clamped"``
        (at rest at both ends), ``"natural"`` or ``"not_a_knot"``. With ``map`` (and
        ``footprint``) the curve's clearance is checked, and by default repaired. With
        ``limits``, ``start_heading`` and ``end_heading`` (rad) add in-place turns at the ends,
        and the result's exact form is ``pieces`` instead of ``segments``.

        Raises:
            InvalidArgument: too few or repeated waypoints, bad timing, period, map...
            FailedPrecondition: the curve cannot be made clear of the obstacles.
        """
        if (duration is None) == (limits is None):
            raise ValueError("generate: give exactly one of duration= or limits=")
        req = trajectory_pb2.GenerateRequest(
            waypoints=[vec2(p) for p in waypoints],
            spline=enum_value(trajectory_pb2.SplineType, spline, "SPLINE_TYPE_", "spline"),
            knot_spacing=enum_value(
                trajectory_pb2.KnotSpacing, knot_spacing, "KNOT_SPACING_", "knot_spacing"
            ),
            sample_period=sample_period,
            clearance_policy=enum_value(
                trajectory_pb2.ClearancePolicy, clearance_policy, "CLEARANCE_POLICY_", "clearance_policy"
            ),
            merge_repeated_waypoints=merge_repeated_waypoints,
        )
        if start_heading is not None:
            req.start_heading = start_heading
        if end_heading is not None:
            req.end_heading = end_heading
        if duration is not None:
            req.duration = duration
        else:
            assert limits is not None
            req.limits.CopyFrom(limits if isinstance(limits, trajectory_pb2.Limits) else limits.to_proto())
        if map is not None:
            req.map.CopyFrom(map_proto(map))
        if footprint is not None:
            req.footprint.CopyFrom(footprint_proto(footprint))
        r = call(self._stub.Generate, req, **self._opts(timeout))
        return TrajectoryResult.from_proto(
            r.trajectory,
            repair_knots=r.repair_knots,
            unrepaired_min_clearance=(
                r.unrepaired_min_clearance if r.HasField("unrepaired_min_clearance") else None
            ),
        )

    def reference(
        self,
        curve: Curve,
        duration: float,
        sample_period: float = 0.1,
        *,
        timeout: Optional[float] = None,
    ) -> TrajectoryResult:
        """Samples an analytic curve (:class:`~rumbo.Epicycle`, :class:`~rumbo.Circle`,
        :class:`~rumbo.Line`) over ``duration`` seconds with exact derivatives."""
        proto = curve if isinstance(curve, common_trajectory_pb2.ReferenceCurve) else curve.to_proto()
        req = trajectory_pb2.ReferenceRequest(duration=duration, sample_period=sample_period)
        req.curve.CopyFrom(proto)
        r = call(self._stub.Reference, req, **self._opts(timeout))
        return TrajectoryResult.from_proto(r.trajectory)
