//! A mission's local layer (issue #24 item 5): obstacles the robot's range sensors found
//! that its map lacks, kept over the mission's map for its re-plans and for the pilot's
//! guard, never written to the stored map. Why each echo becomes a block of a fixed depth:
//! docs/planner.md, "Sensed obstacles".

use rumbo_geometry::minkowski::convex_hull_exact;
use rumbo_math::Point2;
use rumbo_proto::common::v1 as common;

/// How far behind the echoes (seen from the robot) a sensed obstacle is taken to reach (m):
/// the sonar sees only the face towards it; 0.3 m covers a box of that size.
pub const DEPTH: f64 = 0.3;

/// How far to each side of its line of sight an echo is taken to reach (m): a sonar's arc
/// is narrower than the face it echoes from when the robot is near, and the robot's next
/// path passes the sides.
pub const SIDE: f64 = 0.15;

/// The most sensed obstacles one mission keeps.
pub const MAX_OBSTACLES: usize = 16;

/// The obstacles sensed so far, as map obstacles (`sensed-1`, `sensed-2`, …).
#[derive(Debug, Clone, Default)]
pub struct LocalLayer {
    obstacles: Vec<common::Obstacle>,
}

impl LocalLayer {
    /// Whether nothing was sensed yet.
    pub fn is_empty(&self) -> bool {
        self.obstacles.is_empty()
    }

    /// The obstacles sensed so far.
    pub fn obstacles(&self) -> &[common::Obstacle] {
        &self.obstacles
    }

    /// Adds the obstacle behind `echoes` as seen from `robot`: the convex hull of the
    /// echoes widened `SIDE` across their line of sight and pushed `DEPTH` along it.
    /// Returns its polygon, or `None` without a finite echo apart from the robot, or once
    /// the layer holds [`MAX_OBSTACLES`].
    pub fn add(&mut self, echoes: &[Point2], robot: Point2) -> Option<Vec<Point2>> {
        if self.obstacles.len() >= MAX_OBSTACLES {
            return None;
        }
        let mut points = Vec::with_capacity(6 * echoes.len());
        for &q in echoes {
            let away = q - robot;
            let norm = away.norm();
            if !(norm.is_finite() && norm > 0.0) {
                continue;
            }
            let along = away / norm;
            let side = rumbo_math::Vec2::new(-along.y, along.x);
            for s in [-SIDE, 0.0, SIDE] {
                points.push(q + side * s);
                points.push(q + side * s + along * DEPTH);
            }
        }
        let hull = convex_hull_exact(points);
        if hull.len() < 3 {
            return None;
        }
        let id = format!("sensed-{}", self.obstacles.len() + 1);
        self.obstacles.push(common::Obstacle {
            id,
            polygon: Some(common::Polygon {
                points: hull
                    .iter()
                    .map(|p| common::Vec2 { x: p.x, y: p.y })
                    .collect(),
            }),
        });
        Some(hull)
    }

    /// Forgets every sensed obstacle but the latest.
    pub fn keep_latest(&mut self) {
        let n = self.obstacles.len();
        self.obstacles.drain(..n.saturating_sub(1));
    }

    /// `map` with the sensed obstacles added.
    pub fn over(&self, map: &common::Map) -> common::Map {
        let mut map = map.clone();
        map.obstacles.extend(self.obstacles.iter().cloned());
        map
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn echoes_on_a_face_become_a_block_behind_it() {
        let mut layer = LocalLayer::default();
        assert!(layer.is_empty());
        // A face x = 1.5 from y = -0.1 to 0.1, seen from the origin.
        let echoes: Vec<Point2> = (0..5)
            .map(|k| Point2::new(1.5, -0.1 + 0.05 * f64::from(k)))
            .collect();
        let hull = layer.add(&echoes, Point2::origin()).unwrap();
        // Its corners: the edge echoes moved SIDE across their lines of sight, and those
        // pushed DEPTH along them; the block is symmetric about the x axis.
        let edge = Point2::new(1.5, 0.1);
        let along = edge.coords.normalize();
        let side = rumbo_math::Vec2::new(-0.1, 1.5).normalize();
        for corner in [edge + side * SIDE, edge + side * SIDE + along * DEPTH] {
            assert!(
                hull.iter().any(|p| (p - corner).norm() < 1e-12),
                "{corner:?} in {hull:?}"
            );
        }
        let mirrored = |p: &Point2| Point2::new(p.x, -p.y);
        assert!(
            hull.iter()
                .all(|p| hull.iter().any(|q| (mirrored(p) - q).norm() < 1e-12))
        );
        let map = common::Map {
            id: "m".into(),
            ..Default::default()
        };
        let over = layer.over(&map);
        assert_eq!(over.obstacles.len(), 1);
        assert_eq!(over.obstacles[0].id, "sensed-1");
        assert_eq!(
            over.obstacles[0].polygon.as_ref().unwrap().points.len(),
            hull.len()
        );
        // A single echo: a rectangle SIDE to each side and DEPTH deep.
        let one = layer
            .add(&[Point2::new(3.0, 0.0)], Point2::origin())
            .unwrap();
        assert_eq!(one.len(), 4, "{one:?}");
        assert!(
            one.iter()
                .all(|p| p.y.abs() == SIDE && (p.x == 3.0 || p.x == 3.0 + DEPTH)),
            "{one:?}"
        );
        assert!(layer.add(&[Point2::origin()], Point2::origin()).is_none());
        assert_eq!(layer.obstacles().len(), 2);
        for k in 2..MAX_OBSTACLES {
            let at = Point2::new(3.0, 2.0 * k as f64);
            assert!(layer.add(&[at], Point2::origin()).is_some());
        }
        assert!(
            layer
                .add(&[Point2::new(9.0, 0.0)], Point2::origin())
                .is_none(),
            "full"
        );
    }
}
