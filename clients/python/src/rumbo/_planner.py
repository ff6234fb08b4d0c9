"""Client of ``rumbo.planner.v1.PlannerService``."""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Optional, Union

from rumbo._base import Client, call, enum_name, enum_value, stream
from rumbo.errors import RumboError
from rumbo.common.v1 import geometry_pb2
from rumbo.controller.v1 import controller_pb2
from rumbo.planner.v1 import planner_pb2, planner_pb2_grpc
from rumbo.trajectory.v1 import trajectory_pb2
from rumbo.types import (
    FootprintLike,
    Map,
    MapLike,
    Point,
    PointLike,
    Pose,
    TrajectorySummary,
    footprint_proto,
    map_proto,
    points_of,
    vec2,
)


@dataclass(frozen=True)
class MapInfo:
    """Facts about a stored map; ``version`` changes on every put."""

    id: str
    version: int
    obstacle_count: int
    vertex_count: int

    @classmethod
    def from_proto(cls, i: planner_pb2.MapInfo) -> "MapInfo":
        return cls(i.id, i.version, i.obstacle_count, i.vertex_count)


@dataclass(frozen=True)
class PlanStats:
    """How a plan was computed: the search that ran (``"mesh"``, ``"dijkstra"`` or
    ``"a_star"``), graph and mesh sizes (the graph's 0 until a plan asks for it), nodes
    expanded, times (s: the build is grow + mesh + graph), cache hit, memory (bytes)."""

    nodes: int
    edges: int
    expanded: int
    build_time: float
    search_time: float
    cache_hit: bool
    algorithm: str = "mesh"
    grow_time: float = 0.0
    mesh_time: float = 0.0
    graph_time: float = 0.0
    mesh_vertices: int = 0
    mesh_triangles: int = 0
    memory_bytes: int = 0

    @classmethod
    def from_proto(cls, s: planner_pb2.PlanStats) -> "PlanStats":
        name = planner_pb2.Algorithm.Name(s.algorithm)[len("ALGORITHM_"):].lower()
        return cls(
            s.nodes,
            s.edges,
            s.expanded,
            s.build_time,
            s.search_time,
            s.cache_hit,
            "mesh" if name == "unspecified" else name,
            s.grow_time,
            s.mesh_time,
            s.graph_time,
            s.mesh_vertices,
            s.mesh_triangles,
            s.memory_bytes,
        )


@dataclass(frozen=True)
class Graph:
    """The visibility graph: node positions and edges ``(from, to, length)``."""

    nodes: list[Point]
    edges: list[tuple[int, int, float]]


@dataclass
class PlanResult:
    """The answer of :meth:`Planner.plan`.

    ``found`` is False (and ``reason`` says why) when no collision-free path exists: that
    is an answer, not an error. ``path`` runs from start to goal.
    """

    outcome: str
    reason: str
    path: list[Point]
    length: float
    stats: PlanStats
    map_version: int
    inflated_obstacles: dict[str, list[list[Point]]]
    free_bounds: list[Point]
    graph: Optional[Graph]
    raw: planner_pb2.PlanResponse = field(repr=False)

    @property
    def found(self) -> bool:
        return self.outcome == "FOUND"

    @classmethod
    def from_proto(cls, r: planner_pb2.PlanResponse, include_graph: bool) -> "PlanResult":
        graph = None
        if include_graph or r.HasField("graph"):
            graph = Graph(
                [(n.x, n.y) for n in r.graph.nodes],
                [(e.from_node, e.to_node, e.length) for e in r.graph.edges],
            )
        return cls(
            outcome=enum_name(planner_pb2.PlanOutcome, r.outcome, "PLAN_OUTCOME_"),
            reason=r.reason,
            path=points_of_vecs(r.path.waypoints),
            length=r.path.length,
            stats=PlanStats.from_proto(r.stats),
            map_version=r.map_version,
            inflated_obstacles={
                o.obstacle_id: [points_of(p) for p in o.parts] for o in r.inflated_obstacles
            },
            free_bounds=points_of(r.free_bounds),
            graph=graph,
            raw=r,
        )


def points_of_vecs(vs: Iterable[geometry_pb2.Vec2]) -> list[Point]:
    return [(v.x, v.y) for v in vs]


@dataclass
class MissionEvent:
    """One event of :meth:`Planner.navigate`.

    ``kind`` is one of ``planned``, ``trajectory_ready``, ``following``, ``replanning``,
    ``arrived``, ``failed``; the fields that kind carries are set, the others are None.
    ``feedback`` and ``result`` are the controller's messages
    (``rumbo.controller.v1.FollowFeedback`` / ``FollowResult``). A ``replanning`` after the
    pilot's reactive layer stopped the robot carries ``sensed_obstacle``: the polygon the
    mission added to its local layer.
    """

    elapsed: float
    kind: str
    path: Optional[list[Point]] = None
    length: Optional[float] = None
    stats: Optional[PlanStats] = None
    attempt: Optional[int] = None
    summary: Optional[TrajectorySummary] = None
    repair_knots: Optional[int] = None
    feedback: Optional[controller_pb2.FollowFeedback] = None
    result: Optional[controller_pb2.FollowResult] = None
    reason: Optional[str] = None
    pose: Optional[Pose] = None
    sensed_obstacle: Optional[list[Point]] = None
    raw: Optional[planner_pb2.MissionEvent] = field(default=None, repr=False)

    @property
    def done(self) -> bool:
        return self.kind in ("arrived", "failed")

    @classmethod
    def from_proto(cls, e: planner_pb2.MissionEvent) -> "MissionEvent":
        kind = e.WhichOneof("event") or ""
        ev = cls(elapsed=e.elapsed, kind=kind, raw=e)
        if kind == "planned":
            ev.path = points_of_vecs(e.planned.path.waypoints)
            ev.length = e.planned.path.length
            ev.stats = PlanStats.from_proto(e.planned.stats)
            ev.attempt = e.planned.attempt
        elif kind == "trajectory_ready":
            ev.summary = TrajectorySummary.from_proto(e.trajectory_ready.summary)
            ev.repair_knots = e.trajectory_ready.repair_knots
        elif kind == "following":
            ev.feedback = e.following.feedback
        elif kind == "replanning":
            ev.reason = e.replanning.reason
            ev.pose = Pose.from_proto(e.replanning.pose)
            ev.attempt = e.replanning.attempt
            if e.replanning.HasField("sensed_obstacle"):
                ev.sensed_obstacle = points_of_vecs(e.replanning.sensed_obstacle.points)
        elif kind == "arrived":
            ev.result = e.arrived.result
        elif kind == "failed":
            ev.reason = e.failed.reason
            ev.result = e.failed.result if e.failed.HasField("result") else None
        return ev


MapSource = Union[str, MapLike]
"""A stored map's id, or an inline map."""


class Planner(Client):
    """Client of the mission planner (``rumbo-planner``, default port 50051).

    >>> with Planner("127.0.0.1:50051") as planner:
    ...     result = planner.plan(bench.map, bench.start, bench.goal)
    ...     print(result.length, result.path)
    """

    def __init__(self, address: "str | object", **kwargs: object) -> None:
        super().__init__(address, **kwargs)  # type: ignore[arg-type]
        self._stub = planner_pb2_grpc.PlannerServiceStub(self.channel)

    def put_map(self, m: MapLike, *, timeout: Optional[float] = None) -> MapInfo:
        """Stores ``m`` under its id (replacing any earlier one)."""
        r = call(self._stub.PutMap, planner_pb2.PutMapRequest(map=map_proto(m)), **self._opts(timeout))
        return MapInfo.from_proto(r.info)

    def get_map(self, map_id: str, *, timeout: Optional[float] = None) -> tuple[Map, MapInfo]:
        """A stored map, as normalised by the server, and its facts. NotFound if unknown."""
        r = call(self._stub.GetMap, planner_pb2.GetMapRequest(map_id=map_id), **self._opts(timeout))
        return Map.from_proto(r.map), MapInfo.from_proto(r.info)

    def list_maps(self, *, timeout: Optional[float] = None) -> list[MapInfo]:
        """The stored maps, ordered by id."""
        r = call(self._stub.ListMaps, planner_pb2.ListMapsRequest(), **self._opts(timeout))
        return [MapInfo.from_proto(i) for i in r.maps]

    def delete_map(self, map_id: str, *, timeout: Optional[float] = None) -> None:
        """Deletes a stored map. NotFound if unknown."""
        call(self._stub.DeleteMap, planner_pb2.DeleteMapRequest(map_id=map_id), **self._opts(timeout))

    def plan(
        self,
        map: MapSource,
        start: PointLike,
        goal: PointLike,
        footprint: Optional[FootprintLike] = None,
        algorithm: str = "mesh",
        include_graph: bool = False,
        *,
        omit_inflated_obstacles: bool = False,
        known_map_version: int = 0,
        timeout: Optional[float] = None,
    ) -> PlanResult:
        """Plans the shortest collision-free path from ``start`` to ``goal`` (m).

        Args:
            map: a stored map's id, or an inline :class:`~rumbo.Map` (or ``Map`` message).
            footprint: the robot's footprint (a :class:`~rumbo.Footprint`, a radius in m,
                or a message); None is a point robot.
            algorithm: ``"mesh"`` (the navigation mesh's exact search, no visibility
                graph), ``"a_star"`` or ``"dijkstra"`` (on the visibility graph, the thesis's
                algorithms 2 and 1); the same lengths.
            include_graph: also return the visibility graph (built by the first plan on
                the map and footprint that asks: O(n²) in the grown vertices).
            omit_inflated_obstacles: leave the grown obstacles out of the answer.
            known_map_version: the ``map_version`` of an earlier answer on this stored map
                and footprint whose ``inflated_obstacles`` the caller keeps: while the map
                is still at that version they are left out (the answer's ``map_version``
                equals it); after a change they come again with the new version.

        Raises:
            InvalidArgument: bad map, footprint, start or goal (the message names it).
            NotFound: unknown map id.
        """
        req = planner_pb2.PlanRequest(
            start=vec2(start),
            goal=vec2(goal),
            algorithm=enum_value(planner_pb2.Algorithm, algorithm, "ALGORITHM_", "algorithm"),
            include_graph=include_graph,
            omit_inflated_obstacles=omit_inflated_obstacles,
            known_map_version=known_map_version,
        )
        _set_map_source(req, map)
        if footprint is not None:
            req.footprint.CopyFrom(footprint_proto(footprint))
        r = call(self._stub.Plan, req, **self._opts(timeout))
        return PlanResult.from_proto(r, include_graph)

    def navigate(
        self,
        robot_id: str,
        map: MapSource,
        goal: PointLike,
        footprint: Optional[FootprintLike] = None,
        algorithm: str = "a_star",
        limits: Optional[trajectory_pb2.Limits] = None,
        sample_period: float = 0.0,
        controller: Optional[controller_pb2.ControllerSpec] = None,
        rate_hz: float = 0.0,
        goal_tolerance: float = 0.0,
        max_replans: Optional[int] = None,
        recording_path: str = "",
        *,
        goal_heading: Optional[float] = None,
        heading_tolerance: Optional[float] = None,
        clearance: Optional[float] = None,
        goal_escape: float = 0.0,
        reactive: Union[bool, controller_pb2.ReactiveLayer] = False,
        record: Optional[Union[str, "os.PathLike[str]"]] = None,
        timeout: Optional[float] = None,
    ) -> Iterator[MissionEvent]:
        """Sends ``robot_id`` to ``goal`` and yields the mission's events until it arrives
        or fails. Zero values mean the server's defaults. With ``goal_heading`` (rad) the
        robot ends with an in-place turn and arrives within ``heading_tolerance`` (rad,
        default 0.05) of it. ``clearance`` (m) is the room the path keeps from the grown
        obstacles where it can (server default 0.05); ``goal_escape`` (m) how far a goal
        inside a grown obstacle may move to the nearest free point. ``reactive``: the pilot's
        reactive layer (``True`` for its defaults, or a ``ReactiveLayer`` with gains): echoes
        of the robot's range sensors that the map lacks stop it and the mission plans around
        them. Leaving the loop early (or closing the iterator) cancels the call, which stops
        the robot.

        ``record``: a file on this machine to write the mission's MCAP recording to, from
        the events (:class:`~rumbo.recording.MissionRecording`; needs
        ``rumbo-client[record]``); complete when the iteration ends, however it ends.
        ``recording_path`` instead asks the planner to record on its host: a plain file
        name inside its ``planner.recording_dir`` (FailedPrecondition when it has none,
        InvalidArgument for an absolute path, ``..`` or an existing file).

        ``timeout`` bounds the whole mission (default: no deadline).
        """
        req = planner_pb2.NavigateRequest(
            robot_id=robot_id,
            goal=vec2(goal),
            algorithm=enum_value(planner_pb2.Algorithm, algorithm, "ALGORITHM_", "algorithm"),
            sample_period=sample_period,
            rate_hz=rate_hz,
            goal_tolerance=goal_tolerance,
            recording_path=recording_path,
        )
        _set_map_source(req, map)
        if footprint is not None:
            req.footprint.CopyFrom(footprint_proto(footprint))
        if limits is not None:
            req.limits.CopyFrom(limits)
        if controller is not None:
            req.controller.CopyFrom(controller)
        if max_replans is not None:
            req.max_replans = max_replans
        if goal_heading is not None:
            req.goal_heading = goal_heading
        if heading_tolerance is not None:
            req.heading_tolerance = heading_tolerance
        if clearance is not None:
            req.clearance = clearance
        req.goal_escape = goal_escape
        if isinstance(reactive, controller_pb2.ReactiveLayer):
            req.reactive.CopyFrom(reactive)
        elif reactive:
            req.reactive.SetInParent()
        recording = None
        if record is not None:
            from rumbo.recording import MissionRecording

            recording = MissionRecording(record, map=self._map_for_recording(req))
        try:
            opts = {"timeout": timeout, "metadata": self._opts(None)["metadata"]}
            responses = call(self._stub.Navigate, req, **opts)
            for r in stream(responses):
                event = MissionEvent.from_proto(r.event)
                if recording is not None:
                    recording.write(event)
                yield event
        finally:
            if recording is not None:
                recording.close()

    def _map_for_recording(self, req: planner_pb2.NavigateRequest) -> Optional[geometry_pb2.Map]:
        """The mission's map: the inline one, or the stored one (None if the planner has no
        map by that id: Navigate then says so)."""
        if req.HasField("map"):
            return req.map
        try:
            got = call(
                self._stub.GetMap, planner_pb2.GetMapRequest(map_id=req.map_id), **self._opts(None)
            )
        except RumboError:
            return None
        return got.map


def _set_map_source(
    req: "planner_pb2.PlanRequest | planner_pb2.NavigateRequest", m: MapSource
) -> None:
    if isinstance(m, str):
        req.map_id = m
    else:
        req.map.CopyFrom(map_proto(m))
