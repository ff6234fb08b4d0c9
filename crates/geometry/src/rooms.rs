//! Rooms for benchmarks and tests that no repository map fixes: a rectangle split by an
//! interior wall with a doorway, and obstacles of several shapes (rotated boxes, triangles,
//! regular polygons) that neither overlap each other nor block the doorway. Seeded, so a
//! room is reproducible from its seed. And a large regular map, [`square_grid`], for the
//! cost of big builds.

use crate::config_space::WorkspaceMap;
use crate::polygon::Polygon;
use rumbo_math::{Point2, Real};

/// SplitMix64: a small, well-mixed deterministic generator.
#[derive(Debug, Clone)]
pub struct Rng(pub u64);

impl Rng {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A uniform number in [lo, hi).
    pub fn uniform(&mut self, lo: Real, hi: Real) -> Real {
        lo + (hi - lo) * (self.next_u64() >> 11) as Real / (1u64 << 53) as Real
    }
}

/// What a room holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoomSpec {
    /// Width (m, along x).
    pub width: Real,
    /// Depth (m, along y).
    pub depth: Real,
    /// Obstacles besides the wall.
    pub obstacles: usize,
    /// Doorway width range (m).
    pub doorway: (Real, Real),
}

impl Default for RoomSpec {
    /// 6 m × 5 m, six obstacles, doorways of 0.6–0.9 m.
    fn default() -> Self {
        Self {
            width: 6.0,
            depth: 5.0,
            obstacles: 6,
            doorway: (0.6, 0.9),
        }
    }
}

/// A room of `spec` drawn with `rng`: the interior wall (0.1 m thick) runs across at a
/// random x in the middle third, its doorway of random width at a random height; the other
/// obstacles (0.2–0.9 m across) keep 0.3 m from each other, the wall and the doorway's
/// approach. Obstacle ids `wall-a`, `wall-b` and `o0`, `o1`, …
pub fn room(rng: &mut Rng, spec: &RoomSpec) -> WorkspaceMap {
    let (w, h) = (spec.width, spec.depth);
    let x = rng.uniform(w / 3.0, 2.0 * w / 3.0);
    let door = rng.uniform(spec.doorway.0, spec.doorway.1);
    let y0 = rng.uniform(0.5, h - 0.5 - door);
    let rect = |x0: Real, y0: Real, x1: Real, y1: Real| {
        Polygon::rectangle(x0, y0, x1, y1).expect("a valid rectangle")
    };
    let mut obstacles = vec![
        ("wall-a".to_string(), rect(x - 0.05, 0.0, x + 0.05, y0)),
        ("wall-b".to_string(), rect(x - 0.05, y0 + door, x + 0.05, h)),
    ];
    // Discs the obstacles keep clear of: the wall's line and the doorway's approach.
    let mut keep: Vec<(Point2, Real)> = vec![(Point2::new(x, y0 + 0.5 * door), 1.0)];
    let mut tries = 0;
    while obstacles.len() < spec.obstacles + 2 && tries < 10_000 {
        tries += 1;
        let c = Point2::new(rng.uniform(0.4, w - 0.4), rng.uniform(0.4, h - 0.4));
        let size = rng.uniform(0.2, 0.9);
        if (c.x - x).abs() < 0.5 * size + 0.3 {
            continue;
        }
        if !keep
            .iter()
            .all(|&(k, r)| (k - c).norm() > 0.5 * size + r + 0.3)
        {
            continue;
        }
        let turn = rng.uniform(0.0, std::f64::consts::TAU);
        let corners: Vec<(Real, Real)> = match rng.next_u64() % 3 {
            0 => {
                let (a, b) = (0.5 * size, 0.5 * size * rng.uniform(0.3, 1.0));
                vec![(-a, -b), (a, -b), (a, b), (-a, b)]
            }
            1 => (0..3)
                .map(|k| {
                    let t = k as Real * std::f64::consts::TAU / 3.0 + rng.uniform(-0.3, 0.3);
                    (0.5 * size * t.cos(), 0.5 * size * t.sin())
                })
                .collect(),
            _ => {
                let sides = 5 + (rng.next_u64() % 4) as usize;
                (0..sides)
                    .map(|k| {
                        let t = k as Real * std::f64::consts::TAU / sides as Real;
                        (0.5 * size * t.cos(), 0.5 * size * t.sin())
                    })
                    .collect()
            }
        };
        let (s, co) = turn.sin_cos();
        let points = corners
            .iter()
            .map(|&(px, py)| Point2::new(c.x + co * px - s * py, c.y + s * px + co * py))
            .collect();
        if let Ok(poly) = Polygon::new_validated(points) {
            keep.push((c, 0.5 * size));
            obstacles.push((format!("o{}", obstacles.len() - 2), poly));
        }
    }
    WorkspaceMap {
        bounds: rect(0.0, 0.0, w, h),
        obstacles,
    }
}

/// A `columns × rows` grid of squares of side 0.4 m on a 1 m pitch (square `(i, j)` spans
/// `[i + 0.3, i + 0.7] × [j + 0.3, j + 0.7]`, id `s<j>-<i>`) in the bounds
/// `[0, columns] × [0, rows]`: `4 · columns · rows` obstacle vertices, all of them
/// visibility-graph nodes (90 × 90 gives the 32,400-vertex map of issue #19).
pub fn square_grid(columns: usize, rows: usize) -> WorkspaceMap {
    let obstacles = (0..rows)
        .flat_map(|j| {
            (0..columns).map(move |i| {
                let (x, y) = (i as Real + 0.3, j as Real + 0.3);
                let square = Polygon::rectangle(x, y, x + 0.4, y + 0.4).expect("a valid square");
                (format!("s{j}-{i}"), square)
            })
        })
        .collect();
    WorkspaceMap {
        bounds: Polygon::rectangle(0.0, 0.0, columns as Real, rows as Real)
            .expect("a valid rectangle"),
        obstacles,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ConfigSpace, Footprint};

    #[test]
    fn rooms_are_reproducible_and_plannable_through_the_doorway() {
        let spec = RoomSpec::default();
        let a = room(&mut Rng(7), &spec);
        let b = room(&mut Rng(7), &spec);
        assert_eq!(a, b);
        assert_eq!(a.obstacles.len(), spec.obstacles + 2);
        // A disc robot of 0.2 m passes a doorway of at least 0.6 m (0.4 m grown away).
        let cs = ConfigSpace::build(&a, &Footprint::disc(0.2)).unwrap();
        let wall = a.obstacles[0].1.vertices()[0].x + 0.05;
        let left = Point2::new(0.3, 0.3);
        let right = Point2::new(spec.width - 0.3, spec.depth - 0.3);
        assert!(wall > 0.3 && wall < spec.width - 0.3);
        if cs.is_free(left) && cs.is_free(right) {
            let out = cs.plan(left, right, crate::Algorithm::AStar).unwrap();
            assert!(matches!(out, crate::PlanOutcome::Found { .. }), "{out:?}");
        }
    }

    #[test]
    fn a_square_grid_has_four_nodes_per_square() {
        let map = square_grid(3, 2);
        assert_eq!(map.obstacles.len(), 6);
        assert_eq!(map.obstacles[4].0, "s1-1");
        let cs = ConfigSpace::build(&map, &Footprint::point()).unwrap();
        assert_eq!(cs.stats().nodes, 24);
        let out = cs
            .plan(
                Point2::new(0.1, 0.1),
                Point2::new(2.9, 1.9),
                crate::Algorithm::AStar,
            )
            .unwrap();
        assert!(matches!(out, crate::PlanOutcome::Found { .. }), "{out:?}");
    }
}
