"""TrajectoryService through the real rumbo-trajectory binary."""

from __future__ import annotations

import math

import pytest

import rumbo

WAYPOINTS = [(1.2, 0.0), (0.35, -0.3), (-0.15, -0.25), (-0.55, -0.2), (-1.0, 0.0)]


def test_generate_clamped_starts_and_ends_at_rest(trajectory: rumbo.Trajectory) -> None:
    traj = trajectory.generate(WAYPOINTS, duration=12.0, spline="clamped", sample_period=0.1)
    s = traj.samples
    assert len(s) == 121
    assert s[0].t == 0.0 and s[-1].t == pytest.approx(12.0, abs=1e-12)
    assert (s[0].x, s[0].y) == pytest.approx(WAYPOINTS[0], abs=1e-12)
    assert (s[-1].x, s[-1].y) == pytest.approx(WAYPOINTS[-1], abs=1e-12)
    for end in (s[0], s[-1]):
        assert end.v == pytest.approx(0.0, abs=1e-12)
        assert (end.dx, end.dy) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert all(x.v >= 0 for x in s)
    assert traj.summary.duration == pytest.approx(12.0)
    assert traj.summary.min_clearance is None  # no map given
    # one cubic per interval between knots, contiguous in time, interpolating the knots
    assert len(traj.segments) == len(WAYPOINTS) - 1
    assert traj.segments[0].t0 == 0.0 and traj.segments[-1].t1 == pytest.approx(12.0)
    for seg, nxt in zip(traj.segments, traj.segments[1:]):
        assert seg.t1 == pytest.approx(nxt.t0)
    for seg, knot in zip(traj.segments, WAYPOINTS):
        assert seg.position(seg.t0) == pytest.approx(knot, abs=1e-12)
    # the samples lie on the segments
    for x in s[::10]:
        seg = next(g for g in traj.segments if g.t0 <= x.t <= g.t1)
        assert seg.position(x.t) == pytest.approx((x.x, x.y), abs=1e-9)


def test_generate_natural_does_not_stop_at_the_ends(trajectory: rumbo.Trajectory) -> None:
    traj = trajectory.generate(WAYPOINTS, duration=12.0, spline="natural")
    assert traj.samples[0].v > 0.01 and traj.samples[-1].v > 0.01
    assert traj.samples[0].ddx == pytest.approx(0.0, abs=1e-9)


def test_generate_with_limits(trajectory: rumbo.Trajectory) -> None:
    limits = rumbo.Limits(max_speed=0.3, max_acceleration=0.3, max_turn_rate=0.87)
    traj = trajectory.generate(WAYPOINTS, limits=limits)
    assert traj.summary.max_speed <= 0.3 + 1e-9
    assert traj.summary.max_turn_rate <= 0.87 + 1e-9
    assert traj.summary.max_acceleration <= 0.3 + 1e-9
    assert traj.summary.duration > traj.summary.length / 0.3
    # Timed by limits: the exact form is pieces, and the samples lie on them.
    assert traj.segments == [] and traj.pieces
    for x in traj.samples[::7]:
        piece = next(p for p in traj.pieces if p.t0 <= x.t <= p.t1)
        assert piece.position(x.t) == pytest.approx((x.x, x.y), abs=1e-9)


def test_generate_turns_in_place_to_the_headings(trajectory: rumbo.Trajectory) -> None:
    limits = rumbo.Limits(
        max_speed=0.3, max_acceleration=0.3, max_turn_rate=0.87, max_angular_acceleration=2.0
    )
    traj = trajectory.generate(WAYPOINTS, limits=limits, start_heading=3.0, end_heading=-1.0)
    assert traj.pieces[0].is_turn and traj.pieces[-1].is_turn
    assert traj.samples[0].v == 0.0
    assert math.remainder(traj.samples[-1].theta + 1.0, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_generate_checks_clearance_against_a_map(
    trajectory: rumbo.Trajectory, thesis: rumbo.BenchMap
) -> None:
    traj = trajectory.generate(
        WAYPOINTS, duration=20.0, map=thesis.map, footprint=rumbo.Footprint(radius=0.0)
    )
    assert traj.summary.min_clearance is not None
    assert traj.summary.min_clearance >= -1e-9
    assert traj.unrepaired_min_clearance is not None


def test_generate_rejects_too_few_waypoints(trajectory: rumbo.Trajectory) -> None:
    with pytest.raises(rumbo.InvalidArgument) as err:
        trajectory.generate([(0.0, 0.0)], duration=5.0)
    assert "waypoints" in err.value.message
    with pytest.raises(rumbo.InvalidArgument) as err:
        trajectory.generate(WAYPOINTS, duration=-1.0)
    assert "duration" in err.value.message


def test_generate_needs_exactly_one_timing(trajectory: rumbo.Trajectory) -> None:
    with pytest.raises(ValueError):
        trajectory.generate(WAYPOINTS)
    with pytest.raises(ValueError):
        trajectory.generate(WAYPOINTS, duration=1.0, limits=rumbo.Limits(max_speed=1.0))


def test_reference_epicycle_is_exact(trajectory: rumbo.Trajectory) -> None:
    # The scenario's epicycle (docs/design.md, "The thesis's experiments"): A1 = 1, A2 = 0.25,
    # w1 = 0.2, w2 = 0.6.
    curve = rumbo.Epicycle(a1=1.0, a2=0.25, w1=0.2, w2=0.6, center=(0.1, -0.2))
    traj = trajectory.reference(curve, duration=60.0, sample_period=0.1)
    assert len(traj.samples) == 601
    assert traj.samples[-1].t == pytest.approx(60.0, abs=1e-12)
    assert traj.summary.duration == pytest.approx(60.0)
    assert traj.segments == []
    assert traj.raw.curve.WhichOneof("curve") == "epicycle"
    for s in traj.samples:
        u1, u2 = curve.w1 * s.t, curve.w2 * s.t
        assert (s.x, s.y) == pytest.approx(curve.position(s.t), abs=1e-12)
        dx = -curve.a1 * curve.w1 * math.sin(u1) - curve.a2 * curve.w2 * math.sin(u2)
        dy = curve.a1 * curve.w1 * math.cos(u1) + curve.a2 * curve.w2 * math.cos(u2)
        assert (s.dx, s.dy) == pytest.approx((dx, dy), abs=1e-12)
        assert s.v == pytest.approx(math.hypot(dx, dy), abs=1e-12)
    # at t = 0: x = cx + A1 + A2, v = A1 w1 + A2 w2
    first = traj.samples[0]
    assert first.x == pytest.approx(0.1 + 1.25) and first.y == pytest.approx(-0.2)
    assert first.v == pytest.approx(1.0 * 0.2 + 0.25 * 0.6)


def test_reference_circle_and_line(trajectory: rumbo.Trajectory) -> None:
    circle = trajectory.reference(rumbo.Circle(radius=0.5, angular_rate=0.4), duration=10.0)
    assert all(s.v == pytest.approx(0.2) and s.omega == pytest.approx(0.4) for s in circle.samples)
    line = trajectory.reference(rumbo.Line(speed=0.25, heading=math.pi / 2), duration=4.0)
    last = line.samples[-1]
    assert (last.x, last.y) == pytest.approx((0.0, 1.0), abs=1e-12)
    assert last.theta == pytest.approx(math.pi / 2)


def test_reference_invalid_argument_names_the_field(trajectory: rumbo.Trajectory) -> None:
    with pytest.raises(rumbo.InvalidArgument) as err:
        trajectory.reference(rumbo.Circle(radius=-1.0, angular_rate=0.4), duration=10.0)
    assert "radius" in err.value.message
