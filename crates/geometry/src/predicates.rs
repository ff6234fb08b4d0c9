//! Exact orientation predicates and the segment relations built on them.
//!
//! Every decision the planner takes about *which side of a line* a point lies on goes
//! through [`orient2d`], Shewchuk's adaptive-precision determinant (the `robust` crate):
//! its **sign** is exact for any finite `f64` input, so collinear vertices, segments
//! through vertices and edges that touch (the maze maps of the benchmark) are classified
//! exactly and never by a tolerance. Comparisons of coordinates of points already known
//! to be collinear are also exact (plain `<` on `f64`, no arithmetic).
//!
//! The thesis (section 2.7) treats obstacles as open sets: a path may touch a vertex or
//! run along an edge. These predicates are what makes that rule decidable exactly.

use rumbo_math::Point2;
use std::cmp::Ordering;

/// The sign of the orientation determinant of three points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Orientation {
    /// `c` lies strictly to the left of the directed line `a → b` (counter-clockwise turn).
    CounterClockwise,
    /// `c` lies strictly to the right of the directed line `a → b` (clockwise turn).
    Clockwise,
    /// The three points are exactly collinear (or two of them coincide).
    Collinear,
}

/// The sign of `det[b − a, c − a]` (twice the signed area of triangle `abc`) as `-1, 0, 1`,
/// computed exactly (Shewchuk's adaptive predicate). O(1); a fast floating-point filter
/// answers all but nearly-degenerate inputs.
#[inline]
pub fn orient_sign(a: Point2, b: Point2, c: Point2) -> i8 {
    let d = robust::orient2d(
        robust::Coord { x: a.x, y: a.y },
        robust::Coord { x: b.x, y: b.y },
        robust::Coord { x: c.x, y: c.y },
    );
    // Exact-predicate code: the adaptive determinant is exactly zero iff collinear.
    if d > 0.0 {
        1
    } else if d < 0.0 {
        -1
    } else {
        0
    }
}

/// The exact orientation of `c` relative to the directed line `a → b`.
#[inline]
pub fn orient2d(a: Point2, b: Point2, c: Point2) -> Orientation {
    match orient_sign(a, b, c) {
        1 => Orientation::CounterClockwise,
        -1 => Orientation::Clockwise,
        _ => Orientation::Collinear,
    }
}

/// Compares two points along the direction `a → b` of a line they are known to lie on.
///
/// Exact: uses the coordinate axis along which `a` and `b` differ (x if `a.x ≠ b.x`,
/// otherwise y), so only comparisons of input coordinates are made. Requires `a ≠ b`.
#[inline]
pub fn cmp_along(a: Point2, b: Point2, p: Point2, q: Point2) -> Ordering {
    // Exact-predicate code: comparisons, no arithmetic.
    if a.x < b.x {
        p.x.total_cmp(&q.x)
    } else if a.x > b.x {
        q.x.total_cmp(&p.x)
    } else if a.y < b.y {
        p.y.total_cmp(&q.y)
    } else {
        q.y.total_cmp(&p.y)
    }
}

/// Whether `p`, known to be collinear with `a ≠ b`, lies strictly between them.
#[inline]
pub fn strictly_between(a: Point2, b: Point2, p: Point2) -> bool {
    cmp_along(a, b, a, p) == Ordering::Less && cmp_along(a, b, p, b) == Ordering::Less
}

/// Whether `p`, known to be collinear with `a` and `b`, lies on the closed segment `[a, b]`.
/// Exact (coordinate comparisons only).
#[inline]
pub fn on_closed_segment_collinear(a: Point2, b: Point2, p: Point2) -> bool {
    a.x.min(b.x) <= p.x && p.x <= a.x.max(b.x) && a.y.min(b.y) <= p.y && p.y <= a.y.max(b.y)
}

/// Whether two points are the same point (bitwise-equal coordinates; `0.0` and `-0.0`
/// are equal). This is the exact identity used to merge coincident vertices.
#[inline]
#[allow(clippy::float_cmp)]
pub fn same_point(a: Point2, b: Point2) -> bool {
    // Exact-predicate code: identity of input coordinates, documented above.
    a.x == b.x && a.y == b.y
}

/// How two closed segments `[a, b]` and `[c, d]` meet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SegmentRelation {
    /// They have no point in common.
    Disjoint,
    /// They cross at a single point interior to both (a proper crossing).
    Cross,
    /// They share exactly one point, which is an endpoint of at least one of them.
    Touch,
    /// They are collinear and share a sub-segment of positive length.
    Overlap,
}

/// Classifies how the closed segments `[a, b]` and `[c, d]` meet, exactly. O(1).
///
/// Degenerate cases: a zero-length segment is a point (it can `Touch` but not `Overlap`).
pub fn segment_relation(a: Point2, b: Point2, c: Point2, d: Point2) -> SegmentRelation {
    let o1 = orient_sign(a, b, c);
    let o2 = orient_sign(a, b, d);
    let o3 = orient_sign(c, d, a);
    let o4 = orient_sign(c, d, b);
    if o1 * o2 < 0 && o3 * o4 < 0 {
        return SegmentRelation::Cross;
    }
    if o1 == 0 && o2 == 0 {
        // Collinear (or degenerate): compare extents along the common line.
        let (lo1, hi1) = ordered(a, b);
        let (lo2, hi2) = ordered(c, d);
        let lo = if lex_less(lo1, lo2) { lo2 } else { lo1 };
        let hi = if lex_less(hi1, hi2) { hi1 } else { hi2 };
        return if lex_less(lo, hi) {
            if same_point(a, b) || same_point(c, d) {
                SegmentRelation::Touch
            } else {
                SegmentRelation::Overlap
            }
        } else if same_point(lo, hi) {
            SegmentRelation::Touch
        } else {
            SegmentRelation::Disjoint
        };
    }
    let touches = (o1 == 0 && on_closed_segment_collinear(a, b, c))
        || (o2 == 0 && on_closed_segment_collinear(a, b, d))
        || (o3 == 0 && on_closed_segment_collinear(c, d, a))
        || (o4 == 0 && on_closed_segment_collinear(c, d, b));
    if touches {
        SegmentRelation::Touch
    } else {
        SegmentRelation::Disjoint
    }
}

/// Lexicographic (x, then y) strict order; exact. On a line, it is a total order of the
/// line's points, consistent with one of the two directions of the line.
#[inline]
pub fn lex_less(p: Point2, q: Point2) -> bool {
    p.x < q.x || (p.x.total_cmp(&q.x) == Ordering::Equal && p.y < q.y)
}

#[inline]
fn ordered(a: Point2, b: Point2) -> (Point2, Point2) {
    if lex_less(b, a) { (b, a) } else { (a, b) }
}

/// The intersection point of the lines through `[a, b]` and `[c, d]`, in floating point
/// (for error messages and drawing only; never used for a decision). Falls back to the
/// midpoint of the closest endpoints when the lines are parallel.
pub fn approximate_intersection(a: Point2, b: Point2, c: Point2, d: Point2) -> Point2 {
    let r = b - a;
    let s = d - c;
    let den = r.perp(&s);
    if den.abs() > 0.0 {
        let t = (c - a).perp(&s) / den;
        a + r * t
    } else {
        // Collinear overlap: report the first endpoint of [c, d] lying on [a, b], or c.
        for p in [c, d, a, b] {
            if on_closed_segment_collinear(a, b, p) && on_closed_segment_collinear(c, d, p) {
                return p;
            }
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Point2 {
        Point2::new(x, y)
    }

    #[test]
    fn orientation_is_exact_on_nearly_collinear_points() {
        // A classic failure of the naive determinant: points on the line y = x near 0.5.
        let a = p(0.5, 0.5);
        let b = p(12.0, 12.0);
        let c = p(24.0, 24.0);
        assert_eq!(orient2d(a, b, c), Orientation::Collinear);
        let c2 = p(24.0, 24.000000000000004);
        assert_eq!(orient2d(a, b, c2), Orientation::CounterClockwise);
        let c3 = p(24.0, 23.999999999999996);
        assert_eq!(orient2d(a, b, c3), Orientation::Clockwise);
    }

    #[test]
    fn segment_relations_cover_the_degenerate_cases() {
        use SegmentRelation::*;
        assert_eq!(
            segment_relation(p(0., 0.), p(2., 2.), p(0., 2.), p(2., 0.)),
            Cross
        );
        // Through a vertex: T shape.
        assert_eq!(
            segment_relation(p(0., 0.), p(2., 0.), p(1., 0.), p(1., 1.)),
            Touch
        );
        // Shared endpoint.
        assert_eq!(
            segment_relation(p(0., 0.), p(1., 0.), p(1., 0.), p(1., 1.)),
            Touch
        );
        // Collinear overlap, collinear touch, collinear disjoint.
        assert_eq!(
            segment_relation(p(0., 0.), p(2., 0.), p(1., 0.), p(3., 0.)),
            Overlap
        );
        assert_eq!(
            segment_relation(p(0., 0.), p(1., 0.), p(1., 0.), p(3., 0.)),
            Touch
        );
        assert_eq!(
            segment_relation(p(0., 0.), p(1., 0.), p(2., 0.), p(3., 0.)),
            Disjoint
        );
        // Vertical collinear overlap (lexicographic order falls back to y).
        assert_eq!(
            segment_relation(p(0., 0.), p(0., 2.), p(0., 3.), p(0., 1.)),
            Overlap
        );
        assert_eq!(
            segment_relation(p(0., 0.), p(1., 1.), p(3., 0.), p(2., 1.)),
            Disjoint
        );
    }

    #[test]
    fn along_comparisons_follow_the_direction() {
        assert!(strictly_between(p(0., 0.), p(2., 0.), p(1., 0.)));
        assert!(!strictly_between(p(0., 0.), p(2., 0.), p(2., 0.)));
        assert!(strictly_between(p(0., 2.), p(0., 0.), p(0., 1.)));
        assert_eq!(
            cmp_along(p(2., 2.), p(0., 0.), p(1.5, 1.5), p(0.5, 0.5)),
            Ordering::Less
        );
    }
}
