//! The benchmark maps (`scenarios/maps/*.json`, from the peer baseline: docs/benchmarks.md):
//! `{"bounds":[xmin,ymin,xmax,ymax], "obstacles":[[[x,y],...],...], "start":[x,y], "goal":[x,y]}`,
//! every obstacle convex and counter-clockwise, in the `map` frame (m).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use rumbo_geometry::{Polygon, WorkspaceMap};
use rumbo_math::Point2;
use rumbo_proto::common::v1 as common;
use serde::Deserialize;

/// The order of the table; other maps found in the folder follow by name.
pub(crate) const MAP_ORDER: [&str; 7] = [
    "thesis",
    "random_10",
    "random_50",
    "random_200",
    "random_1000",
    "maze_50",
    "maze_200",
];

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MapFile {
    bounds: [f64; 4],
    obstacles: Vec<Vec<[f64; 2]>>,
    start: [f64; 2],
    goal: [f64; 2],
}

/// One benchmark map with its start and goal.
#[derive(Debug, Clone)]
pub(crate) struct BenchMap {
    pub name: String,
    pub path: PathBuf,
    pub bounds: [f64; 4],
    pub obstacles: Vec<Vec<[f64; 2]>>,
    pub start: [f64; 2],
    pub goal: [f64; 2],
}

impl BenchMap {
    /// Reads `path`; the map is named after the file stem.
    pub(crate) fn load(path: &Path) -> Result<BenchMap> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let file: MapFile =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        let name = path
            .file_stem()
            .and_then(|s| s.to_str())
            .with_context(|| format!("{}: no usable file name", path.display()))?
            .to_owned();
        Ok(BenchMap {
            name,
            path: path.to_owned(),
            bounds: file.bounds,
            obstacles: file.obstacles,
            start: file.start,
            goal: file.goal,
        })
    }

    /// Number of obstacle vertices.
    pub(crate) fn vertices(&self) -> usize {
        self.obstacles.iter().map(Vec::len).sum()
    }

    pub(crate) fn start(&self) -> Point2 {
        Point2::new(self.start[0], self.start[1])
    }

    pub(crate) fn goal(&self) -> Point2 {
        Point2::new(self.goal[0], self.goal[1])
    }

    /// The map as the geometry crate takes it: validated polygons, obstacles named `o0`, `o1`, ….
    pub(crate) fn workspace(&self) -> Result<WorkspaceMap> {
        let [xmin, ymin, xmax, ymax] = self.bounds;
        let bounds = Polygon::rectangle(xmin, ymin, xmax, ymax)
            .map_err(|e| anyhow::anyhow!("{}: bounds: {e}", self.name))?;
        let obstacles = self
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let points = o.iter().map(|&[x, y]| Point2::new(x, y)).collect();
                Polygon::new_validated(points)
                    .map(|p| (format!("o{i}"), p))
                    .map_err(|e| anyhow::anyhow!("{}: obstacle {i}: {e}", self.name))
            })
            .collect::<Result<_>>()?;
        Ok(WorkspaceMap { bounds, obstacles })
    }

    /// The map as a contract message (bounds rectangle counter-clockwise, obstacles `o0`, `o1`, …),
    /// as `tests/harness/maps.rs` builds it.
    pub(crate) fn proto(&self) -> common::Map {
        let [xmin, ymin, xmax, ymax] = self.bounds;
        let v = |x, y| common::Vec2 { x, y };
        common::Map {
            id: self.name.clone(),
            bounds: Some(common::Polygon {
                points: vec![v(xmin, ymin), v(xmax, ymin), v(xmax, ymax), v(xmin, ymax)],
            }),
            obstacles: self
                .obstacles
                .iter()
                .enumerate()
                .map(|(i, o)| common::Obstacle {
                    id: format!("o{i}"),
                    polygon: Some(common::Polygon {
                        points: o.iter().map(|&[x, y]| v(x, y)).collect(),
                    }),
                })
                .collect(),
        }
    }

    pub(crate) fn proto_start(&self) -> common::Vec2 {
        common::Vec2 {
            x: self.start[0],
            y: self.start[1],
        }
    }

    pub(crate) fn proto_goal(&self) -> common::Vec2 {
        common::Vec2 {
            x: self.goal[0],
            y: self.goal[1],
        }
    }
}

/// The maps of `dir` (every `*.json` but `manifest.json`), in [`MAP_ORDER`] and then by
/// name; only those named in `only` when it is not empty.
pub(crate) fn discover(dir: &Path, only: &[String]) -> Result<Vec<BenchMap>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("listing {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|e| e == "json")
                && p.file_stem().is_some_and(|s| s != "manifest")
        })
        .collect();
    let rank = |p: &PathBuf| {
        let stem = p
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or_default()
            .to_owned();
        (
            MAP_ORDER
                .iter()
                .position(|&m| m == stem)
                .unwrap_or(MAP_ORDER.len()),
            stem,
        )
    };
    paths.sort_by_key(rank);
    let maps: Vec<BenchMap> = paths
        .iter()
        .map(|p| BenchMap::load(p))
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .filter(|m| only.is_empty() || only.contains(&m.name))
        .collect();
    if let Some(missing) = only.iter().find(|o| !maps.iter().any(|m| &m.name == *o)) {
        bail!("no map {missing:?} in {}", dir.display());
    }
    if maps.is_empty() {
        bail!("no maps in {}", dir.display());
    }
    Ok(maps)
}
