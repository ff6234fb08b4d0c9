//! Minkowski sums of convex polygons (thesis eq. 2.33, Algorithm 3), the robot footprint, and
//! the bounds eroded by the footprint.
//!
//! An obstacle 𝒫 is grown to 𝒫 ⊕ (−ℛ) by [`minkowski_sum`] (Algorithm 3's merge of edge angles,
//! O(n + m), with its loop condition corrected, then an exact hull, [`convex_hull_exact`]); a
//! circular footprint becomes its circumscribed n-gon ([`Footprint::circle_sides`]); the bounds
//! shrink to B ⊖ ℛ (Sutherland–Hodgman, O(k²)). The reasoning and the error bound:
//! docs/geometry.md, "Minkowski sums, footprints and shrunk bounds".

use crate::polygon::Polygon;
use crate::predicates::orient_sign;
use rumbo_math::{Point2, Real, Vec2};

/// The shape of the robot in its own frame (origin = the reference point C of the thesis,
/// x forward). For a robot that turns, the caller passes a shape that bounds the robot at
/// every heading (the thesis uses a square for this).
#[derive(Debug, Clone, PartialEq)]
pub enum FootprintShape {
    /// A convex polygon in the robot frame.
    Polygon(Polygon),
    /// A disc of this radius (m) centred on the reference point; 0 is a point robot.
    Radius(Real),
}

/// The robot footprint ℛ plus a safety margin, as used to grow obstacles.
#[derive(Debug, Clone, PartialEq)]
pub struct Footprint {
    /// The robot's shape in the robot frame.
    pub shape: FootprintShape,
    /// Extra clearance (m), a disc added to the shape. Must be finite and ≥ 0.
    pub margin: Real,
    /// Largest allowed over-approximation (m) of a circle by its circumscribed polygon;
    /// the effective bound is also at most 1 % of the radius. Default 1 mm.
    pub max_circle_error: Real,
}

impl Footprint {
    /// How far the footprint reaches from the reference point (m): its farthest vertex or
    /// its radius, plus the margin. O(vertices).
    pub fn reach(&self) -> Real {
        let shape = match &self.shape {
            FootprintShape::Polygon(p) => p
                .vertices()
                .iter()
                .map(|v| v.coords.norm())
                .fold(0.0, Real::max),
            FootprintShape::Radius(r) => *r,
        };
        shape + self.margin
    }
}

/// Why a footprint cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FootprintError {
    /// The circle's radius (m) is negative or not finite.
    #[error("footprint radius {0} must be finite and non-negative")]
    Radius(Real),
    /// The safety margin (m) is negative or not finite.
    #[error("footprint margin {0} must be finite and non-negative")]
    Margin(Real),
    /// The allowed error (m) of a circle's polygonal approximation is not positive or not finite.
    #[error("maximum circle error {0} must be finite and positive")]
    CircleError(Real),
    #[error("footprint polygon is not convex at vertex {vertex}")]
    /// The footprint polygon turns clockwise at a vertex.
    NotConvex {
        /// The index of that vertex.
        vertex: usize,
    },
}

impl Footprint {
    /// The default bound on the circle over-approximation: 1 mm.
    pub const DEFAULT_MAX_CIRCLE_ERROR: Real = 1e-3;

    /// A point robot: obstacles are left unchanged.
    pub fn point() -> Self {
        Self::disc(0.0)
    }

    /// A disc of radius `r` (m).
    pub fn disc(r: Real) -> Self {
        Footprint {
            shape: FootprintShape::Radius(r),
            margin: 0.0,
            max_circle_error: Self::DEFAULT_MAX_CIRCLE_ERROR,
        }
    }

    /// A convex polygon in the robot frame.
    pub fn polygon(p: Polygon) -> Self {
        Footprint {
            shape: FootprintShape::Polygon(p),
            margin: 0.0,
            max_circle_error: Self::DEFAULT_MAX_CIRCLE_ERROR,
        }
    }

    /// The same footprint with a safety margin (m).
    pub fn with_margin(mut self, margin: Real) -> Self {
        self.margin = margin;
        self
    }

    /// Number of sides of the regular polygon circumscribing a circle of radius `rho`
    /// with over-approximation `ρ(1/cos(π/n) − 1) ≤ min(max_error, 0.01 ρ)`: the smallest
    /// multiple of 4 that is ≥ 8 and ≥ π / arccos(ρ / (ρ + ε)).
    ///
    /// A radius so small that `0.01 ρ` underflows (subnormal) is governed by the scale-free
    /// 1 % bound alone (the answer for ρ = 1, ε = 0.01); the count is capped at
    /// [`Footprint::MAX_CIRCLE_SIDES`] (reached beyond ρ ≈ 8·10⁵ m at 1 mm, where the bound
    /// is then not met; services refuse such footprints at their edge).
    pub fn circle_sides(rho: Real, max_error: Real) -> usize {
        let eps = max_error.min(0.01 * rho);
        let bound = std::f64::consts::PI / (rho / (rho + eps)).acos();
        if !(bound.is_finite() && bound >= 0.0) {
            return if rho < 1.0 {
                Self::circle_sides(1.0, 0.01)
            } else {
                Self::MAX_CIRCLE_SIDES
            };
        }
        let n = (bound.min(Self::MAX_CIRCLE_SIDES as Real).ceil() as usize).max(8);
        n.div_ceil(4) * 4
    }

    /// The most sides [`Footprint::circle_sides`] gives (a multiple of 4).
    pub const MAX_CIRCLE_SIDES: usize = 1 << 16;

    /// The over-approximation `ρ(1/cos(π/n) − 1)` of a circle of radius ρ by its
    /// circumscribed regular n-gon.
    pub fn circle_error(rho: Real, n: usize) -> Real {
        rho * (1.0 / (std::f64::consts::PI / n as Real).cos() - 1.0)
    }

    /// The footprint as a convex polygon in the robot frame (circles and the margin
    /// replaced by circumscribed polygons), or `None` for a point robot (radius 0, margin 0).
    pub fn region(&self) -> Result<Option<Polygon>, FootprintError> {
        if !(self.margin.is_finite() && self.margin >= 0.0) {
            return Err(FootprintError::Margin(self.margin));
        }
        if !(self.max_circle_error.is_finite() && self.max_circle_error > 0.0) {
            return Err(FootprintError::CircleError(self.max_circle_error));
        }
        match &self.shape {
            FootprintShape::Radius(r) => {
                if !(r.is_finite() && *r >= 0.0) {
                    return Err(FootprintError::Radius(*r));
                }
                let rho = r + self.margin;
                if rho > 0.0 {
                    Ok(Some(circumscribed_polygon(
                        rho,
                        Self::circle_sides(rho, self.max_circle_error),
                    )))
                } else {
                    Ok(None)
                }
            }
            FootprintShape::Polygon(p) => {
                let n = p.len();
                if let Some(k) = (0..n)
                    .find(|&k| orient_sign(p.vertex(k + n - 1), p.vertex(k), p.vertex(k + 1)) <= 0)
                {
                    return Err(FootprintError::NotConvex {
                        vertex: p.source_index(k),
                    });
                }
                if self.margin > 0.0 {
                    let disc = circumscribed_polygon(
                        self.margin,
                        Self::circle_sides(self.margin, self.max_circle_error),
                    );
                    Ok(Some(minkowski_sum(p, &disc)))
                } else {
                    Ok(Some(p.clone()))
                }
            }
        }
    }
}

/// The regular n-gon circumscribing the circle of radius `rho` about the origin, with edge
/// midpoints at angles 2πk/n (so axis-aligned edges when 4 | n). The circumradius
/// ρ / cos(π/n) is enlarged by 8 ulps so rounding never cuts into the disc.
pub fn circumscribed_polygon(rho: Real, n: usize) -> Polygon {
    let step = std::f64::consts::TAU / n as Real;
    let rc = rho / (step / 2.0).cos() * (1.0 + 8.0 * Real::EPSILON);
    let pts = (0..n)
        .map(|k| {
            let t = (k as Real + 0.5) * step;
            Point2::new(rc * t.cos(), rc * t.sin())
        })
        .collect::<Vec<_>>();
    Polygon::from_ccw_unchecked(convex_hull_exact(pts))
}

/// `−R = {−q : q ∈ R}`, the polygon reflected through the origin (still counter-clockwise).
pub fn reflect(r: &Polygon) -> Polygon {
    Polygon::from_ccw_unchecked(
        r.vertices()
            .iter()
            .map(|p| Point2::new(-p.x, -p.y))
            .collect(),
    )
}

/// `A ⊕ B` for convex counter-clockwise A and B (eq. 2.33), by the linear merge of edge
/// angles (Algorithm 3, corrected loop condition), O(n + m) plus an exact clean-up hull of
/// the n + m merged vertices.
pub fn minkowski_sum(a: &Polygon, b: &Polygon) -> Polygon {
    let (av, bv) = (
        rotate_to_lowest(a.vertices()),
        rotate_to_lowest(b.vertices()),
    );
    let (n, m) = (av.len(), bv.len());
    let mut out = Vec::with_capacity(n + m);
    let (mut i, mut j) = (0, 0);
    while i < n || j < m {
        out.push(Point2::new(
            av[i % n].x + bv[j % m].x,
            av[i % n].y + bv[j % m].y,
        ));
        let ea: Vec2 = av[(i + 1) % n] - av[i % n];
        let eb: Vec2 = bv[(j + 1) % m] - bv[j % m];
        let cross = if i == n {
            -1.0
        } else if j == m {
            1.0
        } else {
            ea.perp(&eb)
        };
        if cross > 0.0 {
            i += 1;
        } else if cross < 0.0 {
            j += 1;
        } else {
            i += 1;
            j += 1;
        }
    }
    Polygon::from_ccw_unchecked(convex_hull_exact(out))
}

/// The grown obstacle `P ⊕ (−R)` for the robot's reference point (section 2.7).
pub fn grow(p: &Polygon, r: &Polygon) -> Polygon {
    minkowski_sum(p, &reflect(r))
}

fn rotate_to_lowest(v: &[Point2]) -> Vec<Point2> {
    let k = (0..v.len())
        .min_by(|&i, &j| v[i].y.total_cmp(&v[j].y).then(v[i].x.total_cmp(&v[j].x)))
        .unwrap_or(0);
    v[k..].iter().chain(v[..k].iter()).copied().collect()
}

/// Andrew's monotone chain with exact orientation: the strictly convex hull of `pts`,
/// counter-clockwise, without collinear vertices. O(k log k).
pub fn convex_hull_exact(mut pts: Vec<Point2>) -> Vec<Point2> {
    pts.sort_by(|p, q| p.x.total_cmp(&q.x).then(p.y.total_cmp(&q.y)));
    pts.dedup_by(|p, q| crate::predicates::same_point(*p, *q));
    if pts.len() < 3 {
        return pts;
    }
    let mut hull: Vec<Point2> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Point2>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && orient_sign(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// The support function `h_R(n) = max_{q ∈ R} q·n` of a polygon. O(k).
pub fn support(r: &Polygon, n: Vec2) -> Real {
    r.vertices()
        .iter()
        .map(|q| q.coords.dot(&n))
        .fold(Real::NEG_INFINITY, Real::max)
}

/// The erosion `B ⊖ R` of convex bounds B by the footprint R: the reference positions at
/// which the whole footprint lies in B. `None` if it is empty or has no interior. O(k²).
pub fn erode(bounds: &Polygon, r: &Polygon) -> Option<Polygon> {
    let mut cur: Vec<Point2> = bounds.vertices().to_vec();
    let k = bounds.len();
    for e in 0..k {
        let (a, b) = (bounds.vertex(e), bounds.vertex(e + 1));
        let d = b - a;
        let nrm = Vec2::new(d.y, -d.x) / d.norm(); // outward for a CCW polygon
        let c = nrm.dot(&a.coords) - support(r, nrm);
        cur = clip_half_plane(&cur, nrm, c);
        if cur.len() < 3 {
            return None;
        }
    }
    let hull = convex_hull_exact(cur);
    if hull.len() < 3 {
        return None;
    }
    let p = Polygon::from_ccw_unchecked(hull);
    (p.area() > 0.0).then_some(p)
}

/// Sutherland–Hodgman: the part of convex polygon `poly` with `n·x ≤ c`.
fn clip_half_plane(poly: &[Point2], n: Vec2, c: Real) -> Vec<Point2> {
    let mut out = Vec::with_capacity(poly.len() + 1);
    let m = poly.len();
    for i in 0..m {
        let (p, q) = (poly[i], poly[(i + 1) % m]);
        let (fp, fq) = (n.dot(&p.coords) - c, n.dot(&q.coords) - c);
        if fp <= 0.0 {
            out.push(p);
        }
        if (fp < 0.0 && fq > 0.0) || (fp > 0.0 && fq < 0.0) {
            let t = fp / (fp - fq);
            out.push(p + (q - p) * t);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn poly(v: &[(f64, f64)]) -> Polygon {
        Polygon::new_validated(v.iter().map(|&(x, y)| Point2::new(x, y)).collect()).unwrap()
    }

    #[test]
    fn square_plus_square_is_a_bigger_square() {
        let a = poly(&[(0., 0.), (2., 0.), (2., 2.), (0., 2.)]);
        let b = poly(&[(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)]);
        let s = minkowski_sum(&a, &b);
        assert_eq!(s.len(), 4, "parallel edges merge: {s:?}");
        assert_relative_eq!(s.area(), 9.0, epsilon = 1e-12);
        let (lo, hi) = s.aabb();
        assert_relative_eq!(lo.x, -0.5);
        assert_relative_eq!(hi.y, 2.5);
    }

    #[test]
    fn growing_reflects_the_footprint() {
        // Footprint sticking out forward only: the obstacle grows backward (−R).
        let p = poly(&[(0., 0.), (1., 0.), (1., 1.), (0., 1.)]);
        let r = poly(&[(0., 0.), (1., 0.), (0., 0.5)]);
        let g = grow(&p, &r);
        let (lo, hi) = g.aabb();
        assert_relative_eq!(lo.x, -1.0);
        assert_relative_eq!(hi.x, 1.0);
        assert_relative_eq!(lo.y, -0.5);
        assert_relative_eq!(hi.y, 1.0);
    }

    #[test]
    fn triangle_plus_triangle_has_six_vertices() {
        let a = poly(&[(0., 0.), (1., 0.), (0., 1.)]);
        let b = reflect(&a);
        let s = minkowski_sum(&a, &b);
        assert_eq!(s.len(), 6);
        assert!(s.is_convex());
        assert_relative_eq!(s.area(), 3.0, epsilon = 1e-12);
    }

    #[test]
    fn circle_sides_meet_the_error_bound() {
        for &rho in &[0.001, 0.05, 0.3, 1.0, 5.0] {
            let n = Footprint::circle_sides(rho, 1e-3);
            assert_eq!(n % 4, 0);
            let err = Footprint::circle_error(rho, n);
            assert!(
                err <= 1e-3_f64.min(0.01 * rho) * (1.0 + 1e-12),
                "rho {rho} n {n} err {err}"
            );
            assert!(n == 8 || Footprint::circle_error(rho, n - 4) > 1e-3_f64.min(0.01 * rho));
        }
        assert_eq!(Footprint::circle_sides(0.3, 1e-3), 40);
        assert_eq!(Footprint::circle_sides(1.0, 1e-3), 72);
    }

    /// Found by the `map_plan` fuzz target: a margin of 5e-323 m (subnormal) made
    /// `0.01 ρ` underflow to 0, the bound π / acos(1) infinite, and `n.div_ceil(4) * 4`
    /// overflow (a panic in a debug build); a radius of 1e300 m did the same from above.
    #[test]
    fn circle_sides_of_extreme_radii_are_bounded() {
        let unit = Footprint::circle_sides(1.0, 0.01);
        assert_eq!(unit, 24, "the 1 % bound alone");
        for rho in [5e-323, 1e-310, 1e-300, 1e-12] {
            assert_eq!(Footprint::circle_sides(rho, 1e-3), unit, "rho {rho}");
        }
        for rho in [1e12, 1e300, f64::MAX] {
            assert_eq!(
                Footprint::circle_sides(rho, 1e-3),
                Footprint::MAX_CIRCLE_SIDES,
                "rho {rho}"
            );
        }
        let r = Footprint::point()
            .with_margin(5e-323)
            .region()
            .unwrap()
            .unwrap();
        // The disc itself: a (rounded, degenerate) polygon of at most that many vertices.
        assert!(r.len() <= unit, "{} vertices", r.len());
    }

    #[test]
    fn circumscribed_polygon_contains_the_disc() {
        let n = 12;
        let p = circumscribed_polygon(1.0, n);
        assert_eq!(p.len(), n);
        for k in 0..n {
            let (a, b) = (p.vertex(k), p.vertex(k + 1));
            let d = (b - a).normalize();
            let dist = (a.coords).perp(&d).abs();
            assert!(dist >= 1.0, "edge {k} at distance {dist}");
            assert_relative_eq!(dist, 1.0, epsilon = 1e-12);
        }
        // Axis-aligned edges.
        let (lo, hi) = p.aabb();
        assert!(hi.x >= 1.0 && lo.y <= -1.0);
        assert_relative_eq!(hi.x, 1.0, epsilon = 1e-12);
    }

    #[test]
    fn point_robot_has_no_region_and_bad_inputs_are_errors() {
        assert_eq!(Footprint::point().region().unwrap(), None);
        assert!(Footprint::disc(-1.0).region().is_err());
        assert!(Footprint::disc(0.1).with_margin(f64::NAN).region().is_err());
        let r = Footprint::point()
            .with_margin(0.1)
            .region()
            .unwrap()
            .unwrap();
        assert_eq!(r.len(), Footprint::circle_sides(0.1, 1e-3));
    }

    #[test]
    fn erosion_moves_edges_inward_by_the_support() {
        let b = poly(&[(0., 0.), (10., 0.), (10., 4.), (0., 4.)]);
        let r = poly(&[(-1., -0.5), (2., -0.5), (2., 0.5), (-1., 0.5)]);
        let e = erode(&b, &r).unwrap();
        let (lo, hi) = e.aabb();
        assert_relative_eq!(lo.x, 1.0, epsilon = 1e-12);
        assert_relative_eq!(hi.x, 8.0, epsilon = 1e-12);
        assert_relative_eq!(lo.y, 0.5, epsilon = 1e-12);
        assert_relative_eq!(hi.y, 3.5, epsilon = 1e-12);
        let big = poly(&[(-3., -3.), (3., -3.), (3., 3.), (-3., 3.)]);
        assert_eq!(erode(&b, &big), None);
    }
}
