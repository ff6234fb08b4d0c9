//! The navigator (thesis section 2.7, annex C, code E.3) as a domain service: waypoints →
//! a timed cubic spline with exact derivatives, checked (and repaired) against the grown
//! obstacles, and sampled. It fixes what code E.3 got wrong: knot times follow the chord
//! length unless uniform spacing is asked for, v and ω come from the spline's analytic
//! derivatives with ω = (ÿẋ − ẏẍ)/v² (2.20), and the continuous curve is checked against
//! the obstacles the planner avoided (docs/design.md, "Equations and corrections").

use rumbo_curve::{
    Curve, Duplicates, EndCondition, Motion, OptimalOptions, Piece, Pieces, PiecewiseCubic,
    RepairOptions, Sample, Timing, fit_timed, min_clearance, peaks, repair, time_optimal,
    turn_in_place,
};
use rumbo_geometry::FreeSpace;
use rumbo_math::{Point2, Real};

use crate::error::NavigatorError;

/// What to do when the smoothed curve enters a grown obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClearancePolicy {
    /// Add knots along the original polyline near each violation and re-fit until clear.
    Repair,
    /// Refuse, saying where the curve is not clear.
    Reject,
    /// Only report the minimum clearance.
    Report,
}

/// The obstacles to check the curve against.
pub struct ClearanceCheck {
    /// The obstacles grown by the robot's footprint and the shrunk bounds, grown exactly as
    /// the planner grows them.
    pub space: FreeSpace,
    /// What to do when the curve enters them.
    pub policy: ClearancePolicy,
    /// The footprint's margin (m): an end waypoint at most this deep in the grown obstacles
    /// (free for the footprint without it) is forgiven its own overlap.
    pub margin: Real,
}

/// A validated Generate request.
pub struct GenerateQuery {
    /// The points the curve passes through in order, in the map frame (m); at least two.
    pub waypoints: Vec<Point2>,
    /// How the duration and the knot times are chosen.
    pub timing: Timing,
    /// The spline's end condition, the same at both ends.
    pub end: EndCondition,
    /// What to do with consecutive repeated waypoints.
    pub duplicates: Duplicates,
    /// Time between samples (s), positive.
    pub sample_period: Real,
    /// The obstacles to check the curve against; none: no check.
    pub clearance: Option<ClearanceCheck>,
    /// The robot's heading at the start (rad): it first turns in place to the curve's
    /// direction. Needs limits timing.
    pub start_heading: Option<Real>,
    /// The heading to end with (rad): it turns in place at the end. Needs limits timing.
    pub end_heading: Option<Real>,
}

/// Summary figures, on the continuous curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Time from the first knot to the last (s).
    pub duration: Real,
    /// Arc length of the curve (m).
    pub length: Real,
    /// Peak speed |v| over the curve (m/s).
    pub max_speed: Real,
    /// Peak turn rate |ω| over the curve (rad/s).
    pub max_turn_rate: Real,
    /// Peak acceleration norm |p̈| over the curve (m/s²).
    pub max_acceleration: Real,
    /// Least signed distance from the curve to the grown obstacles (m; negative inside
    /// one), when a map was given.
    pub min_clearance: Option<Real>,
}

/// The exact form of a generated trajectory.
#[derive(Debug, Clone, PartialEq)]
pub enum Exact {
    /// A spline timed by a duration (the thesis's timing): one cubic per knot interval.
    Segments(PiecewiseCubic),
    /// A path timed by its limits, with any in-place turns.
    Pieces(Pieces),
}

impl Exact {
    /// The curve to sample and track.
    pub fn curve(&self) -> &dyn Curve {
        match self {
            Exact::Segments(c) => c,
            Exact::Pieces(p) => p,
        }
    }
}

/// A generated trajectory.
pub struct Generated {
    /// The trajectory, after any repair, in the map frame (m) over time (s).
    pub exact: Exact,
    /// The curve sampled every `sample_period` s, the last sample at its end.
    pub samples: Vec<Sample>,
    /// Duration, length, peaks and clearance of the continuous curve.
    pub summary: Summary,
    /// Knots the repair added (0 when none was needed).
    pub repair_knots: usize,
    /// The plain spline's minimum clearance, when a map was given.
    pub unrepaired_min_clearance: Option<Real>,
}

/// The clearance the repaired curve must keep (m). The planner's path runs through grown
/// vertices, where the exact clearance is 0, and each repair round shrinks a cut-in by a
/// constant factor; a micrometre — three orders below the 1 mm by which circles are
/// over-approximated and far below any tracking error — ends that refinement.
pub const REQUIRED_CLEARANCE: Real = -1e-6;

/// Repair rounds before giving up.
pub const REPAIR_ROUNDS: usize = 24;

/// Fits, times, checks and samples (see the module documentation). `max_samples` and
/// `tolerance` (m, of the certified clearance) come from the configuration.
///
/// Cost: O(n) for the fit, the certified peaks and clearance are O(n) per refinement, the
/// time-optimal timing O(path length / grid step) per round, and sampling is
/// O(duration / sample_period).
pub fn generate(
    query: &GenerateQuery,
    max_samples: usize,
    tolerance: Real,
) -> Result<Generated, NavigatorError> {
    let (curve, min_clear, unrepaired, repair_knots) = clear_curve(query, tolerance)?;
    let (exact, summary) = match &query.timing {
        Timing::Duration { .. } => {
            for (field, heading) in [
                ("start_heading", query.start_heading),
                ("end_heading", query.end_heading),
            ] {
                if heading.is_some() {
                    return Err(NavigatorError::invalid(
                        field,
                        "needs limits timing: an in-place turn takes the time its limits allow",
                    ));
                }
            }
            let p = peaks(&curve, None);
            let summary = Summary {
                duration: curve.t_end() - curve.t_start(),
                length: curve.arc_length(),
                max_speed: p.speed.attained,
                max_turn_rate: p.turn_rate.attained,
                max_acceleration: p.acceleration.attained,
                min_clearance: min_clear,
            };
            (Exact::Segments(curve), summary)
        }
        Timing::Limits { limits, .. } => {
            let timed = time_optimal(&curve, limits, &OptimalOptions::default())?;
            tracing::debug!(
                intervals = timed.intervals,
                rounds = timed.rounds,
                "time-optimal timing"
            );
            let ends = (curve.eval(curve.t_start()), curve.eval(curve.t_end()));
            let mut pieces: Vec<Piece> = Vec::new();
            let mut turn_rate: Real = 0.0;
            if let Some(h) = query.start_heading {
                let turn = limits.turn()?;
                pieces = turn_in_place(0.0, ends.0.position(), h, ends.0.theta, turn);
                turn_rate = turn_rate.max(peak_turn(&pieces));
            }
            let offset = pieces.last().map_or(0.0, |p| p.t1);
            pieces.extend(timed.pieces.pieces().iter().map(|p| p.shifted(offset)));
            if let Some(h) = query.end_heading {
                let turn = limits.turn()?;
                let t = pieces.last().map_or(0.0, |p| p.t1);
                let end_turn = turn_in_place(t, ends.1.position(), ends.1.theta, h, turn);
                turn_rate = turn_rate.max(peak_turn(&end_turn));
                pieces.extend(end_turn);
            }
            let pieces = Pieces::new(pieces)?;
            let summary = Summary {
                duration: pieces.t_end() - pieces.t_start(),
                length: curve.arc_length(),
                max_speed: timed.attained.speed,
                max_turn_rate: timed.attained.turn_rate.max(turn_rate),
                max_acceleration: timed.attained.acceleration,
                min_clearance: min_clear,
            };
            (Exact::Pieces(pieces), summary)
        }
    };
    let samples = exact.curve().sample(query.sample_period, max_samples)?;
    let coefficients_finite = match &exact {
        Exact::Segments(c) => c
            .segments()
            .iter()
            .all(|s| s.cx.iter().chain(&s.cy).all(|c| c.is_finite())),
        // Pieces::new refuses non-finite coefficients.
        Exact::Pieces(_) => true,
    };
    check_finite(&samples, &summary, coefficients_finite, "timing")?;
    Ok(Generated {
        exact,
        samples,
        summary,
        repair_knots,
        unrepaired_min_clearance: unrepaired,
    })
}

/// The largest |ω| of in-place turns: ω is linear on each piece, so at a piece's end.
fn peak_turn(pieces: &[Piece]) -> Real {
    pieces
        .iter()
        .map(|p| match p.motion {
            Motion::Turn { heading, .. } => heading[1]
                .abs()
                .max((heading[1] + 2.0 * heading[2] * p.duration()).abs()),
            Motion::Move { .. } => 0.0,
        })
        .fold(0.0, Real::max)
}

/// The spline through the waypoints (timed, or the geometry that limits timing runs
/// along), checked and repaired against the clearance: (curve, its clearance, the plain
/// spline's clearance, knots added).
fn clear_curve(
    query: &GenerateQuery,
    tolerance: Real,
) -> Result<(PiecewiseCubic, Option<Real>, Option<Real>, usize), NavigatorError> {
    let plain = fit_timed(
        &query.waypoints,
        &query.timing,
        &query.end,
        query.duplicates,
    )?;
    let Some(check) = &query.clearance else {
        return Ok((plain.curve, None, None, 0));
    };
    // A start that is not free (a robot parked against a wall or pushed into a grown
    // obstacle, which the planner's path first moves out of) is forgiven its own overlap:
    // the clearance is max(d(p), r0 − |p − w0|) with r0 the start's depth, still a
    // 1-Lipschitz field, so the escape move is not refused while the rest is checked. The
    // same for an end inside the footprint's margin (a goal inside the room a mission's
    // plan keeps clear, joined by a short straight move).
    let w0 = query.waypoints[0];
    let wn = query.waypoints[query.waypoints.len() - 1];
    let depth = |w: Point2| (-check.space.signed_distance(w)).max(0.0);
    let d0 = depth(w0);
    // Deeper than the margin, the end is not forgiven (and is refused below).
    let dn = Some(depth(wn))
        .filter(|&d| d <= check.margin)
        .unwrap_or(Real::NEG_INFINITY);
    let field = move |p: Point2| {
        check
            .space
            .signed_distance(p)
            .max(d0 - (p - w0).norm())
            .max(dn - (p - wn).norm())
    };
    let before = min_clearance(&plain.curve, &field, tolerance)?;
    let clear = before.min_clearance >= REQUIRED_CLEARANCE;
    match check.policy {
        _ if clear => Ok((
            plain.curve,
            Some(before.min_clearance),
            Some(before.min_clearance),
            0,
        )),
        ClearancePolicy::Report => Ok((
            plain.curve,
            Some(before.min_clearance),
            Some(before.min_clearance),
            0,
        )),
        ClearancePolicy::Reject => {
            let at = match query.timing {
                Timing::Duration { .. } => format!("t = {:.3} s", before.at_t),
                Timing::Limits { .. } => format!("{:.3} m along the path", before.at_t),
            };
            Err(NavigatorError::NotClear(format!(
                "the smoothed curve enters a grown obstacle by {:.4} m at {at}, ({:.4}, {:.4}) (clearance_policy REJECT)",
                -before.min_clearance, before.point.x, before.point.y
            )))
        }
        ClearancePolicy::Repair => {
            // The curve passes through every waypoint: one that is not free cannot be
            // repaired around (and 24 rounds of trying took seconds: found by the
            // `trajectory_request` fuzz target).
            if let Some((i, w)) = query
                .waypoints
                .iter()
                .enumerate()
                .find(|&(_, &w)| field(w) < REQUIRED_CLEARANCE)
            {
                return Err(NavigatorError::NotClear(format!(
                    "waypoints[{i}] ({}, {}) is not in the free space (clearance {:.4} m), so no curve through it is clear (clearance_policy REPAIR)",
                    w.x,
                    w.y,
                    field(*w)
                )));
            }
            let options = RepairOptions {
                required_clearance: REQUIRED_CLEARANCE,
                tolerance,
                max_rounds: REPAIR_ROUNDS,
            };
            let repaired = repair(
                &query.waypoints,
                &query.timing,
                &query.end,
                query.duplicates,
                &field,
                &options,
            )?;
            tracing::debug!(
                rounds = repaired.rounds,
                added = repaired.added_waypoints,
                "clearance repaired"
            );
            Ok((
                repaired.timed.curve,
                Some(repaired.clearance.min_clearance),
                Some(before.min_clearance),
                repaired.added_waypoints,
            ))
        }
    }
}

/// Refuses a trajectory with a number that is not finite (derivatives that overflow: the
/// waypoints too far apart for the duration or limits, or an analytic curve's parameters),
/// naming the request `field` responsible; a response never carries NaN or infinity.
fn check_finite(
    samples: &[Sample],
    summary: &Summary,
    coefficients_finite: bool,
    field: &str,
) -> Result<(), NavigatorError> {
    let bad = samples.iter().find(|s| {
        ![
            s.t, s.x, s.y, s.theta, s.v, s.omega, s.dx, s.dy, s.ddx, s.ddy, s.dv, s.domega,
        ]
        .iter()
        .all(|v| v.is_finite())
    });
    let summary_finite = [
        summary.duration,
        summary.length,
        summary.max_speed,
        summary.max_turn_rate,
        summary.max_acceleration,
    ]
    .iter()
    .all(|v| v.is_finite());
    if bad.is_some() || !summary_finite || !coefficients_finite {
        let at = bad.map_or(String::new(), |s| format!(" (at t = {} s)", s.t));
        return Err(NavigatorError::invalid(
            field,
            format!(
                "the trajectory's speed, turn rate or acceleration overflows{at}: the motion is too fast for its size"
            ),
        ));
    }
    Ok(())
}

/// Samples an analytic reference curve and summarises it. The summary's maxima come from
/// the samples and a grid ten times finer (at most every 10 ms); the length integrates the
/// speed on that grid by Simpson's rule.
pub fn reference(
    curve: &dyn Curve,
    sample_period: Real,
    max_samples: usize,
) -> Result<(Vec<Sample>, Summary), NavigatorError> {
    let samples = curve.sample(sample_period, max_samples)?;
    let (t0, t1) = curve.t_range();
    let fine = (sample_period / 10.0).min(0.01);
    let steps = (((t1 - t0) / fine).ceil() as usize).clamp(2, 10_000_000);
    let steps = steps + steps % 2;
    let h = (t1 - t0) / steps as Real;
    let (mut length, mut max_v, mut max_w, mut max_a) = (0.0, 0.0_f64, 0.0_f64, 0.0_f64);
    for k in 0..=steps {
        let s = curve.eval(t0 + h * k as Real);
        let weight = if k == 0 || k == steps {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        };
        length += weight * s.v;
        max_v = max_v.max(s.v);
        max_w = max_w.max(s.omega.abs());
        max_a = max_a.max(s.ddx.hypot(s.ddy));
    }
    let summary = Summary {
        duration: t1 - t0,
        length: length * h / 3.0,
        max_speed: max_v,
        max_turn_rate: max_w,
        max_acceleration: max_a,
        min_clearance: None,
    };
    check_finite(&samples, &summary, true, "curve")?;
    Ok((samples, summary))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rumbo_curve::{Circle, Limits, Spacing};
    use rumbo_geometry::{Footprint, Polygon, WorkspaceMap};

    fn p(x: f64, y: f64) -> Point2 {
        Point2::new(x, y)
    }

    /// The AmigoBot's planning footprint (docs/design.md, "Conventions"): the square of half-side
    /// 0.18 m that bounds it at every heading, plus a 5 cm margin.
    fn amigo_footprint() -> Footprint {
        Footprint::polygon(Polygon::rectangle(-0.18, -0.18, 0.18, 0.18).unwrap()).with_margin(0.05)
    }

    /// The thesis's E3 map (docs/design.md, "Conventions") grown by the AmigoBot's footprint.
    fn e3_space() -> FreeSpace {
        let tri = |v: [(f64, f64); 3]| {
            Polygon::new_validated(v.iter().map(|&(x, y)| p(x, y)).collect()).unwrap()
        };
        let map = WorkspaceMap {
            bounds: Polygon::rectangle(-2.0, -2.0, 2.0, 2.0).unwrap(),
            obstacles: vec![
                ("a".into(), tri([(0.35, -0.30), (0.70, 0.05), (0.30, 0.25)])),
                (
                    "b".into(),
                    tri([(-0.55, -0.20), (-0.15, -0.25), (-0.35, 0.30)]),
                ),
            ],
        };
        FreeSpace::build(&map, &amigo_footprint()).unwrap()
    }

    /// The shortest path on E3 with the square footprint, from the geometry crate.
    fn e3_path() -> Vec<Point2> {
        let tri = |v: [(f64, f64); 3]| {
            Polygon::new_validated(v.iter().map(|&(x, y)| p(x, y)).collect()).unwrap()
        };
        let map = WorkspaceMap {
            bounds: Polygon::rectangle(-2.0, -2.0, 2.0, 2.0).unwrap(),
            obstacles: vec![
                ("a".into(), tri([(0.35, -0.30), (0.70, 0.05), (0.30, 0.25)])),
                (
                    "b".into(),
                    tri([(-0.55, -0.20), (-0.15, -0.25), (-0.35, 0.30)]),
                ),
            ],
        };
        let cs = rumbo_geometry::ConfigSpace::build(&map, &amigo_footprint()).unwrap();
        match cs
            .plan(p(1.2, 0.0), p(-1.0, 0.0), rumbo_geometry::Algorithm::AStar)
            .unwrap()
        {
            rumbo_geometry::PlanOutcome::Found { waypoints, .. } => waypoints,
            other => panic!("{other:?}"),
        }
    }

    /// E3 with MATLAB's not-a-knot `spline` (what the thesis ran) over 20 s, knots by chord
    /// length.
    fn query(policy: ClearancePolicy) -> GenerateQuery {
        GenerateQuery {
            waypoints: e3_path(),
            timing: Timing::Duration {
                duration: 20.0,
                spacing: Spacing::ChordLength,
            },
            end: EndCondition::NotAKnot,
            duplicates: Duplicates::Reject,
            sample_period: 0.1,
            clearance: Some(ClearanceCheck {
                space: e3_space(),
                policy,
                margin: 0.0,
            }),
            start_heading: None,
            end_heading: None,
        }
    }

    /// The demonstration on the E3 map: the plain spline through the visibility
    /// path's vertices cuts into a grown triangle; the repaired one is clear.
    #[test]
    fn e3_plain_spline_cuts_in_and_the_repaired_one_is_clear() {
        let reported = generate(&query(ClearancePolicy::Report), 1_000_000, 1e-5).unwrap();
        let plain = reported.summary.min_clearance.unwrap();
        let repaired = generate(&query(ClearancePolicy::Repair), 1_000_000, 1e-5).unwrap();
        let fixed = repaired.summary.min_clearance.unwrap();
        println!(
            "E3: plain spline clearance {plain:.5} m, repaired {fixed:.6} m with {} added knots",
            repaired.repair_knots
        );
        assert!(plain < -1e-3, "the plain spline should cut in: {plain}");
        assert!(fixed >= REQUIRED_CLEARANCE, "repaired clearance {fixed}");
        assert!(repaired.repair_knots > 0);
        assert_eq!(repaired.unrepaired_min_clearance, Some(plain));
        // Independent check on dense samples of the repaired curve.
        let space = e3_space();
        let worst = repaired
            .exact
            .curve()
            .sample(0.001, 100_000)
            .unwrap()
            .iter()
            .map(|s| space.signed_distance(s.position()))
            .fold(f64::INFINITY, f64::min);
        assert!(
            worst >= -2e-6,
            "dense samples of the repaired curve reach {worst}"
        );
        let err = generate(&query(ClearancePolicy::Reject), 1_000_000, 1e-5)
            .err()
            .expect("rejected");
        assert!(matches!(err, NavigatorError::NotClear(_)), "{err}");

        // rumbo's defaults (clamped ends, chord-length knots) on the same path.
        let mut ours = query(ClearancePolicy::Report);
        ours.timing = Timing::Duration {
            duration: 20.0,
            spacing: Spacing::ChordLength,
        };
        ours.end = EndCondition::at_rest();
        let ours = generate(&ours, 1_000_000, 1e-5)
            .unwrap()
            .summary
            .min_clearance
            .unwrap();
        println!("E3: rumbo's clamped chord-length spline clearance {ours:.6} m");
    }

    #[test]
    fn limits_time_the_curve_and_samples_end_exactly() {
        let mut q = query(ClearancePolicy::Repair);
        q.end = EndCondition::at_rest();
        q.timing = Timing::Limits {
            limits: Limits {
                v_max: Some(0.3),
                a_max: Some(0.3),
                omega_max: Some(0.87),
                ..Limits::default()
            },
            spacing: Spacing::ChordLength,
        };
        let g = generate(&q, 1_000_000, 1e-4).unwrap();
        assert!(
            g.summary.max_speed <= 0.3 + 1e-9 && g.summary.max_turn_rate <= 0.87 + 1e-9,
            "{:?}",
            g.summary
        );
        assert!(g.summary.max_acceleration <= 0.3 + 1e-9);
        let last = g.samples.last().unwrap();
        assert_eq!(last.t, g.summary.duration);
        assert!(
            last.v.abs() < 1e-9 && g.samples[0].v.abs() < 1e-9,
            "clamped: starts and ends at rest"
        );
        assert!(
            g.samples
                .iter()
                .all(|s| s.theta.is_finite() && s.omega.is_finite())
        );
    }

    /// Found by the `trajectory_request` fuzz target: waypoints 1e175 m apart in 3.6 s
    /// gave samples with v = NaN (the coordinate edge now refuses those; this guards
    /// what is left, motion too fast for its size). The answer is INVALID_ARGUMENT
    /// naming the timing, never a NaN sample.
    #[test]
    fn overflowing_motion_is_refused_not_sampled_as_nan() {
        let q = GenerateQuery {
            waypoints: vec![p(0.0, 0.0), p(1e6, 1e6)],
            timing: Timing::Duration {
                // Finite coefficients (~1e246), but |ṗ|² overflows near the clamped ends.
                duration: 1e-80,
                spacing: Spacing::ChordLength,
            },
            end: EndCondition::at_rest(),
            duplicates: Duplicates::Reject,
            sample_period: 0.1,
            clearance: None,
            start_heading: None,
            end_heading: None,
        };
        let Err(err) = generate(&q, 1000, 1e-4) else {
            panic!("refused")
        };
        assert!(
            matches!(&err, NavigatorError::InvalidArgument { field, .. } if field == "timing"),
            "{err}"
        );
        let e = rumbo_curve::Epicycle {
            a1: 1e300,
            a2: 1.0,
            w1: 1e300,
            w2: 1.0,
            phi1: 0.0,
            phi2: 0.0,
            center: p(0.0, 0.0),
            duration: 1.0,
        }
        .validated()
        .unwrap();
        let Err(err) = reference(&e, 0.1, 1000) else {
            panic!("refused")
        };
        assert!(
            matches!(&err, NavigatorError::InvalidArgument { field, .. } if field == "curve"),
            "{err}"
        );
    }

    /// Found by the `trajectory_request` fuzz target: waypoints outside the map's bounds
    /// with clearance_policy REPAIR ran all repair rounds (13 s in the fuzzer). A waypoint
    /// that is not free is refused at once, naming it.
    #[test]
    fn a_waypoint_outside_the_free_space_is_not_repaired() {
        let mut q = query(ClearancePolicy::Repair);
        q.waypoints = vec![p(1.2, 0.0), p(1.7, 0.0), p(1.7, 1.9)];
        let started = std::time::Instant::now();
        let err = generate(&q, 1_000_000, 1e-4).err().expect("refused");
        assert!(
            matches!(&err, NavigatorError::NotClear(m) if m.contains("waypoints[2]")),
            "{err}"
        );
        assert!(
            started.elapsed().as_secs_f64() < 2.0,
            "{:?}",
            started.elapsed()
        );
    }

    #[test]
    fn a_circle_reference_has_exact_figures() {
        let c = Circle {
            center: p(0.0, 0.0),
            radius: 1.0,
            angular_speed: 0.5,
            phase: 0.0,
            duration: 10.0,
        }
        .validated()
        .unwrap();
        let (samples, summary) = reference(&c, 0.1, 1000).unwrap();
        assert_eq!(samples.len(), 101);
        assert!((summary.length - 5.0).abs() < 1e-9, "{}", summary.length);
        assert!((summary.max_speed - 0.5).abs() < 1e-12);
        assert!((summary.max_turn_rate - 0.5).abs() < 1e-12);
    }
}
