//! The plain data the figures draw. No gRPC types: the experiment runner and the CLI fill
//! these from whatever they have (plan responses, follow feedback, recordings).
//!
//! Every point is in the `map` frame, in metres; times in seconds (a run's `t` counts from
//! its clock's start); angles in radians, counter-clockwise positive.

/// A point of the plane `(x, y)` (m, `map` frame).
pub type Point = (f64, f64);

/// A workspace and what the planner made of it (thesis figures 2.6, 4.8 and 4.9).
///
/// Empty vectors and `None`s are simply not drawn, so the same struct serves a bare map, a
/// planned path and a path with the trajectory that followed it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Workspace {
    /// The region the robot must stay in: a polygon, vertices listed once (m). For the
    /// benchmark format's `[xmin, ymin, xmax, ymax]` use [`Workspace::rectangle`].
    pub bounds: Vec<Point>,
    /// The obstacles as given (drawn filled), each a polygon with its vertices listed once.
    pub obstacles: Vec<Vec<Point>>,
    /// The obstacles grown by the robot's footprint, P ⊕ (−R) (drawn outlined); the convex
    /// parts of every obstacle, flattened.
    pub grown: Vec<Vec<Point>>,
    /// Edges of the visibility graph as segments (drawn thin).
    pub graph_edges: Vec<(Point, Point)>,
    /// The planned path, start to goal (drawn thick).
    pub path: Vec<Point>,
    /// Start of the path (a marker).
    pub start: Option<Point>,
    /// Goal of the path (a marker).
    pub goal: Option<Point>,
    /// A reference trajectory, sampled in time (drawn dashed), e.g. the navigator's spline.
    pub reference: Vec<Point>,
    /// The trajectory the robot actually followed (drawn solid).
    pub actual: Vec<Point>,
}

impl Workspace {
    /// The rectangle `[xmin, ymin, xmax, ymax]` as a counter-clockwise polygon.
    pub fn rectangle(xmin: f64, ymin: f64, xmax: f64, ymax: f64) -> Vec<Point> {
        vec![(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)]
    }
}

/// One sample of a motion: a pose with its speeds (reference or measured).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct State {
    /// Time (s).
    pub t: f64,
    /// Position x (m).
    pub x: f64,
    /// Position y (m).
    pub y: f64,
    /// Heading (rad).
    pub theta: f64,
    /// Linear speed (m/s).
    pub v: f64,
    /// Turn rate (rad/s).
    pub omega: f64,
}

/// A left/right pair at one time: wheel torques (N·m) or wheel speeds (rad/s).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WheelPair {
    /// Time (s).
    pub t: f64,
    /// Left wheel.
    pub left: f64,
    /// Right wheel.
    pub right: f64,
}

/// One tracking run (thesis sections 4.2-4.4): the reference, what the robot did and what
/// the pilot commanded.
///
/// The experiment runner fills it from the controller's `FollowFeedback` stream: `reference`
/// from `feedback.reference`, `actual` from `feedback.pose` (with the robot state's `v`,
/// `omega`), `torques` from the applied torques, `wheel_speeds` from the measured or
/// commanded wheel speeds. Vectors may be empty (that figure then has no line) and need
/// not share time stamps.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Run {
    /// The reference, ordered by time.
    pub reference: Vec<State>,
    /// The measured states, ordered by time.
    pub actual: Vec<State>,
    /// Wheel torques (N·m), ordered by time.
    pub torques: Vec<WheelPair>,
    /// Wheel speeds (rad/s), ordered by time.
    pub wheel_speeds: Vec<WheelPair>,
}

/// The tracking error at one time: reference minus actual (thesis 4.2: "la diferencia entre
/// la posición deseada y la medida, para cada variable").
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PoseError {
    /// Time (s).
    pub t: f64,
    /// x_r − x (m).
    pub x: f64,
    /// y_r − y (m).
    pub y: f64,
    /// θ_r − θ wrapped to (−π, π] (rad).
    pub theta: f64,
}

impl Run {
    /// The pose errors at the times of `actual`, with the reference interpolated linearly
    /// in time (headings along the shorter arc). Samples outside the reference's time span
    /// are left out. O(n + m) for time-ordered inputs; empty when either side is empty.
    pub fn errors(&self) -> Vec<PoseError> {
        let reference = &self.reference;
        let mut out = Vec::with_capacity(self.actual.len());
        let Some(first) = reference.first() else {
            return out;
        };
        let last = reference[reference.len() - 1];
        let mut k = 0;
        for a in &self.actual {
            if !(a.t >= first.t && a.t <= last.t) {
                continue;
            }
            while k + 1 < reference.len() && reference[k + 1].t < a.t {
                k += 1;
            }
            let r0 = reference[k];
            let r = match reference.get(k + 1) {
                Some(r1) if r1.t > r0.t => {
                    let s = ((a.t - r0.t) / (r1.t - r0.t)).clamp(0.0, 1.0);
                    State {
                        t: a.t,
                        x: r0.x + s * (r1.x - r0.x),
                        y: r0.y + s * (r1.y - r0.y),
                        theta: r0.theta + s * wrap_angle(r1.theta - r0.theta),
                        v: r0.v + s * (r1.v - r0.v),
                        omega: r0.omega + s * (r1.omega - r0.omega),
                    }
                }
                _ => r0,
            };
            out.push(PoseError {
                t: a.t,
                x: r.x - a.x,
                y: r.y - a.y,
                theta: wrap_angle(r.theta - a.theta),
            });
        }
        out
    }
}

/// A named series of values over time, for [`crate::time_series_svg`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TimeSeries {
    /// Legend entry.
    pub name: String,
    /// Times (s).
    pub t: Vec<f64>,
    /// Values, as many as `t`; extra values on either side are ignored.
    pub y: Vec<f64>,
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let w = a.rem_euclid(TAU);
    if w > PI { w - TAU } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(t: f64, x: f64, theta: f64) -> State {
        State {
            t,
            x,
            theta,
            ..Default::default()
        }
    }

    #[test]
    fn errors_interpolate_the_reference_at_the_actual_times() {
        let run = Run {
            reference: vec![s(0.0, 0.0, 3.0), s(1.0, 1.0, -3.0)],
            actual: vec![s(-0.5, 0.0, 0.0), s(0.5, 0.25, 3.1), s(2.0, 0.0, 0.0)],
            ..Default::default()
        };
        let e = run.errors();
        assert_eq!(e.len(), 1, "samples outside the reference are left out");
        assert!((e[0].x - 0.25).abs() < 1e-12);
        // 3.0 → −3.0 the short way passes π: halfway is π (≡ −π); minus 3.1.
        let expected = wrap_angle(std::f64::consts::PI - 3.1);
        assert!((e[0].theta - expected).abs() < 1e-12, "{}", e[0].theta);
    }

    #[test]
    fn wrap_angle_lands_in_the_half_open_interval() {
        use std::f64::consts::PI;
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(0.5) - 0.5).abs() < 1e-12);
        assert!((wrap_angle(-7.0) - (-7.0 + 2.0 * PI)).abs() < 1e-12);
    }
}
