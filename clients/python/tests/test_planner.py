"""PlannerService through the real rumbo-planner binary."""

from __future__ import annotations

import uuid

import grpc
import pytest

import rumbo
from conftest import MAPS

THESIS_LENGTH = 2.2994373774267745
THESIS_PATH = [(1.2, 0.0), (0.35, -0.3), (-0.15, -0.25), (-0.55, -0.2), (-1.0, 0.0)]


def assert_path(path: list[rumbo.Point], expected: list[rumbo.Point], tol: float = 1e-9) -> None:
    assert len(path) == len(expected), path
    for (x, y), (ex, ey) in zip(path, expected):
        assert x == pytest.approx(ex, abs=tol) and y == pytest.approx(ey, abs=tol), path


def unique(prefix: str) -> str:
    return f"{prefix}-{uuid.uuid4().hex[:8]}"


def test_plan_thesis_map_inline(planner: rumbo.Planner, thesis: rumbo.BenchMap) -> None:
    # A map id of its own: no other test's plan has cached this inline map's space.
    inline = rumbo.Map(unique("thesis"), thesis.map.bounds, thesis.map.obstacles)
    result = planner.plan(inline, thesis.start, thesis.goal)
    assert result.found and result.outcome == "FOUND", result.reason
    assert result.length == pytest.approx(THESIS_LENGTH, abs=1e-9)
    assert_path(result.path, THESIS_PATH)
    assert result.map_version == 0  # inline maps are not stored
    assert result.graph is None
    assert set(result.inflated_obstacles) == {"obstacle-0", "obstacle-1"}
    # The mesh searched; no plan asked for the visibility graph, so none was built.
    assert result.stats.algorithm == "mesh"
    assert result.stats.mesh_vertices > 0 and result.stats.mesh_triangles > 0
    assert result.stats.nodes == 0 and result.stats.edges == 0
    graph = planner.plan(inline, thesis.start, thesis.goal, algorithm="a_star")
    assert graph.stats.algorithm == "a_star" and graph.stats.cache_hit
    assert graph.stats.nodes > 0 and graph.stats.edges > 0 and graph.stats.graph_time > 0
    assert graph.length == pytest.approx(result.length, abs=1e-12)


def test_plan_by_id_dijkstra_with_graph(planner: rumbo.Planner, thesis: rumbo.BenchMap) -> None:
    m = rumbo.Map(unique("thesis"), thesis.map.bounds, thesis.map.obstacles)
    info = planner.put_map(m)
    try:
        result = planner.plan(m.id, thesis.start, thesis.goal, algorithm="dijkstra", include_graph=True)
        assert result.found
        assert result.length == pytest.approx(THESIS_LENGTH, abs=1e-9)
        assert_path(result.path, THESIS_PATH)
        assert result.map_version == info.version
        assert result.graph is not None
        # nodes: the grown obstacles' usable vertices, then start and goal
        assert result.graph.nodes[-2:] == [thesis.start, thesis.goal]
        assert all(0 <= a < len(result.graph.nodes) and 0 <= b < len(result.graph.nodes)
                   for a, b, _ in result.graph.edges)  # fmt: skip
        again = planner.plan(m.id, thesis.start, thesis.goal)
        assert again.stats.cache_hit
    finally:
        planner.delete_map(m.id)


def test_known_map_version_leaves_out_the_grown_obstacles_held(
    planner: rumbo.Planner, thesis: rumbo.BenchMap
) -> None:
    m = rumbo.Map(unique("thesis"), thesis.map.bounds, thesis.map.obstacles)
    v1 = planner.put_map(m).version
    try:
        first = planner.plan(m.id, thesis.start, thesis.goal, 0.1)
        assert first.map_version == v1 and len(first.inflated_obstacles) == 2
        held = planner.plan(m.id, thesis.start, thesis.goal, 0.1, known_map_version=v1)
        assert held.map_version == v1 and held.inflated_obstacles == {}
        assert held.path == first.path
        v2 = planner.put_map(m).version
        changed = planner.plan(m.id, thesis.start, thesis.goal, 0.1, known_map_version=v1)
        assert changed.map_version == v2 != v1
        assert changed.inflated_obstacles == first.inflated_obstacles
        omitted = planner.plan(m.id, thesis.start, thesis.goal, 0.1, omit_inflated_obstacles=True)
        assert omitted.inflated_obstacles == {} and omitted.path == first.path
    finally:
        planner.delete_map(m.id)


def test_plan_with_footprint_is_longer(planner: rumbo.Planner, thesis: rumbo.BenchMap) -> None:
    point = planner.plan(thesis.map, thesis.start, thesis.goal)
    disc = planner.plan(thesis.map, thesis.start, thesis.goal, footprint=rumbo.Footprint(radius=0.05))
    assert disc.found
    assert disc.length > point.length
    assert disc.path[0] == pytest.approx(thesis.start) and disc.path[-1] == pytest.approx(thesis.goal)


def test_no_path_is_an_answer(planner: rumbo.Planner) -> None:
    # A goal walled in by four touching rectangles.
    walls = [
        [(-0.6, -0.6), (0.6, -0.6), (0.6, -0.4), (-0.6, -0.4)],
        [(-0.6, 0.4), (0.6, 0.4), (0.6, 0.6), (-0.6, 0.6)],
        [(-0.6, -0.6), (-0.4, -0.6), (-0.4, 0.6), (-0.6, 0.6)],
        [(0.4, -0.6), (0.6, -0.6), (0.6, 0.6), (0.4, 0.6)],
    ]
    m = rumbo.Map("walled", [(-2, -2), (2, -2), (2, 2), (-2, 2)], [rumbo.Obstacle(w) for w in walls])
    result = planner.plan(m, (1.5, 1.5), (0.0, 0.0))
    assert not result.found and result.outcome == "NO_PATH"
    assert result.reason
    assert result.path == []


def test_put_get_list_delete(planner: rumbo.Planner, thesis: rumbo.BenchMap) -> None:
    a, b = unique("a-map"), unique("b-map")
    # clockwise bounds: the server normalises them to counter-clockwise
    cw = list(reversed(thesis.map.bounds))
    info_a = planner.put_map(rumbo.Map(a, cw, thesis.map.obstacles))
    assert info_a.id == a and info_a.obstacle_count == 2 and info_a.vertex_count == 6
    info_b = planner.put_map(rumbo.Map(b, thesis.map.bounds))
    assert info_b.obstacle_count == 0

    stored, info = planner.get_map(a)
    assert info == info_a
    assert stored.id == a
    assert [o.id for o in stored.obstacles] == ["obstacle-0", "obstacle-1"]
    assert set(stored.bounds) == set(thesis.map.bounds)
    assert signed_area(stored.bounds) > 0  # counter-clockwise

    again = planner.put_map(rumbo.Map(a, thesis.map.bounds, thesis.map.obstacles[:1]))
    assert again.version > info_a.version and again.obstacle_count == 1

    ids = [i.id for i in planner.list_maps()]
    assert a in ids and b in ids
    assert ids == sorted(ids)

    planner.delete_map(a)
    planner.delete_map(b)
    ids = [i.id for i in planner.list_maps()]
    assert a not in ids and b not in ids
    with pytest.raises(rumbo.NotFound):
        planner.get_map(a)


def signed_area(points: list[rumbo.Point]) -> float:
    return 0.5 * sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(points, points[1:] + points[:1]))


def test_invalid_argument_names_the_field(planner: rumbo.Planner, thesis: rumbo.BenchMap) -> None:
    with pytest.raises(rumbo.InvalidArgument) as err:
        planner.plan(thesis.map, (5.0, 0.0), thesis.goal)  # outside the bounds
    e = err.value
    assert isinstance(e, rumbo.RumboError)
    assert e.code == grpc.StatusCode.INVALID_ARGUMENT
    assert "start" in e.message

    with pytest.raises(rumbo.InvalidArgument) as err:
        planner.put_map(rumbo.Map(unique("bad"), [(0, 0), (1, 0)]))  # 2 vertices
    assert "bounds" in err.value.message

    with pytest.raises(rumbo.InvalidArgument) as err:
        planner.plan(thesis.map, thesis.start, (float("nan"), 0.0))
    assert "goal" in err.value.message


def test_not_found(planner: rumbo.Planner, thesis: rumbo.BenchMap) -> None:
    missing = unique("missing")
    with pytest.raises(rumbo.NotFound) as err:
        planner.plan(missing, thesis.start, thesis.goal)
    assert err.value.code == grpc.StatusCode.NOT_FOUND
    assert missing in err.value.message
    with pytest.raises(rumbo.NotFound):
        planner.delete_map(missing)


def test_timeout_is_the_deadline(planner: rumbo.Planner) -> None:
    # random_50 takes tens of ms to build (debug); shifted by a fresh offset so that the
    # planner's cache cannot answer it.
    bench = rumbo.load_bench_map(MAPS / "random_50.json")
    d = uuid.uuid4().int % 1000 / 1000.0
    shift = lambda pts: [(x + d, y) for x, y in pts]  # noqa: E731
    m = rumbo.Map("shifted", shift(bench.map.bounds),
                  [rumbo.Obstacle(shift(o.polygon)) for o in bench.map.obstacles])  # fmt: skip
    assert bench.start is not None and bench.goal is not None
    start, goal = shift([bench.start])[0], shift([bench.goal])[0]
    with pytest.raises(rumbo.DeadlineExceeded) as err:
        planner.plan(m, start, goal, timeout=1e-3)
    assert err.value.code == grpc.StatusCode.DEADLINE_EXCEEDED
    assert planner.plan(m, start, goal, timeout=30).found


def test_unknown_algorithm_is_rejected_locally(planner: rumbo.Planner, thesis: rumbo.BenchMap) -> None:
    with pytest.raises(ValueError, match="algorithm"):
        planner.plan(thesis.map, thesis.start, thesis.goal, algorithm="bfs")


def test_navigate_refuses_a_bad_goal(planner: rumbo.Planner, thesis: rumbo.BenchMap) -> None:
    # Only the request's validation: a whole mission needs ControllerService.Follow, which
    # is not finished yet (issue #7).
    events = planner.navigate("amigo-1", thesis.map, (float("nan"), 0.0), timeout=10.0)
    with pytest.raises(rumbo.InvalidArgument) as err:
        next(events)
    assert "goal" in err.value.message
