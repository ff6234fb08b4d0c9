"""Maps from rumbo's benchmark JSON format (``scenarios/maps/*.json``)::

    {"bounds": [xmin, ymin, xmax, ymax],
     "obstacles": [[[x, y], ...], ...],
     "start": [x, y], "goal": [x, y]}
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Union

from rumbo.types import Map, Obstacle, Point, to_point

__all__ = ["BenchMap", "load_bench_map", "bench_map_from_dict"]


@dataclass
class BenchMap:
    """A benchmark scenario: the map plus its start and goal (m); either may be None."""

    map: Map
    start: Optional[Point]
    goal: Optional[Point]


def bench_map_from_dict(doc: dict[str, Any], map_id: str = "bench") -> BenchMap:
    """Builds a :class:`BenchMap` from the parsed JSON document.

    ``bounds`` becomes the counter-clockwise rectangle; obstacles are named
    ``obstacle-<index>`` as the server would name them.
    """
    try:
        xmin, ymin, xmax, ymax = (float(v) for v in doc["bounds"])
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"bench map {map_id!r}: `bounds` must be [xmin, ymin, xmax, ymax]") from e
    obstacles = [
        Obstacle([to_point(p) for p in poly], id=f"obstacle-{i}")
        for i, poly in enumerate(doc.get("obstacles", []))
    ]
    m = Map(map_id, [(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)], obstacles)
    start = to_point(doc["start"]) if doc.get("start") is not None else None
    goal = to_point(doc["goal"]) if doc.get("goal") is not None else None
    return BenchMap(m, start, goal)


def load_bench_map(path: Union[str, os.PathLike[str]], map_id: Optional[str] = None) -> BenchMap:
    """Reads a benchmark map file; its id defaults to the file's stem (``thesis``)."""
    p = Path(path)
    with p.open(encoding="utf-8") as f:
        doc = json.load(f)
    return bench_map_from_dict(doc, map_id or p.stem)
