//! Geometry of rumbo's mission planner (thesis section 2.7): polygons, convex decomposition,
//! Minkowski sums (eq. 2.33, Algorithm 3), the visibility graph of the grown obstacles (figure
//! 2.6), Dijkstra and A* (Algorithms 1 and 2), and clearance; and the same shortest paths on a
//! navigation mesh of the free space without the visibility graph ([`NavMesh`], Polyanya's
//! interval search; docs/mesh.md). Pure domain code: positions in the map frame (m),
//! footprints in the robot frame; every combinatorial decision uses exact orientation
//! predicates ([`predicates`]). The mathematics: docs/geometry.md.
//!
//! ```
//! use rumbo_geometry::{Algorithm, ConfigSpace, Footprint, PlanOutcome, Polygon, WorkspaceMap};
//! use rumbo_math::Point2;
//! let tri = |v: [(f64, f64); 3]| Polygon::new_validated(v.iter().map(|&(x, y)| Point2::new(x, y)).collect()).unwrap();
//! let map = WorkspaceMap {
//!     bounds: Polygon::rectangle(-2.0, -2.0, 2.0, 2.0).unwrap(),
//!     obstacles: vec![
//!         ("a".into(), tri([(0.35, -0.3), (0.7, 0.05), (0.3, 0.25)])),
//!         ("b".into(), tri([(-0.55, -0.2), (-0.15, -0.25), (-0.35, 0.3)])),
//!     ],
//! };
//! let cs = ConfigSpace::build(&map, &Footprint::point()).unwrap();
//! let plan = cs.plan(Point2::new(1.2, 0.0), Point2::new(-1.0, 0.0), Algorithm::AStar).unwrap();
//! let PlanOutcome::Found { length, .. } = plan else { panic!() };
//! assert!((length - 2.2994373774267745).abs() < 1e-12);
//! ```

pub mod cancel;
pub mod config_space;
pub mod decompose;
pub mod index;
pub mod minkowski;
pub mod navmesh;
pub(crate) mod polyanya;
pub mod polygon;
pub mod predicates;
pub mod rooms;
pub mod search;
pub mod visibility;

pub use cancel::Cancel;
pub use config_space::{
    ConfigSpace, ConfigSpaceStats, Endpoint, FreeSpace, GeometryError, GrownObstacle, PlanOutcome,
    QueryError, WorkspaceMap,
};
pub use minkowski::{Footprint, FootprintError, FootprintShape};
pub use navmesh::{MeshError, NavMesh, NavMeshStats};
pub use polygon::{Polygon, PolygonError};
pub use search::Algorithm;

#[cfg(test)]
mod send_sync {
    fn assert_send_sync<T: Send + Sync>() {}
    #[test]
    fn config_space_is_send_and_sync() {
        assert_send_sync::<super::ConfigSpace>();
        assert_send_sync::<super::NavMesh>();
    }
}
