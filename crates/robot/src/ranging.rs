//! Range sensors of a simulated robot: the AmigoBot's ring of eight sonars (ARIA's `amigo`
//! robot parameters) and, optionally, a planar lidar, ray-cast against the walls of the
//! robot's world (a [`Scene`] of segments, map frame).
//!
//! Noise is drawn from a seeded ChaCha8 stream (Box–Muller for the Gaussians), as in
//! [`sensors`](crate::sensors), so a given seed and the same calls give the same readings,
//! bit for bit.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{RngCore, SeedableRng};
use rumbo_math::check::{self, Invalid};
use rumbo_math::{Point2, Pose2, Real, Vec2};
use std::collections::BTreeMap;
use std::f64::consts::{PI, TAU};
use thiserror::Error;

/// Where a range sensor sits on the robot and where it points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mount {
    /// Position in the robot frame (axle centre, x forward, y left), m.
    pub position: Point2,
    /// Direction of the sensor's axis, counter-clockwise from the robot's x axis, rad.
    pub angle: Real,
}

/// A mount from ARIA's robot-parameter units (mm, mm, degrees).
const fn aria_mount(x_mm: Real, y_mm: Real, degrees: Real) -> Mount {
    Mount {
        position: Point2::new(x_mm / 1000.0, y_mm / 1000.0),
        angle: degrees.to_radians(),
    }
}

/// The AmigoBot's sonar ring, from ARIA's robot parameters for `amigo` (`SonarUnit`
/// x, y in mm and heading in degrees, converted to m and rad). Index = sonar number:
/// 0 and 5 look sideways, 1–4 forward, 6 and 7 backward.
pub const AMIGO_SONAR: [Mount; 8] = [
    aria_mount(76.0, 100.0, 90.0),
    aria_mount(125.0, 75.0, 41.0),
    aria_mount(150.0, 30.0, 15.0),
    aria_mount(150.0, -30.0, -15.0),
    aria_mount(125.0, -75.0, -41.0),
    aria_mount(76.0, -100.0, -90.0),
    aria_mount(-140.0, -58.0, -145.0),
    aria_mount(-140.0, 58.0, 145.0),
];

/// The geometry of a range sensor.
#[derive(Debug, Clone, PartialEq)]
pub enum SensorKind {
    /// A ring of sonars, each a cone sampled by `rays` rays; reading = nearest echo.
    Sonar {
        /// One mount per sonar; the index is the sonar number.
        mounts: Vec<Mount>,
        /// Full opening of each cone, rad, in (0, π) (default 30°).
        beam_width: Real,
        /// Rays per cone, spread evenly across it, edges included (1: only the axis).
        rays: u32,
    },
    /// A planar scanning lidar: `beams` single rays over `fov`, centred on its x axis.
    Lidar {
        /// Number of beams (≥ 1).
        beams: u32,
        /// Field of view, rad, in (0, 2π].
        fov: Real,
        /// Position in the robot frame, m (it looks along the robot's x axis).
        position: Point2,
    },
}

/// A range-sensor model.
#[derive(Debug, Clone, PartialEq)]
pub struct RangingConfig {
    /// Which sensor and its geometry.
    pub kind: SensorKind,
    /// Closest measurable range, m (≥ 0): closer echoes read `min_range`.
    pub min_range: Real,
    /// Farthest measurable range, m (> `min_range`): nothing within reads `max_range`.
    pub max_range: Real,
    /// Readings per second of each sensor, Hz, in (0, 1000].
    pub rate_hz: Real,
    /// Standard deviation of the Gaussian range noise, m (0: exact).
    pub range_stddev: Real,
    /// Probability that an echo is missed (reads `max_range`), in [0, 1).
    pub dropout_probability: Real,
    /// Seed of the noise stream.
    pub seed: u64,
}

/// The full width of a sonar's cone rumbo assumes for the AmigoBot (rad, 30°; a
/// Polaroid-class transducer's main lobe, not a figure of the robot's manual).
pub const SONAR_BEAM_WIDTH: Real = 30.0 * PI / 180.0;

impl RangingConfig {
    /// The AmigoBot's sonar ring ([`AMIGO_SONAR`]): 30° cones of 5 rays, 0.1–5 m (ARIA's
    /// sonar default range), 10 Hz, exact, no dropouts, seed 0.
    pub fn amigo_sonar() -> Self {
        Self {
            kind: SensorKind::Sonar {
                mounts: AMIGO_SONAR.to_vec(),
                beam_width: SONAR_BEAM_WIDTH,
                rays: 5,
            },
            min_range: 0.1,
            max_range: 5.0,
            rate_hz: 10.0,
            range_stddev: 0.0,
            dropout_probability: 0.0,
            seed: 0,
        }
    }

    /// A lidar of `beams` beams over `fov` rad at `position` (robot frame, m), with the
    /// other parameters of [`RangingConfig::amigo_sonar`].
    pub fn lidar(beams: u32, fov: Real, position: Point2) -> Self {
        Self {
            kind: SensorKind::Lidar {
                beams,
                fov,
                position,
            },
            ..Self::amigo_sonar()
        }
    }

    /// Checks every parameter; the error names the first bad field by its path in the
    /// config (`mounts[3].angle`, `beam_width`, `max_range`, …).
    pub fn validate(&self) -> Result<(), RangingError> {
        match &self.kind {
            SensorKind::Sonar {
                mounts,
                beam_width,
                rays,
            } => {
                if mounts.is_empty() {
                    return Err(invalid("mounts", "must not be empty".into()));
                }
                for (i, m) in mounts.iter().enumerate() {
                    finite_point(m.position, &format!("mounts[{i}].position"))?;
                    check::finite(&format!("mounts[{i}].angle"), m.angle)?;
                }
                if !(*beam_width > 0.0 && *beam_width < PI) {
                    let reason = format!("{beam_width} must be in (0, pi) rad");
                    return Err(invalid("beam_width", reason));
                }
                check::at_least("rays", Real::from(*rays), 1.0, "")?;
            }
            SensorKind::Lidar {
                beams,
                fov,
                position,
            } => {
                check::at_least("beams", Real::from(*beams), 1.0, "")?;
                check::positive_at_most("fov", *fov, TAU, "rad")?;
                finite_point(*position, "position")?;
            }
        }
        let lo = check::non_negative("min_range", self.min_range)?;
        if !(self.max_range.is_finite() && self.max_range > lo) {
            let reason = format!("{} must be finite and > min_range", self.max_range);
            return Err(invalid("max_range", reason));
        }
        check::positive_at_most("rate_hz", self.rate_hz, 1000.0, "Hz")?;
        check::non_negative("range_stddev", self.range_stddev)?;
        let p = self.dropout_probability;
        check::half_open("dropout_probability", p, 0.0, 1.0, "")?;
        Ok(())
    }
}

/// A ranging parameter or scene vertex out of its domain.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum RangingError {
    /// A value is not finite or outside its range.
    #[error("{field}: {reason}")]
    Invalid {
        /// The field's path in the config (`mounts[3].angle`) or input (`vertices[2]`).
        field: String,
        /// What is wrong, with the value.
        reason: String,
    },
}

impl RangingError {
    /// The path of the offending field.
    pub fn field(&self) -> &str {
        match self {
            RangingError::Invalid { field, .. } => field,
        }
    }
}

/// A numeric check's error as this module's.
impl From<Invalid<'_>> for RangingError {
    fn from(e: Invalid<'_>) -> Self {
        invalid(e.field, e.message())
    }
}

fn invalid(field: &str, reason: String) -> RangingError {
    RangingError::Invalid {
        field: field.to_owned(),
        reason,
    }
}

fn finite_point(p: Point2, field: &str) -> Result<(), RangingError> {
    if p.x.is_finite() && p.y.is_finite() {
        Ok(())
    } else {
        Err(invalid(field, format!("({}, {}) is not finite", p.x, p.y)))
    }
}

/// A wall segment from `a` to `b`, map frame, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// One end.
    pub a: Point2,
    /// The other end.
    pub b: Point2,
}

/// Slack on the segment parameter s ∈ [0, 1], so that a ray through a vertex hits
/// although rounding puts it 1 ulp beside the vertex.
const S_SLACK: Real = 1e-12;
/// |sin| of the ray–segment angle below which they are taken as parallel.
const PARALLEL: Real = 1e-12;
/// Distance from the ray's line below which a parallel segment is colinear, m.
const COLINEAR: Real = 1e-9;

fn cross(u: Vec2, v: Vec2) -> Real {
    u.x * v.y - u.y * v.x
}

impl Segment {
    /// Distance along the ray `p + t d` (`d` a unit vector, t ∈ [0, max_range]) to this
    /// segment: solves p + t d = a + s (b − a) by Cramer's rule, t = (w × e)/(d × e),
    /// s = (w × d)/(d × e) with w = a − p, e = b − a. A parallel segment is hit only if
    /// colinear, at the nearest point of the overlap (0 if the origin is on it).
    fn hit(&self, p: Point2, d: Vec2, max_range: Real) -> Option<Real> {
        let e = self.b - self.a;
        let w = self.a - p;
        let denom = cross(d, e);
        let t = if denom.abs() <= PARALLEL * e.norm() {
            if cross(w, d).abs() > COLINEAR {
                return None;
            }
            let (ta, tb) = (w.dot(&d), (self.b - p).dot(&d));
            if ta.max(tb) < 0.0 {
                return None;
            }
            ta.min(tb).max(0.0)
        } else {
            let t = cross(w, e) / denom;
            let s = cross(w, d) / denom;
            if !(t >= 0.0 && (-S_SLACK..=1.0 + S_SLACK).contains(&s)) {
                return None;
            }
            t
        };
        (t <= max_range).then_some(t)
    }
}

/// The walls of the robot's world, map frame: the map's bounds plus obstacles kept by id
/// so that one can be moved (added again under its id) or removed.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    bounds: Vec<Segment>,
    obstacles: BTreeMap<String, Vec<Segment>>,
}

/// The edges of a closed ring (two vertices: one segment), zero-length edges dropped.
fn ring(vertices: &[Point2]) -> Result<Vec<Segment>, RangingError> {
    for (i, v) in vertices.iter().enumerate() {
        finite_point(*v, &format!("vertices[{i}]"))?;
    }
    let n = vertices.len();
    let edges = if n < 3 { n.saturating_sub(1) } else { n };
    Ok((0..edges)
        .map(|i| Segment {
            a: vertices[i],
            b: vertices[(i + 1) % n],
        })
        .filter(|s| s.a != s.b)
        .collect())
}

impl Scene {
    /// An empty scene.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds the polygon `vertices` (map frame, m; a closed ring, the last vertex joined to
    /// the first; two vertices make a single wall) under `id`, replacing any polygon of
    /// that id. Fails, leaving the scene unchanged, if a vertex is not finite.
    pub fn add_polygon(&mut self, id: &str, vertices: &[Point2]) -> Result<(), RangingError> {
        let edges = ring(vertices)?;
        self.obstacles.insert(id.to_owned(), edges);
        Ok(())
    }

    /// Adds the closed ring `vertices` (map frame, m) as bounds walls, which
    /// [`Scene::remove`] never removes. Fails, leaving the scene unchanged, if a vertex is
    /// not finite.
    pub fn add_bounds(&mut self, vertices: &[Point2]) -> Result<(), RangingError> {
        let edges = ring(vertices)?;
        self.bounds.extend(edges);
        Ok(())
    }

    /// Removes the polygon `id`; whether there was one.
    pub fn remove(&mut self, id: &str) -> bool {
        self.obstacles.remove(id).is_some()
    }

    /// Every wall segment: the bounds, then the obstacles in order of id.
    pub fn segments(&self) -> impl Iterator<Item = &Segment> + '_ {
        self.bounds.iter().chain(self.obstacles.values().flatten())
    }

    /// Distance, m, from `origin` (map frame) along the ray heading `direction` (rad, map
    /// frame) to the nearest wall within `max_range` (+∞ allowed); `None` if nothing is
    /// hit or an input is not finite (or `max_range` < 0).
    ///
    /// Brute force, O(n) in the segments, with a bounding-box cull; no allocation. A ray
    /// through or grazing a vertex hits; a colinear segment is hit at the nearest point of
    /// the overlap; an origin on a wall reads 0.
    pub fn cast(&self, origin: Point2, direction: Real, max_range: Real) -> Option<Real> {
        let finite = origin.x.is_finite() && origin.y.is_finite() && direction.is_finite();
        if !finite || max_range.is_nan() || max_range < 0.0 {
            return None;
        }
        let d = Vec2::new(direction.cos(), direction.sin());
        // The ray's bounding box, with a margin for rounding (+∞ reach: +∞ box).
        let end = origin + d * max_range.min(Real::MAX);
        let margin = Vec2::repeat(1e-9 * (1.0 + max_range));
        let (lo, hi) = (origin.inf(&end) - margin, origin.sup(&end) + margin);
        let mut nearest: Option<Real> = None;
        for s in self.segments() {
            let (s_lo, s_hi) = (s.a.inf(&s.b), s.a.sup(&s.b));
            if s_hi.x < lo.x || s_hi.y < lo.y || s_lo.x > hi.x || s_lo.y > hi.y {
                continue;
            }
            if let Some(t) = s.hit(origin, d, nearest.unwrap_or(max_range)) {
                nearest = Some(t);
            }
        }
        nearest
    }
}

/// One range reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// Sonar number, or lidar beam index.
    pub sensor: u32,
    /// Sensor position in the robot frame, m.
    pub position: Point2,
    /// Direction of the sensor axis (beam) in the robot frame, rad.
    pub angle: Real,
    /// Measured range, m, in [min_range, max_range]; `max_range` means no echo.
    pub range: Real,
    /// The sensor's maximum range, m.
    pub max_range: Real,
    /// When it was taken (robot clock), s.
    pub t: Real,
    /// The full width of the sensor's cone (rad; 0 for a lidar beam).
    pub beam_width: Real,
}

/// A seeded range sensor that scans a [`Scene`] at `k / rate_hz`, k = 1, 2, … s.
#[derive(Debug, Clone)]
pub struct Ranger {
    cfg: RangingConfig,
    /// Every sensor's mount (lidar: one per beam).
    channels: Vec<Mount>,
    /// Ray directions relative to a sensor's axis, rad.
    offsets: Vec<Real>,
    rng: ChaCha8Rng,
    /// Index k of the next scan due, at k / rate_hz.
    next_k: u64,
}

/// A uniform number in (0, 1].
fn uniform(rng: &mut ChaCha8Rng) -> Real {
    ((rng.next_u64() >> 11) + 1) as Real / (1u64 << 53) as Real
}

/// A standard normal number (Box–Muller, one of the pair).
fn normal(rng: &mut ChaCha8Rng) -> Real {
    let u1 = uniform(rng);
    let u2 = uniform(rng);
    (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
}

impl Ranger {
    /// A sensor of `config`, its noise seeded by `config.seed`, its clock at 0.
    pub fn new(config: RangingConfig) -> Result<Self, RangingError> {
        config.validate()?;
        let (channels, offsets) = match &config.kind {
            SensorKind::Sonar {
                mounts,
                beam_width,
                rays,
            } => {
                let offsets = if *rays == 1 {
                    vec![0.0]
                } else {
                    let step = beam_width / Real::from(rays - 1);
                    (0..*rays)
                        .map(|i| -beam_width / 2.0 + Real::from(i) * step)
                        .collect()
                };
                (mounts.clone(), offsets)
            }
            SensorKind::Lidar {
                beams,
                fov,
                position,
            } => {
                // Ends included, except for a full circle, whose +π beam would repeat −π.
                let step = if *beams == 1 {
                    0.0
                } else if *fov >= TAU - 1e-9 {
                    fov / Real::from(*beams)
                } else {
                    fov / Real::from(beams - 1)
                };
                let first = if *beams == 1 { 0.0 } else { -fov / 2.0 };
                let channels = (0..*beams)
                    .map(|i| Mount {
                        position: *position,
                        angle: first + Real::from(i) * step,
                    })
                    .collect();
                (channels, vec![0.0])
            }
        };
        Ok(Self {
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            cfg: config,
            channels,
            offsets,
            next_k: 1,
        })
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &RangingConfig {
        &self.cfg
    }

    fn time_of(&self, k: u64) -> Real {
        k as Real / self.cfg.rate_hz
    }

    /// Time of the next scan due, s.
    pub fn next_time(&self) -> Real {
        self.time_of(self.next_k)
    }

    /// The smallest k ≥ 1 with k / rate_hz > t (exact in the computed times).
    fn first_after(&self, t: Real) -> u64 {
        if t.is_nan() || t < 0.0 {
            return 1;
        }
        let mut k = ((t * self.cfg.rate_hz).floor() as u64).saturating_add(1);
        while k > 1 && self.time_of(k - 1) > t {
            k -= 1;
        }
        while k < u64::MAX && self.time_of(k) <= t {
            k += 1;
        }
        k
    }

    /// Whether a scan is due at time `t` (robot clock, s): the next k / rate_hz ≤ t.
    pub fn due(&self, t: Real) -> bool {
        self.next_time() <= t
    }

    /// Takes one scan now, at time `t` (s), with the robot's axle centre at `pose` (map
    /// frame); one reading per sensor (lidar: per beam), in sensor order. Scans at k /
    /// rate_hz ≤ `t` not yet taken are skipped: the next one due is the first after `t`.
    pub fn scan(&mut self, scene: &Scene, pose: Pose2, t: Real) -> Vec<Reading> {
        let mut out = Vec::with_capacity(self.channels.len());
        self.measure(scene, pose, t, &mut out);
        self.next_k = self.next_k.max(self.first_after(t));
        out
    }

    /// Takes every scan not yet taken whose time k / rate_hz falls in (`from`, `to`] (s),
    /// the robot at `pose_at(t)` for each, in time order; so steps of any length yield
    /// the same readings as one long step. Empty if `to` ≤ `from` or either is not finite.
    pub fn scan_due(
        &mut self,
        scene: &Scene,
        mut pose_at: impl FnMut(Real) -> Pose2,
        from: Real,
        to: Real,
    ) -> Vec<Reading> {
        let mut out = Vec::new();
        if !(from.is_finite() && to.is_finite()) || to <= from {
            return out;
        }
        let mut k = self.first_after(from).max(self.next_k);
        while k < u64::MAX && self.time_of(k) <= to {
            let t = self.time_of(k);
            self.measure(scene, pose_at(t), t, &mut out);
            k += 1;
        }
        self.next_k = k;
        out
    }

    /// Restarts the noise stream from the seed and the clock at 0.
    pub fn reset(&mut self) {
        self.rng = ChaCha8Rng::seed_from_u64(self.cfg.seed);
        self.next_k = 1;
    }

    /// One reading per channel. Sensor origin = pose ⊕ mount; range = the nearest hit over
    /// the cone's rays, clamped to [min, max]; an echo gets N(0, σ²) and is clamped again;
    /// no echo or a dropout reads max_range. The stream advances by the same amount for
    /// every reading, echo or not.
    fn measure(&mut self, scene: &Scene, pose: Pose2, t: Real, out: &mut Vec<Reading>) {
        let (c, s) = (pose.theta.cos(), pose.theta.sin());
        let (min, max) = (self.cfg.min_range, self.cfg.max_range);
        let beam_width = match &self.cfg.kind {
            SensorKind::Sonar { beam_width, .. } => *beam_width,
            SensorKind::Lidar { .. } => 0.0,
        };
        for (i, m) in self.channels.iter().enumerate() {
            let origin = Point2::new(
                pose.x + c * m.position.x - s * m.position.y,
                pose.y + s * m.position.x + c * m.position.y,
            );
            let axis = pose.theta + m.angle;
            let echo = self
                .offsets
                .iter()
                .filter_map(|off| scene.cast(origin, axis + off, max))
                .reduce(Real::min);
            let drop = uniform(&mut self.rng);
            let noise = normal(&mut self.rng);
            let range = match echo {
                Some(_) if drop <= self.cfg.dropout_probability => max,
                Some(r) => (r.clamp(min, max) + self.cfg.range_stddev * noise).clamp(min, max),
                None => max,
            };
            out.push(Reading {
                sensor: i as u32,
                position: m.position,
                angle: m.angle,
                range,
                max_range: max,
                t,
                beam_width,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const EPS: Real = 1e-12;

    fn p(x: Real, y: Real) -> Point2 {
        Point2::new(x, y)
    }

    /// A scene of one polygon or wall (two vertices) `id`.
    fn scene(id: &str, vertices: &[Point2]) -> Scene {
        let mut s = Scene::new();
        s.add_polygon(id, vertices).unwrap();
        s
    }

    /// The corners of the rectangle [x0, x1] × [y0, y1], counter-clockwise.
    fn rect(x0: Real, y0: Real, x1: Real, y1: Real) -> [Point2; 4] {
        [p(x0, y0), p(x1, y0), p(x1, y1), p(x0, y1)]
    }

    /// A scene bounded by `corners`.
    fn bounded(corners: &[Point2]) -> Scene {
        let mut s = Scene::new();
        s.add_bounds(corners).unwrap();
        s
    }

    /// A long wall x = `x`.
    fn wall(x: Real) -> Scene {
        scene("wall", &[p(x, -100.0), p(x, 100.0)])
    }

    fn sonar() -> Ranger {
        Ranger::new(RangingConfig::amigo_sonar()).unwrap()
    }

    /// The analytic reading of a default sonar at (px, ·) with axis `axis` (map, rad)
    /// against the wall x = `wx`: min over its 5 rays a of (wx − px)/cos a, if ≤ 5 m.
    fn sonar_ref(px: Real, axis: Real, wx: Real) -> Real {
        let w = 30.0_f64.to_radians();
        (0..5)
            .map(|i| (wx - px) / (axis - w / 2.0 + Real::from(i) * w / 4.0).cos())
            .filter(|d| (0.0..=5.0).contains(d))
            .fold(5.0, Real::min)
    }

    #[test]
    fn front_sonars_read_the_analytic_nearest_distance_to_a_wall() {
        let r = sonar().scan(&wall(2.0), Pose2::new(0.0, 0.0, 0.0), 0.1);
        assert_eq!(r.len(), 8);
        for (i, m) in AMIGO_SONAR.iter().enumerate() {
            assert_eq!(
                (r[i].sensor, r[i].position, r[i].angle),
                (i as u32, m.position, m.angle)
            );
        }
        assert_relative_eq!(AMIGO_SONAR[6].angle, -145.0 * PI / 180.0, epsilon = 1e-15);
        let deg = Real::to_radians;
        let front = sonar_ref(0.150, deg(15.0), 2.0);
        assert_relative_eq!(front, 1.85, epsilon = EPS); // its 0° ray is the nearest
        assert_relative_eq!(r[2].range, front, epsilon = EPS);
        assert_relative_eq!(r[3].range, sonar_ref(0.150, deg(-15.0), 2.0), epsilon = EPS);
        // Sonar 1: the 41° cone's nearest ray is at 26°.
        assert_relative_eq!(r[1].range, 1.875 / deg(26.0).cos(), epsilon = EPS);
        for i in [0, 5, 6, 7] {
            assert_eq!((r[i].range, r[i].max_range), (5.0, 5.0), "sonar {i}");
        }
    }

    #[test]
    fn rotating_by_pi_maps_the_front_sonars_onto_the_rear_ones() {
        let ahead = sonar().scan(&wall(2.0), Pose2::new(0.0, 0.0, 0.0), 0.1);
        let turned = sonar().scan(&wall(-2.0), Pose2::new(0.0, 0.0, PI), 0.1);
        for (a, b) in ahead.iter().zip(&turned) {
            assert_relative_eq!(a.range, b.range, epsilon = EPS);
        }
        // Turned round with the wall x = 2 behind: sonar 6 sits at (0.14, 0.058) in the
        // map looking at 180° − 145° = 35°, sonar 7 at (0.14, −0.058) looking at −35°.
        let behind = sonar().scan(&wall(2.0), Pose2::new(0.0, 0.0, PI), 0.1);
        let rear = sonar_ref(0.14, 35.0_f64.to_radians(), 2.0);
        assert_relative_eq!(rear, 1.86 / 20.0_f64.to_radians().cos(), epsilon = EPS);
        assert_relative_eq!(behind[6].range, rear, epsilon = EPS);
        assert_relative_eq!(behind[7].range, rear, epsilon = EPS);
        assert!(behind[..6].iter().all(|r| r.range == 5.0), "{behind:?}");
    }

    #[test]
    fn cast_against_a_unit_square() {
        let s = scene("box", &rect(0.0, 0.0, 1.0, 1.0));
        assert_eq!(s.segments().count(), 4);
        let cast = |x, y, a| s.cast(p(x, y), a, 10.0);
        let hit = |x, y, a| cast(x, y, a).unwrap_or(Real::NAN);
        assert_relative_eq!(hit(-1.0, 0.5, 0.0), 1.0, epsilon = EPS); // from outside
        assert_relative_eq!(hit(0.25, 0.5, 0.0), 0.75, epsilon = EPS); // from inside
        assert_relative_eq!(hit(0.5, 0.5, PI / 2.0), 0.5, epsilon = EPS);
        // Through the vertex (0, 0) into the square; grazing the vertices (0, 1), (1, 1).
        let diag = 2.0_f64.sqrt();
        assert_relative_eq!(hit(-1.0, -1.0, PI / 4.0), diag, epsilon = EPS);
        assert_relative_eq!(hit(-1.0, 0.0, PI / 4.0), diag, epsilon = EPS);
        assert_relative_eq!(hit(2.0, 0.0, 3.0 * PI / 4.0), diag, epsilon = EPS);
        // Along an edge (colinear): hit where the overlap starts.
        assert_relative_eq!(hit(-1.0, 0.0, 0.0), 1.0, epsilon = EPS);
        assert_relative_eq!(hit(3.0, 1.0, PI), 2.0, epsilon = EPS);
        let lone = scene("wall", &[p(0.0, 0.0), p(1.0, 0.0)]); // no neighbouring edges
        assert_eq!(lone.cast(p(-1.0, 0.0), 0.0, 10.0), Some(1.0));
        assert_eq!(lone.cast(p(2.0, 0.0), PI, 10.0), Some(1.0));
        assert_eq!(lone.cast(p(0.5, 0.0), 0.0, 10.0), Some(0.0)); // origin on the wall
        assert_eq!(lone.cast(p(2.0, 0.0), 0.0, 10.0), None);
        // Parallel beside an edge, pointing away, out of range, bad input, empty scene.
        assert_eq!(cast(-1.0, 1.5, 0.0), None);
        assert_eq!(cast(2.0, 0.5, 0.0), None);
        assert_eq!(cast(-1.0, 0.5, PI), None);
        assert_eq!(s.cast(p(-1.0, 0.5), 0.0, 0.99), None);
        assert_eq!(cast(Real::NAN, 0.5, 0.0), None);
        assert_relative_eq!(s.cast(p(-1.0, 0.5), 0.0, Real::INFINITY).unwrap(), 1.0);
        assert_eq!(Scene::new().cast(p(0.0, 0.0), 0.0, 10.0), None);
    }

    #[test]
    fn lidar_in_a_square_room_reads_the_analytic_distance_to_its_walls() {
        let room = bounded(&rect(-2.0, -2.0, 2.0, 2.0));
        let lidar = |at| RangingConfig {
            max_range: 10.0,
            ..RangingConfig::lidar(360, TAU, at)
        };
        let r = Ranger::new(lidar(p(0.0, 0.0)))
            .unwrap()
            .scan(&room, Pose2::default(), 0.1);
        assert_eq!(r.len(), 360);
        assert_relative_eq!(r[0].angle, -PI);
        assert_relative_eq!(r[359].angle, PI - TAU / 360.0, epsilon = EPS);
        for b in &r {
            let want = 2.0 / b.angle.cos().abs().max(b.angle.sin().abs());
            assert_relative_eq!(b.range, want, epsilon = EPS);
        }
        // Off centre, turned, the lidar ahead of the axle: the nearest wall along the beam.
        let pose = Pose2::new(0.5, -0.25, 1.0);
        let r = Ranger::new(lidar(p(0.1, 0.05)))
            .unwrap()
            .scan(&room, pose, 0.1);
        let (c, s) = (1.0_f64.cos(), 1.0_f64.sin());
        let (x, y) = (0.5 + c * 0.1 - s * 0.05, -0.25 + s * 0.1 + c * 0.05);
        for b in &r {
            let (dx, dy) = ((1.0 + b.angle).cos(), (1.0 + b.angle).sin());
            let want = ((2.0 * dx.signum() - x) / dx).min((2.0 * dy.signum() - y) / dy);
            assert_relative_eq!(b.range, want, epsilon = EPS);
        }
        // A partial field of view includes both ends: 90° in 3 beams.
        let mut fan = Ranger::new(RangingConfig::lidar(3, PI / 2.0, p(0.0, 0.0))).unwrap();
        let angles: Vec<_> = fan
            .scan(&room, Pose2::default(), 0.1)
            .iter()
            .map(|b| b.angle)
            .collect();
        assert_eq!(angles, [-PI / 4.0, 0.0, PI / 4.0]);
    }

    fn one_beam(range_stddev: Real, dropout_probability: Real, seed: u64) -> Ranger {
        Ranger::new(RangingConfig {
            range_stddev,
            dropout_probability,
            seed,
            ..RangingConfig::lidar(1, 0.1, p(0.0, 0.0))
        })
        .unwrap()
    }

    /// `n` readings of `r` facing the wall x = `x`.
    fn ranges(r: &mut Ranger, x: Real, n: u32) -> Vec<Real> {
        let s = wall(x);
        (0..n)
            .map(|k| r.scan(&s, Pose2::default(), Real::from(k))[0].range)
            .collect()
    }

    #[test]
    fn readings_are_clamped_noisy_and_dropped_as_configured() {
        let mut exact = one_beam(0.0, 0.0, 0);
        assert_eq!(ranges(&mut exact, 0.05, 1), [0.1]);
        assert_eq!(ranges(&mut exact, 6.0, 1), [5.0]);
        assert_relative_eq!(ranges(&mut exact, 4.9, 1)[0], 4.9, epsilon = EPS);
        let mut wide = one_beam(0.5, 0.0, 3);
        for x in [0.15, 4.9] {
            let rs = ranges(&mut wide, x, 200);
            assert!(rs.iter().all(|r| (0.1..=5.0).contains(r)), "{rs:?}");
        }
        let dropped = ranges(&mut one_beam(0.0, 0.5, 7), 1.0, 1000);
        let dropped = dropped.iter().filter(|r| **r == 5.0).count();
        assert!((400..=600).contains(&dropped), "{dropped} of 1000 dropped");
        let xs = ranges(&mut one_beam(0.01, 0.0, 11), 1.0, 2000);
        let n = xs.len() as Real;
        let mean = xs.iter().sum::<Real>() / n;
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<Real>() / (n - 1.0)).sqrt();
        assert_relative_eq!(mean, 1.0, epsilon = 1e-3); // 4.5 standard errors
        assert_relative_eq!(sd, 0.01, max_relative = 0.1);
    }

    fn bits(rs: &[Reading]) -> Vec<(u32, u64, u64)> {
        rs.iter()
            .map(|r| (r.sensor, r.range.to_bits(), r.t.to_bits()))
            .collect()
    }

    fn noisy_sonar(seed: u64) -> Ranger {
        let cfg = RangingConfig {
            range_stddev: 0.01,
            dropout_probability: 0.1,
            seed,
            ..RangingConfig::amigo_sonar()
        };
        Ranger::new(cfg).unwrap()
    }

    fn box_room() -> Scene {
        bounded(&rect(-1.0, -1.0, 2.0, 1.0))
    }

    fn pose_at(t: Real) -> Pose2 {
        Pose2::new(-0.5 * t, 0.2 * t, 0.3 * t)
    }

    #[test]
    fn the_seed_decides_the_readings_bit_for_bit() {
        let room = box_room();
        let run = |r: &mut Ranger| bits(&r.scan_due(&room, pose_at, 0.0, 2.0));
        let mut a = noisy_sonar(1);
        let first = run(&mut a);
        assert_eq!(first.len(), 20 * 8);
        assert_eq!(first, run(&mut noisy_sonar(1)));
        assert_ne!(first, run(&mut noisy_sonar(2)));
        assert!(run(&mut a).is_empty()); // those scans are taken
        a.reset();
        assert_eq!(a.next_time(), 0.1);
        assert_eq!(first, run(&mut a));
    }

    #[test]
    fn scans_fall_at_k_over_rate_whatever_the_step() {
        let room = box_room();
        let mut whole = noisy_sonar(5);
        assert!(!whole.due(0.05) && whole.due(0.1));
        let one = whole.scan_due(&room, pose_at, 0.0, 1.0);
        let times: Vec<Real> = one.iter().step_by(8).map(|r| r.t).collect();
        let want: Vec<Real> = (1..=10).map(|k| Real::from(k) / 10.0).collect();
        assert_eq!(times, want); // exactly k / rate
        assert!(!whole.due(1.0) && whole.due(1.1));
        // Two half steps, or uneven ones shorter than the period: the same readings.
        for steps in [&[0.0, 0.5, 1.0][..], &[0.0, 0.03, 0.37, 0.41, 1.0]] {
            let mut r = noisy_sonar(5);
            let split: Vec<_> = steps
                .windows(2)
                .flat_map(|w| r.scan_due(&room, pose_at, w[0], w[1]))
                .collect();
            assert_eq!(bits(&one), bits(&split));
        }
        // Each scan is taken at pose_at(t).
        let r = sonar().scan_due(&room, pose_at, 0.0, 0.3);
        assert_eq!(
            bits(&r[16..]),
            bits(&sonar().scan(&room, pose_at(0.3), 0.3))
        );
        // A direct scan skips what was due before it.
        let mut direct = sonar();
        direct.scan(&room, Pose2::default(), 0.35);
        assert_eq!(direct.next_time(), 0.4);
        assert!(direct.scan_due(&room, pose_at, 0.0, 0.35).is_empty());
        assert!(direct.scan_due(&room, pose_at, 0.4, 0.3).is_empty());
    }

    #[test]
    fn every_validation_error_names_its_field() {
        let base = RangingConfig::amigo_sonar;
        let w = 30.0_f64.to_radians();
        let sonar = |mounts: &[Mount], beam_width, rays| RangingConfig {
            kind: SensorKind::Sonar {
                mounts: mounts.to_vec(),
                beam_width,
                rays,
            },
            ..base()
        };
        let edit = |f: fn(&mut RangingConfig)| {
            let mut c = base();
            f(&mut c);
            c
        };
        let lidar = |beams, fov, x| RangingConfig::lidar(beams, fov, p(x, 0.0));
        let (mut bad_angle, mut bad_position) = (AMIGO_SONAR, AMIGO_SONAR);
        bad_angle[3].angle = Real::NAN;
        bad_position[1].position.y = Real::INFINITY;
        let cases = [
            (sonar(&bad_angle, w, 5), "mounts[3].angle"),
            (sonar(&bad_position, w, 5), "mounts[1].position"),
            (sonar(&[], w, 5), "mounts"),
            (sonar(&AMIGO_SONAR, 0.0, 5), "beam_width"),
            (sonar(&AMIGO_SONAR, PI, 5), "beam_width"),
            (sonar(&AMIGO_SONAR, w, 0), "rays"),
            (lidar(0, PI, 0.0), "beams"),
            (lidar(10, 0.0, 0.0), "fov"),
            (lidar(10, TAU + 1e-6, 0.0), "fov"),
            (lidar(10, PI, Real::NAN), "position"),
            (edit(|c| c.min_range = -0.1), "min_range"),
            (edit(|c| c.min_range = Real::NAN), "min_range"),
            (edit(|c| c.max_range = 0.1), "max_range"),
            (edit(|c| c.max_range = Real::INFINITY), "max_range"),
            (edit(|c| c.rate_hz = 0.0), "rate_hz"),
            (edit(|c| c.rate_hz = 1000.5), "rate_hz"),
            (edit(|c| c.range_stddev = -1e-3), "range_stddev"),
            (edit(|c| c.range_stddev = Real::NAN), "range_stddev"),
            (edit(|c| c.dropout_probability = 1.0), "dropout_probability"),
            (
                edit(|c| c.dropout_probability = -0.1),
                "dropout_probability",
            ),
        ];
        for (cfg, field) in cases {
            let err = Ranger::new(cfg).unwrap_err();
            assert_eq!(err.field(), field, "{err}");
            assert!(err.to_string().starts_with(&format!("{field}: ")), "{err}");
        }
        assert!(base().validate().is_ok() && lidar(360, TAU, 0.0).validate().is_ok());
        let mut s = Scene::new();
        let nan = s
            .add_polygon("x", &[p(0.0, 0.0), p(1.0, Real::NAN)])
            .unwrap_err();
        assert_eq!(nan.field(), "vertices[1]");
        let inf = s.add_bounds(&[p(Real::INFINITY, 0.0)]).unwrap_err();
        assert_eq!(inf.field(), "vertices[0]");
        assert_eq!(s.segments().count(), 0);
    }

    #[test]
    fn moving_or_removing_an_obstacle_changes_the_reading() {
        let mut room = bounded(&rect(-4.0, -4.0, 4.0, 4.0));
        room.add_polygon("crate", &rect(1.0, -0.5, 1.5, 0.5))
            .unwrap();
        let mut r = sonar();
        let mut front = |s: &Scene| r.scan(s, Pose2::default(), 0.1)[2].range;
        assert_relative_eq!(front(&room), 0.85, epsilon = EPS);
        room.add_polygon("crate", &rect(0.5, -0.5, 1.0, 0.5))
            .unwrap(); // moved nearer
        assert_eq!(room.segments().count(), 8);
        assert_relative_eq!(front(&room), 0.35, epsilon = EPS);
        assert!(room.remove("crate") && !room.remove("crate") && !room.remove("bounds"));
        assert_eq!(room.segments().count(), 4);
        assert_relative_eq!(front(&room), 3.85, epsilon = EPS);
    }
}
