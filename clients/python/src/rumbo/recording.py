"""MCAP recordings of a mission on the caller's machine, from :meth:`Planner.navigate`'s
events (``navigate(..., record="mission.mcap")`` or :class:`MissionRecording`).

The topics, schema names and frames are those of the servers' own recordings (crate
``rumbo-record``): ``/obstacles`` (the map), ``/path`` (each planned path), and
``/robot/pose``, ``/tf``, ``/reference/pose``, ``/command`` (each step). The messages are
JSON (``jsonschema`` schemas), where the servers write the Foxglove types as protobuf;
Foxglove reads both. The events carry no grown obstacles, so there is no
``/grown_obstacles``. Needs the ``mcap`` package: ``pip install 'rumbo-client[record]'``.
Reasoning: docs/tools.md, "Client-side recordings".
"""

from __future__ import annotations

import json
import math
import os
from typing import IO, TYPE_CHECKING, Any, Optional, Union

from rumbo.common.v1 import geometry_pb2

if TYPE_CHECKING:
    from rumbo._planner import MissionEvent

MAP_FRAME = "map"
ROBOT_FRAME = "base_link"

_NUMBER = {"type": "number"}
_XYZ = {"type": "object", "properties": {k: _NUMBER for k in "xyz"}}
_QUAT = {"type": "object", "properties": {k: _NUMBER for k in "xyzw"}}
_TIME = {
    "type": "object",
    "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
}
_POSE = {"type": "object", "properties": {"position": _XYZ, "orientation": _QUAT}}
_COLOR = {"type": "object", "properties": {k: _NUMBER for k in "rgba"}}
_LINE = {
    "type": "object",
    "properties": {
        "type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
        "pose": _POSE,
        "thickness": _NUMBER,
        "scale_invariant": {"type": "boolean"},
        "points": {"type": "array", "items": _XYZ},
        "color": _COLOR,
        "colors": {"type": "array", "items": _COLOR},
        "indices": {"type": "array", "items": {"type": "integer"}},
    },
}
_TRIANGLES = {
    "type": "object",
    "properties": {
        "pose": _POSE,
        "points": {"type": "array", "items": _XYZ},
        "color": _COLOR,
        "colors": {"type": "array", "items": _COLOR},
        "indices": {"type": "array", "items": {"type": "integer"}},
    },
}
_ENTITY_ARRAYS = ("arrows", "cubes", "spheres", "cylinders", "texts", "models", "metadata")
_ENTITY = {
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "id": {"type": "string"},
        "lifetime": _TIME,
        "frame_locked": {"type": "boolean"},
        "lines": {"type": "array", "items": _LINE},
        "triangles": {"type": "array", "items": _TRIANGLES},
        **{k: {"type": "array"} for k in _ENTITY_ARRAYS},
    },
}
_WHEELS = {
    "type": "object",
    "properties": {"left": _NUMBER, "right": _NUMBER},
    "required": ["left", "right"],
}

# (schema name, JSON schema) per topic.
SCHEMAS: dict[str, tuple[str, dict[str, Any]]] = {
    "/robot/pose": (
        "foxglove.PoseInFrame",
        {"type": "object", "properties": {"timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _POSE}},
    ),
    "/tf": (
        "foxglove.FrameTransform",
        {
            "type": "object",
            "properties": {
                "timestamp": _TIME,
                "parent_frame_id": {"type": "string"},
                "child_frame_id": {"type": "string"},
                "translation": _XYZ,
                "rotation": _QUAT,
            },
        },
    ),
    "/reference/pose": (
        "foxglove.PoseInFrame",
        {"type": "object", "properties": {"timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _POSE}},
    ),
    "/command": (
        "rumbo.MotionCommand",
        {
            "title": "rumbo.MotionCommand",
            "description": "The command held for the next period: one of wheel_torques (N·m), "
            "wheel_speeds (rad/s) or twist (v m/s, omega rad/s), and its hold (s).",
            "type": "object",
            "properties": {
                "wheel_torques": _WHEELS,
                "wheel_speeds": _WHEELS,
                "twist": {
                    "type": "object",
                    "properties": {"v": _NUMBER, "omega": _NUMBER},
                    "required": ["v", "omega"],
                },
                "hold": _NUMBER,
            },
            "required": ["hold"],
        },
    ),
    "/path": (
        "foxglove.SceneUpdate",
        {"type": "object", "properties": {"deletions": {"type": "array"}, "entities": {"type": "array", "items": _ENTITY}}},
    ),
    "/obstacles": (
        "foxglove.SceneUpdate",
        {"type": "object", "properties": {"deletions": {"type": "array"}, "entities": {"type": "array", "items": _ENTITY}}},
    ),
}  # fmt: skip


def nanos(t: float) -> int:
    """Robot time (s) as MCAP nanoseconds: rounded; negative and non-finite times are 0."""
    return int(round(t * 1e9)) if math.isfinite(t) and t > 0.0 else 0


def _stamp(t: float) -> dict[str, int]:
    ns = nanos(t)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _pose3(x: float, y: float, theta: float) -> dict[str, Any]:
    half = 0.5 * theta
    return {
        "position": {"x": x, "y": y, "z": 0.0},
        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)},
    }


def _color(r: float, g: float, b: float, a: float) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


def _points(vs: Any) -> list[tuple[float, float]]:
    return [(v.x, v.y) for v in vs]


def _is_convex(points: list[tuple[float, float]]) -> bool:
    n = len(points)
    if n < 3:
        return False
    sign = 0.0
    for i in range(n):
        (ax, ay), (bx, by), (cx, cy) = points[i], points[(i + 1) % n], points[(i + 2) % n]
        cross = (bx - ax) * (cy - by) - (by - ay) * (cx - bx)
        if abs(cross) < 1e-15:
            continue
        if sign == 0.0:
            sign = math.copysign(1.0, cross)
        elif math.copysign(1.0, cross) != sign:
            return False
    return sign != 0.0


def _xyz(p: tuple[float, float]) -> dict[str, float]:
    return {"x": p[0], "y": p[1], "z": 0.0}


def _line(kind: int, points: list[tuple[float, float]], thickness: float, color: dict[str, float]) -> dict[str, Any]:
    return {
        "type": kind, "pose": _pose3(0.0, 0.0, 0.0), "thickness": thickness,
        "scale_invariant": False, "points": [_xyz(p) for p in points], "color": color,
        "colors": [], "indices": [],
    }  # fmt: skip


def _entity(t: float, entity_id: str) -> dict[str, Any]:
    e: dict[str, Any] = {
        "timestamp": _stamp(t), "frame_id": MAP_FRAME, "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False, "lines": [], "triangles": [],
    }  # fmt: skip
    for k in _ENTITY_ARRAYS:
        e[k] = []
    return e


LINE_STRIP, LINE_LOOP = 0, 1


class MissionRecording:
    """One mission's MCAP file, written from its events.

    >>> with MissionRecording("mission.mcap", map=bench.map) as rec:
    ...     for event in planner.navigate("amigo-1", bench.map, bench.goal):
    ...         rec.write(event)

    ``map`` (a :class:`~rumbo.Map`, a ``Map`` message, or None) goes on ``/obstacles``. The
    map and the paths planned before the robot moves are stamped with the first step's
    robot time (the planner stamps its own with the time of the pose it planned from);
    later paths with the latest robot time seen. The file (replaced if it exists) is
    complete once :meth:`close` ran, which leaving a ``with`` block does.
    """

    def __init__(self, path: Union[str, "os.PathLike[str]"], map: Any = None) -> None:
        try:
            from mcap.writer import CompressionType, Writer
        except ImportError as e:  # pragma: no cover - depends on the install
            raise ImportError(
                "recording needs the mcap package: pip install 'rumbo-client[record]'"
            ) from e
        from rumbo import __version__
        from rumbo.types import map_proto

        self.path = os.fspath(path)
        self._file: IO[bytes] = open(self.path, "wb")
        self._writer = Writer(self._file, compression=CompressionType.NONE)
        self._writer.start(profile="", library=f"rumbo-client {__version__}")
        self._channels: dict[str, int] = {}
        self._sequence = 0
        self.counts: dict[str, int] = {}
        self._map = map_proto(map) if map is not None else None
        self._pending: list[list[tuple[float, float]]] = []
        self._t: Optional[float] = None
        self._closed = False

    def __enter__(self) -> "MissionRecording":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _log(self, topic: str, t: float, message: dict[str, Any]) -> None:
        try:
            data = json.dumps(message, allow_nan=False).encode()
        except ValueError:
            return  # a non-finite number: skipped, as the servers skip it
        channel = self._channels.get(topic)
        if channel is None:
            name, schema = SCHEMAS[topic]
            schema_id = self._writer.register_schema(
                name=name, encoding="jsonschema", data=json.dumps(schema).encode()
            )
            channel = self._writer.register_channel(topic=topic, message_encoding="json", schema_id=schema_id)
            self._channels[topic] = channel
        self._sequence += 1
        ns = nanos(t)
        self._writer.add_message(channel_id=channel, log_time=ns, publish_time=ns, data=data, sequence=self._sequence)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def _write_map(self, t: float, m: geometry_pb2.Map) -> None:
        entities = []
        bounds = _points(m.bounds.points)
        if bounds:
            e = _entity(t, "bounds")
            e["lines"].append(_line(LINE_LOOP, bounds, 0.01, _color(0.5, 0.5, 0.5, 1.0)))
            entities.append(e)
        for o in m.obstacles:
            pts = _points(o.polygon.points)
            e = _entity(t, o.id)
            e["lines"].append(_line(LINE_LOOP, pts, 0.01, _color(0.8, 0.2, 0.2, 1.0)))
            if _is_convex(pts):
                tri = [pts[k] for i in range(1, len(pts) - 1) for k in (0, i, i + 1)]
                e["triangles"].append({
                    "pose": _pose3(0.0, 0.0, 0.0), "points": [_xyz(p) for p in tri],
                    "color": _color(0.8, 0.2, 0.2, 0.5), "colors": [], "indices": [],
                })  # fmt: skip
            entities.append(e)
        self._log("/obstacles", t, {"deletions": [], "entities": entities})

    def _write_path(self, t: float, points: list[tuple[float, float]]) -> None:
        e = _entity(t, "path")
        e["lines"].append(_line(LINE_STRIP, points, 0.02, _color(0.1, 0.5, 1.0, 1.0)))
        self._log("/path", t, {"deletions": [], "entities": [e]})

    def _flush(self, t: float) -> None:
        if self._map is not None:
            self._write_map(t, self._map)
            self._map = None
        for p in self._pending:
            self._write_path(t, p)
        self._pending = []

    def _feedback(self, fb: Any) -> None:
        t = fb.t
        if self._t is None:
            self._flush(t)
        if math.isfinite(t) and (self._t is None or t > self._t):
            self._t = t
        if fb.HasField("pose"):
            p = _pose3(fb.pose.x, fb.pose.y, fb.pose.theta)
            self._log("/robot/pose", t, {"timestamp": _stamp(t), "frame_id": MAP_FRAME, "pose": p})
            self._log("/tf", t, {
                "timestamp": _stamp(t), "parent_frame_id": MAP_FRAME, "child_frame_id": ROBOT_FRAME,
                "translation": p["position"], "rotation": p["orientation"],
            })  # fmt: skip
        if fb.HasField("reference"):
            r = fb.reference
            self._log("/reference/pose", t, {"timestamp": _stamp(t), "frame_id": MAP_FRAME, "pose": _pose3(r.x, r.y, r.theta)})
        if fb.HasField("command"):
            c = fb.command
            kind = c.WhichOneof("command")
            if kind in ("wheel_torques", "wheel_speeds"):
                w = getattr(c, kind)
                self._log("/command", t, {kind: {"left": w.left, "right": w.right}, "hold": c.hold})
            elif kind == "twist":
                self._log("/command", t, {"twist": {"v": c.twist.v, "omega": c.twist.omega}, "hold": c.hold})

    def write(self, event: "MissionEvent") -> None:
        """Records one event: a planned path, or a step's pose, reference and command."""
        if event.kind == "planned" and event.path is not None:
            if self._t is None:
                self._pending.append(list(event.path))
            else:
                self._write_path(self._t, list(event.path))
        elif event.kind == "following" and event.feedback is not None:
            self._feedback(event.feedback)

    def close(self) -> dict[str, int]:
        """Completes the file (summary and footer) and returns the messages per topic;
        what was held back goes at time 0 when the robot never moved."""
        if not self._closed:
            self._closed = True
            if self._t is None:
                self._flush(0.0)
            self._writer.finish()
            self._file.close()
        return dict(self.counts)
