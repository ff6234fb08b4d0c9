//! Simple polygons in counter-clockwise order, validated exactly (the obstacles and footprints
//! of thesis section 2.7; Algorithm 3 expects counter-clockwise input).
//!
//! [`Polygon::new_validated`] checks finiteness, merges repeats, needs 3 non-collinear
//! vertices, checks simplicity with exact predicates (O(n²)), drops straight-through vertices
//! and reverses clockwise input; [`PolygonError`] names input indices. The six steps:
//! docs/geometry.md, "Polygons". [`Polygon::new_validated_until`] stops the O(n²) check
//! once its [`Cancel`] token is set.

use crate::cancel::Cancel;
use crate::predicates::{
    SegmentRelation, approximate_intersection, lex_less, orient_sign, segment_relation,
};
use rumbo_math::{Point2, Real};

/// Why a vertex list is not an acceptable polygon. Indices are 0-based positions in the
/// input list; an edge `k` runs from vertex `k` to the next distinct vertex.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolygonError {
    /// A coordinate is NaN or infinite.
    #[error("vertex {vertex} is not finite ({x}, {y})")]
    NonFinite {
        /// The index of the vertex.
        vertex: usize,
        /// Its x.
        x: Real,
        /// Its y.
        y: Real,
    },
    /// After merging repeated vertices fewer than three remain.
    #[error("fewer than 3 distinct vertices ({distinct} distinct)")]
    TooFewVertices {
        /// How many distinct vertices remain.
        distinct: usize,
    },
    /// All vertices lie on one line: the polygon has no interior.
    #[error("all vertices are collinear (zero area)")]
    Collinear,
    /// Two edges cross, touch or overlap: the boundary is not a simple closed curve.
    #[error("edges {first} and {second} cross at ({}, {})", at.x, at.y)]
    EdgesIntersect {
        /// The index of the first edge (from vertex `first`).
        first: usize,
        /// The index of the second edge.
        second: usize,
        /// A point the two share.
        at: Point2,
    },
    /// A convex polygon was required and the boundary turns clockwise at this vertex.
    #[error("not convex at vertex {vertex}")]
    NotConvex {
        /// The index of that vertex.
        vertex: usize,
    },
    /// The validation's [`Cancel`] token was set before it finished.
    #[error("the validation was cancelled")]
    Cancelled,
}

/// A simple polygon: counter-clockwise, at least 3 vertices, no repeated vertex and no
/// vertex where the boundary runs straight on. Frame: whatever frame its points are in
/// (map frame for obstacles and bounds, robot frame for a footprint).
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    vertices: Vec<Point2>,
    /// For each vertex, its index in the list the polygon was validated from.
    source: Vec<usize>,
}

impl Polygon {
    /// Validates and normalises a vertex list (steps 1-6 of the module doc). O(n²).
    pub fn new_validated(points: Vec<Point2>) -> Result<Polygon, PolygonError> {
        Self::new_validated_until(points, &Cancel::never())
    }

    /// Validates like [`Polygon::new_validated`] until `cancel` is set, then stops with
    /// [`PolygonError::Cancelled`] (checked once per edge of the O(n²) simplicity test, each
    /// O(n): about a millisecond at 100,000 vertices).
    pub fn new_validated_until(
        points: Vec<Point2>,
        cancel: &Cancel,
    ) -> Result<Polygon, PolygonError> {
        for (i, p) in points.iter().enumerate() {
            if !(p.x.is_finite() && p.y.is_finite()) {
                return Err(PolygonError::NonFinite {
                    vertex: i,
                    x: p.x,
                    y: p.y,
                });
            }
        }
        // 2. merge repeated consecutive vertices (exact identity).
        let mut pts: Vec<(usize, Point2)> = Vec::with_capacity(points.len());
        for (i, &p) in points.iter().enumerate() {
            if pts
                .last()
                .is_none_or(|&(_, q)| !crate::predicates::same_point(p, q))
            {
                pts.push((i, p));
            }
        }
        while pts.len() > 1 && crate::predicates::same_point(pts[0].1, pts[pts.len() - 1].1) {
            pts.pop();
        }
        if pts.len() < 3 {
            return Err(PolygonError::TooFewVertices {
                distinct: pts.len(),
            });
        }
        // 3. not all collinear.
        let (a, b) = (pts[0].1, pts[1].1);
        if pts.iter().all(|&(_, c)| orient_sign(a, b, c) == 0) {
            return Err(PolygonError::Collinear);
        }
        // 4. simplicity, O(n²) exact.
        let n = pts.len();
        for i in 0..n {
            if cancel.is_cancelled() {
                return Err(PolygonError::Cancelled);
            }
            let (a, b) = (pts[i].1, pts[(i + 1) % n].1);
            for j in (i + 1)..n {
                let (c, d) = (pts[j].1, pts[(j + 1) % n].1);
                let adjacent = j == i + 1 || (i == 0 && j == n - 1);
                let rel = segment_relation(a, b, c, d);
                let bad = if adjacent {
                    rel == SegmentRelation::Overlap
                } else {
                    rel != SegmentRelation::Disjoint
                };
                if bad {
                    return Err(PolygonError::EdgesIntersect {
                        first: pts[i].0,
                        second: pts[j].0,
                        at: approximate_intersection(a, b, c, d),
                    });
                }
            }
        }
        // 5. drop straight-through vertices (after 4 they cannot be spikes).
        let mut changed = true;
        while changed && pts.len() > 3 {
            changed = false;
            let n = pts.len();
            let mut keep = Vec::with_capacity(n);
            for i in 0..n {
                let prev = keep.last().map_or(pts[(i + n - 1) % n].1, |&(_, p)| p);
                if orient_sign(prev, pts[i].1, pts[(i + 1) % n].1) == 0 {
                    changed = true;
                } else {
                    keep.push(pts[i]);
                }
            }
            pts = keep;
        }
        // 6. orientation at the lexicographically lowest vertex.
        let n = pts.len();
        let low = (0..n)
            .min_by(|&i, &j| {
                if lex_less(pts[i].1, pts[j].1) {
                    std::cmp::Ordering::Less
                } else {
                    std::cmp::Ordering::Greater
                }
            })
            .unwrap_or(0);
        if orient_sign(pts[(low + n - 1) % n].1, pts[low].1, pts[(low + 1) % n].1) < 0 {
            pts.reverse();
        }
        Ok(Polygon {
            vertices: pts.iter().map(|&(_, p)| p).collect(),
            source: pts.iter().map(|&(i, _)| i).collect(),
        })
    }

    /// Validates like [`Polygon::new_validated`] and also requires convexity.
    pub fn new_convex(points: Vec<Point2>) -> Result<Polygon, PolygonError> {
        Self::new_convex_until(points, &Cancel::never())
    }

    /// Validates like [`Polygon::new_convex`] until `cancel` is set
    /// ([`Polygon::new_validated_until`]).
    pub fn new_convex_until(points: Vec<Point2>, cancel: &Cancel) -> Result<Polygon, PolygonError> {
        let p = Self::new_validated_until(points, cancel)?;
        match p.first_reflex_vertex() {
            Some(k) => Err(PolygonError::NotConvex {
                vertex: p.source[k],
            }),
            None => Ok(p),
        }
    }

    /// The axis-aligned rectangle `[xmin, xmax] × [ymin, ymax]`.
    pub fn rectangle(
        xmin: Real,
        ymin: Real,
        xmax: Real,
        ymax: Real,
    ) -> Result<Polygon, PolygonError> {
        Self::new_validated(vec![
            Point2::new(xmin, ymin),
            Point2::new(xmax, ymin),
            Point2::new(xmax, ymax),
            Point2::new(xmin, ymax),
        ])
    }

    /// Builds a polygon from vertices already known to be counter-clockwise, simple and
    /// without repeated or straight-through vertices (crate-internal results).
    pub(crate) fn from_ccw_unchecked(vertices: Vec<Point2>) -> Polygon {
        let source = (0..vertices.len()).collect();
        Polygon { vertices, source }
    }

    /// The vertices, counter-clockwise.
    pub fn vertices(&self) -> &[Point2] {
        &self.vertices
    }

    /// The number of vertices.
    pub fn len(&self) -> usize {
        self.vertices.len()
    }

    /// Always false (a polygon has at least 3 vertices); present for API symmetry.
    pub fn is_empty(&self) -> bool {
        self.vertices.is_empty()
    }

    /// For vertex `k`, its index in the list given to [`Polygon::new_validated`].
    pub fn source_index(&self, k: usize) -> usize {
        self.source[k]
    }

    /// Vertex `k` modulo the vertex count.
    #[inline]
    pub fn vertex(&self, k: usize) -> Point2 {
        self.vertices[k % self.vertices.len()]
    }

    /// Whether every vertex turns strictly counter-clockwise (exact). O(n).
    pub fn is_convex(&self) -> bool {
        self.first_reflex_vertex().is_none()
    }

    fn first_reflex_vertex(&self) -> Option<usize> {
        let n = self.vertices.len();
        (0..n).find(|&k| {
            orient_sign(
                self.vertices[(k + n - 1) % n],
                self.vertices[k],
                self.vertices[(k + 1) % n],
            ) <= 0
        })
    }

    /// The (positive) area by the shoelace formula, in floating point. O(n).
    pub fn area(&self) -> Real {
        let n = self.vertices.len();
        let o = self.vertices[0];
        let mut s = 0.0;
        for k in 1..n - 1 {
            s += (self.vertices[k] - o).perp(&(self.vertices[k + 1] - o));
        }
        0.5 * s
    }

    /// The axis-aligned bounding box `(min, max)`.
    pub fn aabb(&self) -> (Point2, Point2) {
        let mut lo = self.vertices[0];
        let mut hi = lo;
        for p in &self.vertices {
            lo.x = lo.x.min(p.x);
            lo.y = lo.y.min(p.y);
            hi.x = hi.x.max(p.x);
            hi.y = hi.y.max(p.y);
        }
        (lo, hi)
    }

    /// The same polygon translated by `(dx, dy)`.
    pub fn translated(&self, dx: Real, dy: Real) -> Polygon {
        Polygon {
            vertices: self
                .vertices
                .iter()
                .map(|p| Point2::new(p.x + dx, p.y + dy))
                .collect(),
            source: self.source.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn pts(v: &[(f64, f64)]) -> Vec<Point2> {
        v.iter().map(|&(x, y)| Point2::new(x, y)).collect()
    }

    #[test]
    fn clockwise_input_is_reversed() {
        let p = Polygon::new_validated(pts(&[(0., 0.), (0., 1.), (1., 1.), (1., 0.)])).unwrap();
        assert!(p.area() > 0.0);
        assert_relative_eq!(p.area(), 1.0, epsilon = 1e-15);
        assert!(p.is_convex());
    }

    #[test]
    fn repeated_and_collinear_vertices_are_removed() {
        let p = Polygon::new_validated(pts(&[
            (0., 0.),
            (0., 0.),
            (1., 0.),
            (2., 0.),
            (2., 2.),
            (0., 2.),
            (0., 1.),
            (0., 0.),
        ]))
        .unwrap();
        assert_eq!(p.len(), 4);
        assert_eq!(p.source_index(0), 0);
        assert_relative_eq!(p.area(), 4.0, epsilon = 1e-15);
    }

    #[test]
    fn bowtie_is_rejected_with_the_crossing() {
        let e = Polygon::new_validated(pts(&[(0., 0.), (2., 2.), (2., 0.), (0., 2.)])).unwrap_err();
        match e {
            PolygonError::EdgesIntersect { first, second, at } => {
                assert_eq!((first, second), (0, 2));
                assert_relative_eq!(at.x, 1.0, epsilon = 1e-15);
                assert_relative_eq!(at.y, 1.0, epsilon = 1e-15);
            }
            other => panic!("unexpected {other:?}"),
        }
        assert_eq!(e.to_string(), "edges 0 and 2 cross at (1, 1)",);
    }

    #[test]
    fn spikes_and_touching_edges_are_rejected() {
        // A spike that folds back on itself.
        assert!(matches!(
            Polygon::new_validated(pts(&[(0., 0.), (2., 0.), (1., 0.), (1., 1.)])),
            Err(PolygonError::EdgesIntersect { .. })
        ));
        // A vertex touching a non-adjacent edge.
        assert!(matches!(
            Polygon::new_validated(pts(&[(0., 0.), (4., 0.), (4., 2.), (2., 0.), (0., 2.)])),
            Err(PolygonError::EdgesIntersect { .. })
        ));
    }

    #[test]
    fn too_few_non_finite_collinear_and_non_convex() {
        assert_eq!(
            Polygon::new_validated(pts(&[(0., 0.), (1., 1.), (0., 0.)])).unwrap_err(),
            PolygonError::TooFewVertices { distinct: 2 }
        );
        let e = Polygon::new_validated(pts(&[(0., 0.), (1., 0.), (1., 1.), (f64::NAN, 0.)]))
            .unwrap_err();
        assert!(matches!(e, PolygonError::NonFinite { vertex: 3, .. }));
        assert_eq!(e.to_string(), "vertex 3 is not finite (NaN, 0)");
        assert_eq!(
            Polygon::new_validated(pts(&[(0., 0.), (1., 1.), (3., 3.)])).unwrap_err(),
            PolygonError::Collinear
        );
        let l = pts(&[(0., 0.), (2., 0.), (2., 1.), (1., 1.), (1., 2.), (0., 2.)]);
        assert!(!Polygon::new_validated(l.clone()).unwrap().is_convex());
        assert_eq!(
            Polygon::new_convex(l).unwrap_err(),
            PolygonError::NotConvex { vertex: 3 }
        );
    }

    #[test]
    fn a_cancelled_validation_stops() {
        let star: Vec<Point2> = (0..2000)
            .map(|k| {
                let t = k as f64 * std::f64::consts::TAU / 2000.0;
                let r = if k % 2 == 0 { 10.0 } else { 9.0 };
                Point2::new(r * t.cos(), r * t.sin())
            })
            .collect();
        let cancel = Cancel::new();
        assert_eq!(
            Polygon::new_validated_until(star.clone(), &cancel).unwrap(),
            Polygon::new_validated(star.clone()).unwrap()
        );
        cancel.cancel();
        assert_eq!(
            Polygon::new_validated_until(star.clone(), &cancel),
            Err(PolygonError::Cancelled)
        );
        assert_eq!(
            Polygon::new_convex_until(star, &cancel),
            Err(PolygonError::Cancelled)
        );
    }
}
