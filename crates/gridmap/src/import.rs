//! Occupancy grid → polygon map: which cells are obstacles, then tracing
//! ([`crate::trace`]), outward simplification ([`crate::simplify`]) and the grid frame → map
//! frame transform (resolution, origin, yaw). The bounds are the grid's rectangle.

use std::path::Path;
use std::time::{Duration, Instant};

use rumbo_geometry::{Polygon, PolygonError, WorkspaceMap};
use rumbo_math::Point2;

use crate::error::GridMapError;
use crate::grid::{Cell, DEFAULT_MAX_CELLS, OccupancyGrid};
use crate::simplify::simplify_outward;
use crate::trace::{Ring, TraceStats, trace};
use crate::yaml::MapYaml;

/// What unknown cells become.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Unknown {
    /// Obstacles (the default: a robot never plans through space nobody has seen).
    #[default]
    Occupied,
    /// Free space.
    Free,
}

/// How a grid becomes a polygon map. `Default` gives the documented defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImportOptions {
    /// What unknown cells are. Default [`Unknown::Occupied`].
    pub unknown: Unknown,
    /// The outward simplification tolerance (m): no point of an obstacle lies farther than
    /// this beyond the traced cell boundary. `None` (the default): one cell. 0 keeps every
    /// traced corner.
    pub simplify: Option<f64>,
    /// Obstacle components of less area than this (m²) are dropped as specks. Default 0:
    /// nothing is dropped (a pillar of a lidar map is often one or two cells).
    pub min_obstacle_area: f64,
    /// Enclosed free regions of less area than this (m²) are filled. Default
    /// [`DEFAULT_MIN_HOLE_AREA`]: pockets no robot fits in, each of which would otherwise
    /// cost a cut and its vertices.
    pub min_hole_area: f64,
    /// The largest image accepted (cells). Default [`DEFAULT_MAX_CELLS`].
    pub max_cells: usize,
}

/// The default [`ImportOptions::min_hole_area`]: 0.01 m², a 10 cm square (4 cells at
/// 0.05 m).
pub const DEFAULT_MIN_HOLE_AREA: f64 = 0.01;

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions {
            unknown: Unknown::Occupied,
            simplify: None,
            min_obstacle_area: 0.0,
            min_hole_area: DEFAULT_MIN_HOLE_AREA,
            max_cells: DEFAULT_MAX_CELLS,
        }
    }
}

/// A polygon map before the edge's validation: the shape of rumbo's map files and of
/// `rumbo.common.v1.Map` (bounds convex, obstacles simple, counter-clockwise, map frame, m).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PolygonMap {
    /// The workspace boundary, counter-clockwise.
    pub bounds: Vec<Point2>,
    /// Obstacles: id and outline.
    pub obstacles: Vec<(String, Vec<Point2>)>,
}

impl PolygonMap {
    /// Validates every polygon ([`Polygon::new_validated`], O(n²) each) into the
    /// planner's model. The error carries the obstacle's index (`None` for the bounds).
    pub fn to_workspace_map(&self) -> Result<WorkspaceMap, (Option<usize>, PolygonError)> {
        let bounds = Polygon::new_convex(self.bounds.clone()).map_err(|e| (None, e))?;
        let obstacles = self
            .obstacles
            .iter()
            .enumerate()
            .map(|(k, (id, points))| {
                Polygon::new_validated(points.clone())
                    .map(|p| (id.clone(), p))
                    .map_err(|e| (Some(k), e))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(WorkspaceMap { bounds, obstacles })
    }

    /// Total vertices of the obstacles.
    pub fn vertex_count(&self) -> usize {
        self.obstacles.iter().map(|(_, p)| p.len()).sum()
    }
}

/// What an import did, for reports and checks.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImportStats {
    /// Cells of the grid.
    pub cells: usize,
    /// Occupied cells.
    pub occupied: usize,
    /// Unknown cells.
    pub unknown: usize,
    /// What the tracing did (pinches, specks, holes, cuts, pieces, traced vertices).
    pub trace: TraceStats,
    /// Obstacle vertices after simplification.
    pub vertices: usize,
    /// The simplification tolerance used (m).
    pub tolerance: f64,
    /// The largest distance of a skipped vertex from its chord (m): no point of a
    /// simplified obstacle lies farther than this beyond its traced boundary.
    pub max_offset: f64,
    /// How far an added cell (pinch or pocket fill) reaches from the required cells (m):
    /// [`TraceStats::fill_depth`] cell sides.
    pub fill_offset: f64,
    /// Time spent tracing (classification, pinches, labels, cuts, rings).
    pub trace_time: Duration,
    /// Time spent simplifying and transforming.
    pub simplify_time: Duration,
}

impl ImportStats {
    /// The largest outward offset, bounded: no point of any obstacle lies farther than
    /// this from a required cell (m). The simplification's deviation plus the fills'
    /// reach (a point of a chord is that close to the traced boundary, whose cells are
    /// that close to required ones).
    pub fn offset_bound(&self) -> f64 {
        self.max_offset + self.fill_offset
    }
}

/// An imported map.
#[derive(Debug, Clone)]
pub struct Imported {
    /// The polygon map (map frame).
    pub map: PolygonMap,
    /// The obstacles in the grid frame (cell corners), in the order of `map.obstacles`.
    pub rings: Vec<Ring>,
    /// `width × height` (`j * width + i`): the cells the obstacles must contain (obstacle
    /// cells not dropped as specks).
    pub required: Vec<bool>,
    /// Statistics.
    pub stats: ImportStats,
}

fn check_area(key: &str, v: f64) -> Result<f64, GridMapError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(GridMapError::value(
            key,
            v,
            "must be a finite area >= 0 (m²)",
        ))
    }
}

/// Cells of less area than `area` (m²) at `resolution`: the smallest whole number of
/// cells whose area reaches it.
fn cells_below(area: f64, resolution: f64) -> usize {
    let cells = area / (resolution * resolution);
    if cells <= 1.0 {
        // Nothing is smaller than one cell.
        if area > 0.0 { 1 } else { 0 }
    } else {
        // A component of k cells is dropped when k · r² < area.
        (cells - 1e-9).ceil().min(usize::MAX as f64 / 2.0) as usize
    }
}

/// Imports `grid` (module doc; docs/rosmap.md). Errors name the option that is wrong.
pub fn import(grid: &OccupancyGrid, options: &ImportOptions) -> Result<Imported, GridMapError> {
    let res = grid.resolution();
    let tolerance = match options.simplify {
        None => res,
        Some(t) if t.is_finite() && t >= 0.0 => t,
        Some(t) => {
            return Err(GridMapError::value(
                "simplify",
                t,
                "must be a finite distance >= 0 (m)",
            ));
        }
    };
    let min_speck = cells_below(
        check_area("min_obstacle_area", options.min_obstacle_area)?,
        res,
    );
    let min_hole = cells_below(check_area("min_hole_area", options.min_hole_area)?, res);
    let (w, h) = (grid.width(), grid.height());
    if w * h > options.max_cells {
        return Err(GridMapError::value(
            "image",
            format!("{w} × {h} cells"),
            format!("over the limit of {} cells", options.max_cells),
        ));
    }

    let started = Instant::now();
    let unknown_blocks = options.unknown == Unknown::Occupied;
    let mask: Vec<bool> = grid
        .cells()
        .iter()
        .map(|&c| c == Cell::Occupied || (unknown_blocks && c == Cell::Unknown))
        .collect();
    let traced = trace(&mask, w, h, min_speck, min_hole)?;
    let trace_time = started.elapsed();

    let started = Instant::now();
    let tol_cells = tolerance / res;
    let mut max_offset: f64 = 0.0;
    let mut rings = Vec::with_capacity(traced.rings.len());
    let mut obstacles = Vec::with_capacity(traced.rings.len());
    for (k, ring) in traced.rings.iter().enumerate() {
        let (simple, offset) = simplify_outward(ring, tol_cells);
        max_offset = max_offset.max(offset);
        obstacles.push((
            format!("obstacle-{k}"),
            simple
                .iter()
                .map(|p| grid.to_map(p[0] as f64, p[1] as f64))
                .collect(),
        ));
        rings.push(simple);
    }
    let (wf, hf) = (w as f64, h as f64);
    let bounds = vec![
        grid.to_map(0.0, 0.0),
        grid.to_map(wf, 0.0),
        grid.to_map(wf, hf),
        grid.to_map(0.0, hf),
    ];
    let simplify_time = started.elapsed();
    let vertices = rings.iter().map(Vec::len).sum();
    Ok(Imported {
        map: PolygonMap { bounds, obstacles },
        rings,
        required: traced.required,
        stats: ImportStats {
            cells: w * h,
            occupied: grid.count(Cell::Occupied),
            unknown: grid.count(Cell::Unknown),
            trace: traced.stats,
            vertices,
            tolerance,
            max_offset: max_offset * res,
            fill_offset: traced.stats.fill_depth as f64 * res,
            trace_time,
            simplify_time,
        },
    })
}

/// Reads a map_server YAML file and its image, and imports them.
pub fn load(
    yaml_path: &Path,
    options: &ImportOptions,
) -> Result<(OccupancyGrid, Imported), GridMapError> {
    let yaml = MapYaml::load(yaml_path)?;
    let grid = OccupancyGrid::from_yaml(&yaml, options.max_cells)?;
    let imported = import(&grid, options)?;
    Ok((grid, imported))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rumbo_math::Pose2;

    #[test]
    fn areas_to_cells() {
        assert_eq!(cells_below(0.0, 0.05), 0);
        assert_eq!(cells_below(0.001, 0.05), 1);
        // 0.0025 m² is one cell at 0.05 m: a one-cell speck is not below it.
        assert_eq!(cells_below(0.0025, 0.05), 1);
        assert_eq!(cells_below(0.01, 0.05), 4);
        assert_eq!(cells_below(0.011, 0.05), 5);
    }

    #[test]
    fn options_are_checked() {
        let g = OccupancyGrid::new(1, 1, 0.1, Pose2::default(), vec![Cell::Free]).unwrap();
        let bad = |o: ImportOptions| import(&g, &o).unwrap_err().key().map(str::to_owned);
        let d = ImportOptions::default();
        assert_eq!(
            bad(ImportOptions {
                simplify: Some(-1.0),
                ..d
            })
            .as_deref(),
            Some("simplify")
        );
        assert_eq!(
            bad(ImportOptions {
                min_obstacle_area: f64::NAN,
                ..d
            })
            .as_deref(),
            Some("min_obstacle_area")
        );
        assert_eq!(
            bad(ImportOptions {
                min_hole_area: -1.0,
                ..d
            })
            .as_deref(),
            Some("min_hole_area")
        );
        assert_eq!(
            bad(ImportOptions { max_cells: 0, ..d }).as_deref(),
            Some("image")
        );
    }

    #[test]
    fn a_rotated_box() {
        // 3 × 2 cells, the middle bottom one occupied, origin (1, 2) turned 90°.
        let mut cells = vec![Cell::Free; 6];
        cells[1] = Cell::Occupied;
        let g = OccupancyGrid::new(
            3,
            2,
            0.5,
            Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2),
            cells,
        )
        .unwrap();
        let m = import(&g, &ImportOptions::default()).unwrap();
        assert_eq!(m.rings, vec![vec![[1, 1], [1, 0], [2, 0], [2, 1]]]);
        let near = |p: Point2, x: f64, y: f64| (p.x - x).abs() < 1e-12 && (p.y - y).abs() < 1e-12;
        // Grid x runs along map y; grid y along map −x.
        let o = &m.map.obstacles[0].1;
        assert!(near(o[1], 1.0, 2.5), "{o:?}");
        assert!(near(m.map.bounds[2], 0.0, 3.5), "{:?}", m.map.bounds);
        let ws = m.map.to_workspace_map().unwrap();
        assert!((ws.obstacles[0].1.area() - 0.25).abs() < 1e-12);
    }
}
