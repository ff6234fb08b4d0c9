//! `trajectory_request`: `GenerateRequest`s and `ReferenceRequest`s through the trajectory
//! service exactly as its handlers run them (`rumbo_trajectory::grpc::generate` and
//! `::reference`), with `max_samples` set to 20 000 so one execution stays fast.
//!
//! Checks, besides "never panics": the sample bound, finite numbers and increasing times; the
//! segments read back as a curve from the first to the last waypoint; limit timing respected
//! (1e-6 relative); repaired clearance. In full: docs/testing.md, "trajectory_request".

use arbitrary::{Arbitrary, Unstructured};
use prost::Message;
use rumbo_proto::common::v1 as common;
use rumbo_proto::trajectory::v1 as pb;
use rumbo_trajectory::settings::TrajectorySettings;

use crate::spec::{self, Budget, Coord, FootprintSpec, MapSpec, P};
use crate::{Input, input};

/// The `max_samples` setting used here.
pub const MAX_SAMPLES: usize = 20_000;

/// A positive number.
#[derive(Debug, Clone, Copy, Arbitrary)]
pub enum Positive {
    /// 0: "unset" for limits and the period.
    Zero,
    /// Tenths, 0.1 to 25.6.
    Tenths(u8),
    /// Hundredths, 0.01 to 655.36.
    Hundredths(u16),
    Raw(f64),
}

impl Positive {
    fn value(self) -> f64 {
        match self {
            Positive::Zero => 0.0,
            Positive::Tenths(t) => (f64::from(t) + 1.0) / 10.0,
            Positive::Hundredths(h) => (f64::from(h) + 1.0) / 100.0,
            Positive::Raw(v) => v,
        }
    }
}

#[derive(Debug, Arbitrary)]
pub enum TimingSpec {
    None,
    Duration(Positive),
    Limits {
        max_speed: Positive,
        max_acceleration: Positive,
        max_turn_rate: Positive,
        max_wheel_speed: Positive,
        wheel_radius: Positive,
        half_track: Positive,
        max_angular_acceleration: Positive,
    },
}

#[derive(Debug, Arbitrary)]
pub struct GenerateSpec {
    pub waypoints: Vec<P>,
    pub timing: TimingSpec,
    /// Enum values: 0..=3 known (SplineType, KnotSpacing, ClearancePolicy), others refused.
    pub spline: u8,
    pub knot_spacing: u8,
    pub sample_period: Positive,
    pub map: Option<MapSpec>,
    pub footprint: Option<FootprintSpec>,
    pub clearance_policy: u8,
    pub merge_repeated_waypoints: bool,
    pub start_heading: Option<f64>,
    pub end_heading: Option<f64>,
}

fn small_enum(v: u8, known: u8) -> i32 {
    if v < 250 {
        i32::from(v % known)
    } else {
        i32::from(v)
    }
}

/// Most structured waypoints.
const MAX_WAYPOINTS: usize = 24;

impl GenerateSpec {
    fn request(&self) -> pb::GenerateRequest {
        use pb::generate_request::Timing as T;
        let mut budget = Budget(spec::MAX_VERTICES);
        let footprint = self.footprint.as_ref().map(|f| f.to_proto(&mut budget));
        let map = self.map.as_ref().map(|m| m.to_proto("fuzz", &mut budget));
        pb::GenerateRequest {
            waypoints: self
                .waypoints
                .iter()
                .take(MAX_WAYPOINTS)
                .map(|p| p.vec2())
                .collect(),
            timing: match &self.timing {
                TimingSpec::None => None,
                TimingSpec::Duration(d) => Some(T::Duration(d.value())),
                TimingSpec::Limits {
                    max_speed,
                    max_acceleration,
                    max_turn_rate,
                    max_wheel_speed,
                    wheel_radius,
                    half_track,
                    max_angular_acceleration,
                } => Some(T::Limits(pb::Limits {
                    max_speed: max_speed.value(),
                    max_acceleration: max_acceleration.value(),
                    max_turn_rate: max_turn_rate.value(),
                    max_wheel_speed: max_wheel_speed.value(),
                    wheel_radius: wheel_radius.value(),
                    half_track: half_track.value(),
                    max_angular_acceleration: max_angular_acceleration.value(),
                })),
            },
            spline: small_enum(self.spline, 4),
            knot_spacing: small_enum(self.knot_spacing, 3),
            sample_period: self.sample_period.value(),
            map,
            footprint,
            clearance_policy: small_enum(self.clearance_policy, 4),
            merge_repeated_waypoints: self.merge_repeated_waypoints,
            start_heading: self.start_heading,
            end_heading: self.end_heading,
        }
    }
}

#[derive(Debug, Arbitrary)]
pub enum CurveSpec {
    None,
    Epicycle {
        a1: Coord,
        a2: Coord,
        w1: Coord,
        w2: Coord,
        phi1: Coord,
        phi2: Coord,
        center: Option<P>,
    },
    Circle {
        center: Option<P>,
        radius: Coord,
        angular_rate: Coord,
        phase: Coord,
    },
    Line {
        start: Option<P>,
        heading: Coord,
        speed: Coord,
    },
}

#[derive(Debug, Arbitrary)]
pub struct ReferenceSpec {
    pub curve: CurveSpec,
    pub duration: Positive,
    pub sample_period: Positive,
}

impl ReferenceSpec {
    fn request(&self) -> pb::ReferenceRequest {
        use common::reference_curve::Curve as K;
        let v = |c: &Coord| c.value();
        let curve = match &self.curve {
            CurveSpec::None => None,
            CurveSpec::Epicycle {
                a1,
                a2,
                w1,
                w2,
                phi1,
                phi2,
                center,
            } => Some(K::Epicycle(common::Epicycle {
                a1: v(a1),
                a2: v(a2),
                w1: v(w1),
                w2: v(w2),
                phi1: v(phi1),
                phi2: v(phi2),
                center: center.map(P::vec2),
            })),
            CurveSpec::Circle {
                center,
                radius,
                angular_rate,
                phase,
            } => Some(K::Circle(common::Circle {
                center: center.map(P::vec2),
                radius: v(radius),
                angular_rate: v(angular_rate),
                phase: v(phase),
            })),
            CurveSpec::Line {
                start,
                heading,
                speed,
            } => Some(K::Line(common::Line {
                start: start.map(P::vec2),
                heading: v(heading),
                speed: v(speed),
            })),
        };
        pb::ReferenceRequest {
            curve: Some(common::ReferenceCurve { curve }),
            duration: self.duration.value(),
            sample_period: self.sample_period.value(),
        }
    }
}

#[derive(Debug, Arbitrary)]
pub enum RequestSpec {
    Generate(GenerateSpec),
    Reference(ReferenceSpec),
}

/// `Reference` requests longer than this are skipped: the service evaluates the curve on a
/// 10 ms grid for its summary (up to 10 million evaluations by design), which is correct
/// but would make the fuzzer crawl.
const MAX_REFERENCE_DURATION: f64 = 1000.0;

pub fn run(data: &[u8]) {
    let settings = TrajectorySettings {
        max_samples: MAX_SAMPLES,
        ..TrajectorySettings::default()
    };
    match input(data) {
        None => {}
        Some(Input::Raw(bytes)) => {
            // The second byte picks the message.
            let Some((&which, bytes)) = bytes.split_first() else {
                return;
            };
            if which & 1 == 0 {
                let Ok(req) = pb::GenerateRequest::decode(bytes) else {
                    return;
                };
                if req.waypoints.len() > 4 * MAX_WAYPOINTS
                    || spec::vertex_count(req.map.as_ref(), req.footprint.as_ref())
                        > spec::MAX_RAW_VERTICES
                    || req
                        .map
                        .as_ref()
                        .is_some_and(|m| m.obstacles.len() > spec::MAX_RAW_OBSTACLES)
                {
                    return;
                }
                generate(&req, &settings);
            } else {
                let Ok(req) = pb::ReferenceRequest::decode(bytes) else {
                    return;
                };
                reference(req);
            }
        }
        Some(Input::Structured(bytes)) => {
            let Ok(s) = RequestSpec::arbitrary_take_rest(Unstructured::new(bytes)) else {
                return;
            };
            match s {
                RequestSpec::Generate(g) => generate(&g.request(), &settings),
                RequestSpec::Reference(r) => reference(r.request()),
            }
        }
    }
}

fn check_samples(samples: &[common::TrajectorySample], duration: f64) {
    assert!(
        !samples.is_empty() && samples.len() <= MAX_SAMPLES,
        "{}",
        samples.len()
    );
    for s in samples {
        for v in [
            s.t, s.x, s.y, s.theta, s.v, s.omega, s.dx, s.dy, s.ddx, s.ddy, s.dv, s.domega,
        ] {
            assert!(v.is_finite(), "non-finite sample {s:?}");
        }
    }
    // The first sample is at 0, unless the whole curve is shorter than 1e-9 periods: then
    // the one sample is its end (`sample_times` replaces a time that close to the end).
    assert!(
        samples[0].t == 0.0 || (samples.len() == 1 && samples[0].t == duration),
        "first sample at {}",
        samples[0].t
    );
    assert_eq!(samples.last().unwrap().t, duration, "last sample time");
    assert!(
        samples.windows(2).all(|w| w[0].t < w[1].t),
        "sample times must increase"
    );
}

/// One `Generate` call and the checks of its response.
pub fn generate(req: &pb::GenerateRequest, settings: &TrajectorySettings) {
    crate::debug(&req);
    let resp = match rumbo_trajectory::grpc::generate(req, settings) {
        Ok(r) => r,
        Err(e) => {
            let _ = tonic_status_text(&e);
            return;
        }
    };
    let traj = resp.trajectory.as_ref().expect("a trajectory");
    let summary = traj.summary.as_ref().expect("a summary");
    assert!(
        summary.duration > 0.0 && summary.duration.is_finite(),
        "{summary:?}"
    );
    check_samples(&traj.samples, summary.duration);
    // What the controller does with it.
    let curve = rumbo_edge::trajectory::trajectory_curve(traj, "trajectory")
        .unwrap_or_else(|e| panic!("the response's exact form does not read back: {e}"));
    assert_eq!(curve.t_range(), (0.0, summary.duration));
    let first = &req.waypoints[0];
    let last = req.waypoints.last().unwrap();
    let scale = req
        .waypoints
        .iter()
        .map(|p| p.x.abs().max(p.y.abs()))
        .fold(1.0, f64::max);
    let (a, b) = (curve.eval(0.0), curve.eval(summary.duration));
    assert!(
        (a.x - first.x).abs() <= 1e-9 * scale && (a.y - first.y).abs() <= 1e-9 * scale,
        "the curve does not start at the first waypoint: {a:?} vs {first:?}"
    );
    // A merged last waypoint may be replaced by the one within 1e-9 m before it.
    let tol = 1e-9 + 1e-7 * scale;
    assert!(
        (b.x - last.x).abs() <= tol && (b.y - last.y).abs() <= tol,
        "the curve does not end at the last waypoint: {b:?} vs {last:?}"
    );
    if let Some(pb::generate_request::Timing::Limits(l)) = &req.timing {
        let limits = rumbo_trajectory::convert::limits(l).expect("accepted limits");
        // The certified timing, checked at 2001 instants.
        let over = |value: f64, limit: Option<f64>| limit.is_some_and(|l| value > l * (1.0 + 1e-6));
        for i in 0..=2000 {
            let x = curve.eval(summary.duration * i as f64 / 2000.0);
            let rim = match (
                limits.wheel_speed_max,
                limits.wheel_radius,
                limits.half_track,
            ) {
                (Some(_), Some(r), Some(b)) => (x.v.abs() + b * x.omega.abs()) / r,
                _ => 0.0,
            };
            assert!(
                !(over(x.v, limits.v_max)
                    || over(x.omega.abs(), limits.omega_max)
                    || over(x.ddx.hypot(x.ddy), limits.a_max)
                    || over(rim, limits.wheel_speed_max)),
                "limit-timed trajectory exceeds its limits at {x:?}"
            );
        }
    }
    let policy = pb::ClearancePolicy::try_from(req.clearance_policy).expect("accepted policy");
    if req.map.is_some() {
        let min = summary.min_clearance.expect("a map gives a clearance");
        assert!(resp.unrepaired_min_clearance.is_some());
        if matches!(
            policy,
            pb::ClearancePolicy::Unspecified
                | pb::ClearancePolicy::Repair
                | pb::ClearancePolicy::Reject
        ) {
            assert!(
                min >= rumbo_trajectory::navigator::REQUIRED_CLEARANCE,
                "accepted with clearance {min} under {policy:?}"
            );
        }
    } else {
        assert!(summary.min_clearance.is_none() && resp.repair_knots == 0);
    }
}

/// One `Reference` call and the checks of its response.
pub fn reference(req: pb::ReferenceRequest) {
    crate::debug(&req);
    if !(req.duration <= MAX_REFERENCE_DURATION) {
        return;
    }
    let resp = match rumbo_trajectory::grpc::reference(req, MAX_SAMPLES) {
        Ok(r) => r,
        Err(e) => {
            let _ = tonic_status_text(&e);
            return;
        }
    };
    let traj = resp.trajectory.as_ref().expect("a trajectory");
    let summary = traj.summary.as_ref().expect("a summary");
    check_samples(&traj.samples, summary.duration);
    for v in [
        summary.length,
        summary.max_speed,
        summary.max_turn_rate,
        summary.max_acceleration,
    ] {
        assert!(v.is_finite() && v >= 0.0, "{summary:?}");
    }
    // What the controller does with an analytic reference.
    rumbo_edge::trajectory::trajectory_curve(traj, "trajectory")
        .unwrap_or_else(|e| panic!("the response's curve does not read back: {e}"));
}

/// The error as the client sees it.
fn tonic_status_text(e: &rumbo_trajectory::error::NavigatorError) -> String {
    e.to_string()
}
