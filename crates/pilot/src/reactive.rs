//! The reactive layer (issue #24; thesis section 1.4, equations (1.36)-(1.40), annex D):
//! what the range sensors echo becomes repulsive potentials, an *Evade-Obstacle* schema
//! summed with the tracking law's *Keep-Path* and *Go-to-Goal*, and a check that stops the
//! robot when a sensed obstacle lies on its stopping path, so the mission can plan around
//! it. The forms, the gains and how a force enters a law that commands speeds:
//! `docs/pilot.md`, "The reactive layer".

use rumbo_math::{Point2, Pose2, Real, Vec2 as Vector2, check};

use crate::vocabulary::LawError;

impl From<&rumbo_robot::Reading> for Range {
    /// A simulated sensor's reading.
    fn from(r: &rumbo_robot::Reading) -> Self {
        Range {
            position: r.position,
            angle: r.angle,
            range: r.range,
            max_range: r.max_range,
            beam_width: r.beam_width,
            t: r.t,
        }
    }
}

/// One range reading as the pilot takes it (robot frame: x forward, y left).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Where the sensor sits (m).
    pub position: Point2,
    /// Where it points, from the robot's x axis (rad).
    pub angle: Real,
    /// The range to the echo (m); `max_range` or more: nothing echoed.
    pub range: Real,
    /// The farthest range the sensor reports (m).
    pub max_range: Real,
    /// The full width of its cone (rad; 0: one ray): the echo is somewhere on the arc of
    /// this width at `range`.
    pub beam_width: Real,
    /// When it was taken (s, robot clock).
    pub t: Real,
}

/// How far (m) from the echo that stopped the robot the echoes of the same obstacle reach:
/// those are what the mission plans around.
pub const CLUSTER: Real = 0.6;

/// Points across each reading's arc (one for a ray).
const ARC_POINTS: usize = 5;

/// The echoes the map does not explain, as points in the map frame, each from where the
/// robot was when it was taken (`pose_at` its time):
/// of each reading below its maximum range, [`ARC_POINTS`] points across its arc at the
/// range (one for a ray), all of them unless one lies within `tolerance` of the map
/// (`mapped` gives a point's signed distance to the map's obstacles and bounds, negative
/// inside; none: every echo counts). A whole arc, because a sonar does not say where on
/// its cone the echo came from. O(readings · map query).
pub fn unmapped_points(
    pose_at: impl Fn(Real) -> Pose2,
    ranges: &[Range],
    mapped: Option<&dyn Fn(Point2) -> Real>,
    tolerance: Real,
) -> Vec<Point2> {
    let mut points = Vec::new();
    for r in ranges {
        if !(r.range.is_finite() && r.range >= 0.0 && r.range < r.max_range) {
            continue;
        }
        let n = if r.beam_width > 0.0 { ARC_POINTS } else { 1 };
        let start = points.len();
        for j in 0..n {
            let off = if n == 1 {
                0.0
            } else {
                r.beam_width * (j as Real / (n - 1) as Real - 0.5)
            };
            let one = Range {
                angle: r.angle + off,
                ..*r
            };
            points.extend(sensed_points(&pose_at(r.t), std::slice::from_ref(&one)));
        }
        if let Some(distance) = mapped
            && points[start..].iter().any(|q| distance(*q) <= tolerance)
        {
            points.truncate(start);
        }
    }
    points
}

/// `points` less those another reading (with the pose it was taken from) rules out: a
/// sonar's first echo within its cone is
/// at its range, so nothing lies in its cone nearer than that; an arc point that lies
/// inside another reading's cone more than `tolerance` nearer than that reading's range
/// is free (the echo came from elsewhere on its arc). A ray (lidar beam) rules out only
/// the points on its line. What is left of a wide arc is where the obstacle can be.
/// O(points · readings).
pub fn consistent(points: &[Point2], readings: &[(Range, Pose2)], tolerance: Real) -> Vec<Point2> {
    let sensors: Vec<(Point2, Real, &Range)> = readings
        .iter()
        .filter(|(r, _)| r.range.is_finite() && r.range >= 0.0)
        .map(|(r, pose)| {
            let (s, c) = pose.theta.sin_cos();
            let origin = Point2::new(
                pose.x + c * r.position.x - s * r.position.y,
                pose.y + s * r.position.x + c * r.position.y,
            );
            (origin, pose.theta + r.angle, r)
        })
        .collect();
    points
        .iter()
        .copied()
        .filter(|q| {
            !sensors.iter().any(|(origin, axis, r)| {
                let d = q - origin;
                let distance = d.norm();
                let off = rumbo_math::wrap_angle(d.y.atan2(d.x) - axis).abs();
                let half = (0.5 * r.beam_width).max(1e-3);
                off <= half && distance < r.range - tolerance
            })
        })
        .collect()
}

/// The obstacle points the readings echo from, in the map frame, for a robot at `pose`:
/// one per reading below its maximum range (a reading at the maximum saw nothing). O(n).
pub fn sensed_points(pose: &Pose2, ranges: &[Range]) -> Vec<Point2> {
    let (s, c) = pose.theta.sin_cos();
    ranges
        .iter()
        .filter(|r| r.range.is_finite() && r.range >= 0.0 && r.range < r.max_range)
        .map(|r| {
            let (rs, rc) = (r.angle + pose.theta).sin_cos();
            Point2::new(
                pose.x + c * r.position.x - s * r.position.y + r.range * rc,
                pose.y + s * r.position.x + c * r.position.y + r.range * rs,
            )
        })
        .collect()
}

/// The repulsive potential of one sensed point, as a function of the clearance r (m)
/// between the point and the robot's boundary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Repulsion {
    /// (1.38) V = k / r, cut off beyond the influence radius r₁: |F| = k / r².
    Inverse,
    /// (1.39) V = ½ k (1/r − 1/r₁)² within r₁: |F| = k (1/r − 1/r₁) / r².
    InverseSquared,
    /// (1.40) V = c − k r within r₁: |F| = k.
    Linear,
}

/// The speed-dependent damping force of the thesis, applied near sensed obstacles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Damping {
    /// (1.36) F_v = −k_v v.
    Linear,
    /// (1.37) F_v = −k_v |v| v.
    Quadratic,
}

/// Gains and shape of the reactive layer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReactiveParams {
    /// The repulsive potential's form.
    pub repulsion: Repulsion,
    /// Its gain k (m³/s² for (1.38) and (1.39), m/s² for (1.40)).
    pub gain: Real,
    /// The influence radius r₁ (m, > 0): points farther from the robot's boundary push
    /// nothing.
    pub influence: Real,
    /// The damping's form.
    pub damping: Damping,
    /// Its gain k_v (1/s for (1.36), 1/m for (1.37)), scaled by how deep the nearest
    /// point is inside r₁ (so it vanishes with nothing near).
    pub damping_gain: Real,
    /// How long the sum of forces acts on the commanded twist (s, > 0): Δv = T F_x and
    /// ΔΩ = T F_y / ℓ, with F in the robot frame.
    pub horizon: Real,
    /// The lever ℓ (m, > 0) that turns the lateral force into a turn rate: a point ℓ
    /// ahead of the axle is pushed sideways.
    pub lever: Real,
    /// The robot's radius (m, ≥ 0): clearances are measured from a disc of this radius
    /// about the axle centre (the AmigoBot's swing radius, 0.18 m).
    pub radius: Real,
    /// Extra room (m, ≥ 0): the robot is stopped when the path it needs to brake would
    /// bring a sensed point within `radius + stop_margin` of its axle centre.
    pub stop_margin: Real,
    /// How far ahead along the reference (s of trajectory time, ≥ 0) an echo within
    /// `radius + stop_margin` of the reference's path blocks it: such an obstacle is left
    /// to the mission to plan around, not to the layer to push through.
    pub look_ahead: Real,
    /// How long (s, > 0) the layer may hold the robot nearly still against the law's will
    /// (a local minimum of the summed potentials: an obstacle straight ahead) before the
    /// robot counts as blocked.
    pub stuck_time: Real,
}

/// The layer holds the robot when it leaves less than this fraction of the law's speed.
pub const HELD_FRACTION: Real = 0.2;

impl Default for ReactiveParams {
    /// (1.39) with k = 0.02 m³/s² and r₁ = 0.5 m, damping (1.36) k_v = 1.5 1/s, T = 0.5 s,
    /// ℓ = 0.2 m, the AmigoBot's 0.18 m radius, a 15 cm stop margin (room for the path
    /// planned around the obstacle to start on) and 1 s stuck (docs/pilot.md, "The
    /// reactive layer", for how they were chosen).
    fn default() -> Self {
        Self {
            repulsion: Repulsion::InverseSquared,
            gain: 0.02,
            influence: 0.5,
            damping: Damping::Linear,
            damping_gain: 1.5,
            horizon: 0.5,
            lever: 0.2,
            radius: 0.18,
            stop_margin: 0.15,
            look_ahead: 2.0,
            stuck_time: 1.0,
        }
    }
}

impl ReactiveParams {
    /// Checks every gain; the error names the field as `reactive.<field>`.
    pub fn validate(&self) -> Result<(), LawError> {
        check::non_negative("reactive.gain", self.gain)?;
        check::positive("reactive.influence", self.influence)?;
        check::non_negative("reactive.damping_gain", self.damping_gain)?;
        check::positive("reactive.horizon", self.horizon)?;
        check::positive("reactive.lever", self.lever)?;
        check::non_negative("reactive.radius", self.radius)?;
        check::non_negative("reactive.stop_margin", self.stop_margin)?;
        check::non_negative("reactive.look_ahead", self.look_ahead)?;
        check::positive("reactive.stuck_time", self.stuck_time)?;
        Ok(())
    }

    /// |F| of one point at clearance `r` (m) from the robot's boundary (1.38)-(1.40);
    /// 0 beyond the influence radius. Clearances below 1 mm count as 1 mm.
    pub fn magnitude(&self, r: Real) -> Real {
        if r > self.influence {
            return 0.0;
        }
        let r = r.max(1e-3);
        match self.repulsion {
            Repulsion::Inverse => self.gain / (r * r),
            Repulsion::InverseSquared => self.gain * (1.0 / r - 1.0 / self.influence) / (r * r),
            Repulsion::Linear => self.gain,
        }
    }
}

/// What the reactive layer made of one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evasion {
    /// The commanded speed after the layer (m/s).
    pub v: Real,
    /// The commanded turn rate after the layer (rad/s).
    pub omega: Real,
    /// The sum of the repulsive forces (m/s², map frame).
    pub force: Vector2,
    /// The damping force along the robot's heading (m/s²).
    pub damping: Real,
    /// The clearance (m) of the nearest sensed point from the robot's boundary.
    pub nearest: Option<Real>,
}

/// The sum of the repulsive forces of `points` on a robot at `at` (m/s², map frame):
/// each pushes along the line from the point to the robot's centre. O(n).
pub fn repulsion(params: &ReactiveParams, at: Point2, points: &[Point2]) -> Vector2 {
    points.iter().fold(Vector2::zeros(), |sum, q| {
        let d = at - q;
        let distance = d.norm();
        if distance <= 0.0 {
            return sum;
        }
        sum + d / distance * params.magnitude(distance - params.radius)
    })
}

/// Evade-Obstacle summed with the tracking law's command (v, Ω) for a robot at `pose`
/// moving at `v_measured` (m/s): the repulsion and damping in the robot frame act for the
/// horizon, the speed only towards zero (the layer slows and steers; it never speeds the
/// robot up nor reverses it), and the result is the law's command plus the schema's
/// change. With no point within the influence radius the command is unchanged. O(n).
pub fn evade(
    params: &ReactiveParams,
    pose: &Pose2,
    v_measured: Real,
    (v, omega): (Real, Real),
    points: &[Point2],
) -> Evasion {
    let at = Point2::new(pose.x, pose.y);
    let nearest = points
        .iter()
        .map(|q| (at - q).norm() - params.radius)
        .min_by(Real::total_cmp);
    let force = repulsion(params, at, points);
    let depth = nearest.map_or(0.0, |r| {
        ((params.influence - r) / params.influence).clamp(0.0, 1.0)
    });
    let damping = -depth
        * params.damping_gain
        * match params.damping {
            Damping::Linear => v_measured,
            Damping::Quadratic => v_measured.abs() * v_measured,
        };
    let (s, c) = pose.theta.sin_cos();
    let (fx, fy) = (c * force.x + s * force.y, -s * force.x + c * force.y);
    let dv = params.horizon * (fx + damping);
    let new_v = if v >= 0.0 {
        (v + dv).clamp(0.0, v)
    } else {
        (v + dv).clamp(v, 0.0)
    };
    // Driving backwards, the lever points behind: the same push turns the other way.
    let lever = if v < 0.0 { -params.lever } else { params.lever };
    Evasion {
        v: new_v,
        omega: omega + params.horizon * fy / lever,
        force,
        damping,
        nearest,
    }
}

/// The first sensed point within `radius + stop_margin` of the reference's path ahead
/// (`path`: its positions, in order), with that position. O(path · points).
pub fn on_path(
    params: &ReactiveParams,
    path: impl IntoIterator<Item = Point2>,
    points: &[Point2],
) -> Option<(Point2, Point2)> {
    let room = params.radius + params.stop_margin;
    path.into_iter().find_map(|c| {
        points
            .iter()
            .find(|q| (c - **q).norm() < room)
            .map(|q| (*q, c))
    })
}

/// The first sensed point in the way of a robot at `pose` commanded (v, Ω) for `period` s
/// and then braking at `braking` m/s² on the same curvature: a point within `radius +
/// stop_margin` of the arc's positions (checked every centimetre), with the distance
/// along the arc (m). Turning in place (v = 0) moves the centre nowhere: never blocked.
pub fn blocking(
    params: &ReactiveParams,
    pose: &Pose2,
    (v, omega): (Real, Real),
    period: Real,
    braking: Real,
    points: &[Point2],
) -> Option<(Point2, Real)> {
    if points.is_empty() {
        return None;
    }
    let room = params.radius + params.stop_margin;
    crate::follow::braking_arc(pose, v, omega, period, braking.max(1e-9)).find_map(|(p, s)| {
        let c = Point2::new(p.x, p.y);
        points
            .iter()
            .find(|q| (c - **q).norm() < room)
            .map(|q| (*q, s))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> ReactiveParams {
        ReactiveParams::default()
    }

    #[test]
    fn readings_become_points_in_the_map_frame() {
        let ranges = [
            Range {
                position: Point2::new(0.15, 0.03),
                angle: 0.0,
                range: 1.0,
                max_range: 5.0,
                beam_width: 0.0,
                t: 0.0,
            },
            Range {
                position: Point2::new(0.0, 0.1),
                angle: std::f64::consts::FRAC_PI_2,
                range: 5.0,
                max_range: 5.0,
                beam_width: 0.0,
                t: 0.0,
            },
        ];
        // At (1, 2) facing +y: the robot's x axis is the map's +y.
        let pose = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
        let points = sensed_points(&pose, &ranges);
        assert_eq!(points.len(), 1, "a reading at its maximum saw nothing");
        assert!((points[0] - Point2::new(1.0 - 0.03, 2.0 + 0.15 + 1.0)).norm() < 1e-12);
    }

    /// An echo the map explains (an arc point within the tolerance of a wall) is dropped
    /// whole; one it does not is kept as its whole arc.
    #[test]
    fn echoes_the_map_explains_are_dropped() {
        // A wall x = 2; the robot at the origin facing +x.
        let wall = |q: Point2| 2.0 - q.x;
        let sonar = |range: Real| Range {
            position: Point2::new(0.0, 0.0),
            angle: 0.0,
            range,
            max_range: 5.0,
            beam_width: 30f64.to_radians(),
            t: 0.0,
        };
        let pose = Pose2::new(0.0, 0.0, 0.0);
        // The wall's own echo: the axis point lies on it.
        assert!(unmapped_points(|_| pose, &[sonar(2.0)], Some(&wall), 0.05).is_empty());
        // A box 1 m ahead: its arc is 1 m from the sensor, nowhere near the wall.
        let arc = unmapped_points(|_| pose, &[sonar(1.0)], Some(&wall), 0.05);
        assert_eq!(arc.len(), ARC_POINTS);
        assert!(arc.iter().all(|q| (q.coords.norm() - 1.0).abs() < 1e-12));
        let ends = (arc[0].y.atan2(arc[0].x), arc[4].y.atan2(arc[4].x));
        assert!(
            (ends.0 + 15f64.to_radians()).abs() < 1e-12
                && (ends.1 - 15f64.to_radians()).abs() < 1e-12
        );
        // Without a map every echo counts; a ray is one point.
        let ray = Range {
            beam_width: 0.0,
            ..sonar(2.0)
        };
        assert_eq!(unmapped_points(|_| pose, &[ray], None, 0.05).len(), 1);
    }

    /// Of a wide arc, what another sonar's shorter echo shows free is dropped; what no
    /// reading rules out stays.
    #[test]
    fn other_readings_narrow_an_arc_down() {
        let w = 30f64.to_radians();
        let sonar = |angle: Real, range: Real| Range {
            position: Point2::new(0.0, 0.0),
            angle,
            range,
            max_range: 5.0,
            beam_width: w,
            t: 0.0,
        };
        let pose = Pose2::new(0.0, 0.0, 0.0);
        // Sonar A ahead echoes at 1 m; sonar B, 15° to the left, echoes only at 2 m: the
        // left half of A's arc is inside B's cone nearer than 2 m, so free.
        let readings = [sonar(0.0, 1.0), sonar(w / 2.0, 2.0)];
        let arc = unmapped_points(|_| pose, &readings[..1], None, 0.05);
        let taken: Vec<(Range, Pose2)> = readings.iter().map(|r| (*r, pose)).collect();
        let kept = consistent(&arc, &taken, 0.05);
        assert_eq!(arc.len(), ARC_POINTS);
        assert!(!kept.is_empty() && kept.len() < arc.len(), "{kept:?}");
        assert!(
            kept.iter().all(|q| q.y < 1e-9),
            "only the right half is left: {kept:?}"
        );
        // Alone, nothing rules the arc out (a reading does not rule out its own arc).
        assert_eq!(consistent(&arc, &taken[..1], 0.05).len(), ARC_POINTS);
    }

    /// Each form's magnitude is −dV/dr of the thesis's potential, checked against a
    /// central difference of V.
    #[test]
    fn magnitudes_are_the_potentials_gradients() {
        let (k, r1, c) = (0.02, 0.5, 1.0);
        /// V(k, r₁, c, r).
        type Potential = fn(Real, Real, Real, Real) -> Real;
        let forms: [(Repulsion, Potential); 3] = [
            (Repulsion::Inverse, |k, _, _, r| k / r),
            (Repulsion::InverseSquared, |k, r1, _, r| {
                0.5 * k * (1.0 / r - 1.0 / r1).powi(2)
            }),
            (Repulsion::Linear, |k, _, c, r| c - k * r),
        ];
        for (repulsion, v) in forms {
            let p = ReactiveParams {
                repulsion,
                gain: k,
                influence: r1,
                ..params()
            };
            for r in [0.05, 0.1, 0.3, 0.45] {
                let h = 1e-6;
                let want = -(v(k, r1, c, r + h) - v(k, r1, c, r - h)) / (2.0 * h);
                let got = p.magnitude(r);
                assert!(
                    (got - want).abs() <= 1e-6 * want.abs().max(1.0),
                    "{repulsion:?} at {r}: {got} vs {want}"
                );
            }
            assert_eq!(p.magnitude(0.51), 0.0, "{repulsion:?} beyond r1");
        }
    }

    #[test]
    fn nothing_near_leaves_the_command_as_it_is() {
        let pose = Pose2::new(0.0, 0.0, 0.3);
        let e = evade(&params(), &pose, 0.3, (0.3, 0.1), &[Point2::new(3.0, 0.0)]);
        assert_eq!((e.v, e.omega, e.damping), (0.3, 0.1, 0.0));
        assert_eq!(e.force, Vector2::zeros());
        let e = evade(&params(), &pose, 0.3, (0.3, 0.1), &[]);
        assert_eq!((e.v, e.omega, e.nearest), (0.3, 0.1, None));
    }

    /// A point ahead and to the left slows the robot and turns it right (clockwise); the
    /// same point on the right turns it left; one straight ahead only slows it.
    #[test]
    fn points_ahead_slow_the_robot_and_turn_it_away() {
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let p = params();
        let left = evade(&p, &pose, 0.3, (0.3, 0.0), &[Point2::new(0.4, 0.2)]);
        let right = evade(&p, &pose, 0.3, (0.3, 0.0), &[Point2::new(0.4, -0.2)]);
        let ahead = evade(&p, &pose, 0.3, (0.3, 0.0), &[Point2::new(0.5, 0.0)]);
        assert!(left.v < 0.3 && left.omega < 0.0, "{left:?}");
        assert!((right.v - left.v).abs() < 1e-12 && (right.omega + left.omega).abs() < 1e-12);
        assert!(ahead.v < 0.3 && ahead.omega == 0.0, "{ahead:?}");
        // The change is the horizon times the force in the robot frame, over the lever.
        let f = repulsion(&p, Point2::origin(), &[Point2::new(0.4, 0.2)]);
        let depth = (p.influence - left.nearest.unwrap()) / p.influence;
        let dv = p.horizon * (f.x - depth * p.damping_gain * 0.3);
        assert!((left.v - (0.3 + dv).clamp(0.0, 0.3)).abs() < 1e-12);
        assert!((left.omega - p.horizon * f.y / p.lever).abs() < 1e-12);
    }

    /// The layer slows the robot to a stop at most: a point right in front never makes
    /// it reverse, one behind never speeds it up.
    #[test]
    fn the_speed_only_goes_towards_zero() {
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let close = evade(&params(), &pose, 0.3, (0.3, 0.0), &[Point2::new(0.2, 0.0)]);
        assert_eq!(close.v, 0.0, "{close:?}");
        let behind = evade(
            &params(),
            &pose,
            0.2,
            (0.2, 0.0),
            &[Point2::new(-0.25, 0.0)],
        );
        assert!(behind.v <= 0.2, "{behind:?}");
        let backwards = evade(
            &params(),
            &pose,
            -0.2,
            (-0.2, 0.0),
            &[Point2::new(-0.25, 0.0)],
        );
        assert!(backwards.v > -0.2 && backwards.v <= 0.0, "{backwards:?}");
    }

    /// A point on the braking path stops the robot, one beside it does not, and a robot
    /// turning in place is never blocked.
    #[test]
    fn a_point_on_the_braking_path_blocks() {
        let p = ReactiveParams {
            stop_margin: 0.05,
            ..params()
        };
        let pose = Pose2::new(0.0, 0.0, 0.0);
        // 0.3 m/s for 0.1 s then braking at 0.5 m/s²: 0.03 + 0.09 = 0.12 m of path, so
        // a point 0.12 + 0.23 − 0.01 m ahead is in the way and one 0.36 m ahead is not.
        let (near, far) = (Point2::new(0.34, 0.0), Point2::new(0.36, 0.0));
        let (at, s) = blocking(&p, &pose, (0.3, 0.0), 0.1, 0.5, &[far, near]).unwrap();
        assert_eq!(at, near);
        assert!((0.34 - s - 0.23).abs() <= 0.011, "{s}");
        assert!(blocking(&p, &pose, (0.3, 0.0), 0.1, 0.5, &[far]).is_none());
        assert!(blocking(&p, &pose, (0.3, 0.0), 0.1, 0.5, &[Point2::new(0.2, 0.3)]).is_none());
        assert!(blocking(&p, &pose, (0.0, 1.0), 0.1, 0.5, &[near]).is_none());
    }

    #[test]
    fn every_gain_is_checked_by_name() {
        for (field, p) in [
            (
                "reactive.gain",
                ReactiveParams {
                    gain: -1.0,
                    ..params()
                },
            ),
            (
                "reactive.influence",
                ReactiveParams {
                    influence: 0.0,
                    ..params()
                },
            ),
            (
                "reactive.damping_gain",
                ReactiveParams {
                    damping_gain: Real::NAN,
                    ..params()
                },
            ),
            (
                "reactive.horizon",
                ReactiveParams {
                    horizon: 0.0,
                    ..params()
                },
            ),
            (
                "reactive.lever",
                ReactiveParams {
                    lever: -0.1,
                    ..params()
                },
            ),
            (
                "reactive.radius",
                ReactiveParams {
                    radius: Real::INFINITY,
                    ..params()
                },
            ),
            (
                "reactive.stop_margin",
                ReactiveParams {
                    stop_margin: -0.01,
                    ..params()
                },
            ),
            (
                "reactive.look_ahead",
                ReactiveParams {
                    look_ahead: -1.0,
                    ..params()
                },
            ),
            (
                "reactive.stuck_time",
                ReactiveParams {
                    stuck_time: 0.0,
                    ..params()
                },
            ),
        ] {
            assert_eq!(p.validate().unwrap_err().field(), field);
        }
        assert!(params().validate().is_ok());
    }
}
