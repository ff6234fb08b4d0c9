//! ROS `map_server` occupancy grids (a YAML file beside a PGM or PNG image) to rumbo polygon
//! maps and back (issue #23). Pure domain code: no transport types.
//!
//! * [`yaml`]: the YAML description, every bad value an error naming the key and the value.
//! * [`grid`]: the occupancy grid, read from the image as map_server reads it; PGM out.
//! * [`trace`]: obstacle cells to simple rings without holes (pinches undone, specks
//!   dropped, holes cut open along cell edges), counter-clockwise, on cell corners.
//! * [`simplify`]: outward simplification within a tolerance — an obstacle never shrinks.
//! * [`import`]: the whole import, [`ImportOptions`] with their defaults, into a
//!   [`PolygonMap`] (bounds: the grid's rectangle; map frame: resolution, origin and yaw).
//! * [`export`]: a polygon map rasterized conservatively and written as YAML + PGM.
//! * [`verify`]: exact checks (which cells a ring contains, simplicity).
//! * [`synth`]: a generated warehouse grid for benchmarks.
//!
//! The design and its reasons: docs/rosmap.md.
//!
//! ```no_run
//! use rumbo_gridmap::{ImportOptions, load};
//! let (grid, imported) = load("scenarios/maps/ros/depot.yaml".as_ref(), &ImportOptions::default()).unwrap();
//! println!("{} × {} cells → {} obstacles, {} vertices", grid.width(), grid.height(),
//!          imported.map.obstacles.len(), imported.stats.vertices);
//! ```

pub mod error;
pub mod export;
pub mod grid;
pub mod import;
pub mod simplify;
pub mod synth;
pub mod trace;
pub mod verify;
pub mod yaml;

pub use error::GridMapError;
pub use export::{rasterize, write_map};
pub use grid::{Cell, DEFAULT_MAX_CELLS, OccupancyGrid};
pub use import::{
    DEFAULT_MIN_HOLE_AREA, ImportOptions, ImportStats, Imported, PolygonMap, Unknown, import, load,
};
pub use yaml::{MapYaml, Mode};
