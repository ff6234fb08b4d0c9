//! Map files on disk, in two JSON formats, and the command-line shapes (points,
//! footprints) that go with them.
//!
//! The benchmark format (`scenarios/maps/*.json`):
//! `{"bounds": [xmin, ymin, xmax, ymax], "obstacles": [[[x, y], ...], ...], "start": [x, y], "goal": [x, y]}`.
//!
//! The rumbo map format (what `rumbo maps get --json` prints):
//! `{"id": "lab", "bounds": [[x, y], ...], "obstacles": [{"id": "table", "points": [[x, y], ...]}, ...]}`,
//! optionally with `"start"` and `"goal"` too. Coordinates in metres, `map` frame.
//!
//! And ROS map_server occupancy grids: a `.yaml` (or `.yml`) file beside its PGM or PNG
//! image, imported into polygons here, client-side, by `rumbo-gridmap` with the options of
//! [`GridArgs`] (docs/rosmap.md); [`MapFile::write_grid`] writes one back.

use std::path::Path;

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use rumbo_gridmap::{ImportOptions, PolygonMap, Unknown};
use rumbo_math::Point2;
use rumbo_proto::common::v1 as common;
use serde_json::{Value, json};

/// A point (m).
pub(crate) type Xy = (f64, f64);

/// A map read from a file.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MapFile {
    /// The id in the file (rumbo format), if any.
    pub id: Option<String>,
    /// The workspace boundary polygon.
    pub bounds: Vec<Xy>,
    /// Obstacles: id (may be empty: the planner names it) and outline.
    pub obstacles: Vec<(String, Vec<Xy>)>,
    /// Start in the file, if any.
    pub start: Option<Xy>,
    /// Goal in the file, if any.
    pub goal: Option<Xy>,
}

fn number(v: &Value, what: &str) -> anyhow::Result<f64> {
    let x = v
        .as_f64()
        .with_context(|| format!("{what}: expected a number, found {v}"))?;
    anyhow::ensure!(x.is_finite(), "{what}: {x} is not finite");
    Ok(x)
}

fn point(v: &Value, what: &str) -> anyhow::Result<Xy> {
    match v.as_array().map(Vec::as_slice) {
        Some([x, y]) => Ok((number(x, what)?, number(y, what)?)),
        _ => bail!("{what}: expected [x, y], found {v}"),
    }
}

fn points(v: &Value, what: &str) -> anyhow::Result<Vec<Xy>> {
    let items = v
        .as_array()
        .with_context(|| format!("{what}: expected a list of [x, y], found {v}"))?;
    items
        .iter()
        .enumerate()
        .map(|(i, p)| point(p, &format!("{what}[{i}]")))
        .collect()
}

/// What unknown cells of an occupancy grid become (`--unknown`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum UnknownCells {
    /// Obstacles: the robot never plans through space nobody has seen.
    Occupied,
    /// Free space.
    Free,
}

/// How a map_server YAML map is imported (the flags of every command that reads a map).
#[derive(Debug, Clone, Args)]
#[command(next_help_heading = "Occupancy-grid maps (ROS map_server .yaml + PGM/PNG)")]
pub(crate) struct GridArgs {
    /// What unknown cells are.
    #[arg(long, value_enum, default_value_t = UnknownCells::Occupied)]
    unknown: UnknownCells,
    /// Outward simplification tolerance (m): obstacles grow by at most this, never shrink.
    /// Default: one cell. 0 keeps every traced corner.
    #[arg(long, value_name = "M")]
    simplify: Option<f64>,
    /// Drop obstacle specks smaller than this area (m²). Default 0: keep every cell (a
    /// pillar can be one cell).
    #[arg(long, value_name = "M2", default_value_t = 0.0)]
    min_area: f64,
    /// Fill enclosed free pockets smaller than this area (m²).
    #[arg(long, value_name = "M2", default_value_t = rumbo_gridmap::DEFAULT_MIN_HOLE_AREA)]
    min_hole_area: f64,
    /// Refuse images of more cells than this.
    #[arg(long, value_name = "CELLS", default_value_t = rumbo_gridmap::DEFAULT_MAX_CELLS)]
    max_cells: usize,
}

impl GridArgs {
    /// The import options.
    pub(crate) fn options(&self) -> ImportOptions {
        ImportOptions {
            unknown: match self.unknown {
                UnknownCells::Occupied => Unknown::Occupied,
                UnknownCells::Free => Unknown::Free,
            },
            simplify: self.simplify,
            min_obstacle_area: self.min_area,
            min_hole_area: self.min_hole_area,
            max_cells: self.max_cells,
        }
    }
}

/// The option flag of an import error's key, for the message.
fn flag_of(key: &str) -> Option<&'static str> {
    match key {
        "simplify" => Some("--simplify"),
        "min_obstacle_area" => Some("--min-area"),
        "min_hole_area" => Some("--min-hole-area"),
        _ => None,
    }
}

/// Whether `path` names a map_server YAML file (by its extension).
pub(crate) fn is_yaml(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("yaml") || e.eq_ignore_ascii_case("yml"))
}

impl MapFile {
    /// Reads a map file from `path`: JSON (either format), or a `.yaml` map imported with
    /// `grid`'s options (what the import did goes to standard error).
    pub(crate) fn load(path: &Path, grid: &GridArgs) -> anyhow::Result<MapFile> {
        if is_yaml(path) {
            return MapFile::import(path, &grid.options());
        }
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read the map file {}", path.display()))?;
        MapFile::parse(&text).with_context(|| format!("map file {}", path.display()))
    }

    /// Imports the map_server map `path` (module doc).
    fn import(path: &Path, options: &ImportOptions) -> anyhow::Result<MapFile> {
        let (grid, imported) = rumbo_gridmap::load(path, options).map_err(|e| match &e {
            rumbo_gridmap::GridMapError::Value { key, value, reason } if flag_of(key).is_some() => {
                anyhow::anyhow!("{} {value}: {reason}", flag_of(key).unwrap_or_default())
            }
            _ => anyhow::anyhow!("map file {}: {e}", path.display()),
        })?;
        let s = &imported.stats;
        eprintln!(
            "rumbo: {}: {} × {} cells at {} m ({} occupied, {} unknown) → {} obstacles, {} vertices (traced {}; outward within {} m)",
            path.display(),
            grid.width(),
            grid.height(),
            grid.resolution(),
            s.occupied,
            s.unknown,
            imported.map.obstacles.len(),
            s.vertices,
            s.trace.vertices,
            s.tolerance,
        );
        let xy = |p: &Point2| (p.x, p.y);
        Ok(MapFile {
            id: None,
            bounds: imported.map.bounds.iter().map(xy).collect(),
            obstacles: imported
                .map
                .obstacles
                .iter()
                .map(|(id, points)| (id.clone(), points.iter().map(xy).collect()))
                .collect(),
            start: None,
            goal: None,
        })
    }

    /// The map as `rumbo-gridmap`'s polygon map.
    pub(crate) fn to_polygon_map(&self) -> PolygonMap {
        let p = |&(x, y): &Xy| Point2::new(x, y);
        PolygonMap {
            bounds: self.bounds.iter().map(p).collect(),
            obstacles: self
                .obstacles
                .iter()
                .enumerate()
                .map(|(k, (id, points))| {
                    let id = if id.is_empty() {
                        format!("obstacle-{k}")
                    } else {
                        id.clone()
                    };
                    (id, points.iter().map(p).collect())
                })
                .collect(),
        }
    }

    /// Rasterizes the map at `resolution` (m) and writes it as a map_server map: the YAML
    /// at `out` and a PGM beside it. Returns the grid's size and the image's path.
    pub(crate) fn write_grid(
        &self,
        out: &Path,
        resolution: f64,
        max_cells: usize,
    ) -> anyhow::Result<((usize, usize), std::path::PathBuf)> {
        anyhow::ensure!(
            is_yaml(out),
            "--out {}: a map_server map is written as NAME.yaml (and NAME.pgm beside it)",
            out.display()
        );
        let grid = rumbo_gridmap::rasterize(&self.to_polygon_map(), resolution, max_cells)
            .map_err(|e| match &e {
                rumbo_gridmap::GridMapError::Value { key, value, reason }
                    if key == "resolution" =>
                {
                    anyhow::anyhow!("--resolution {value}: {reason}")
                }
                _ => anyhow::anyhow!("{e}"),
            })?;
        let image = rumbo_gridmap::write_map(&grid, out)?;
        Ok(((grid.width(), grid.height()), image))
    }

    /// Parses either format.
    pub(crate) fn parse(text: &str) -> anyhow::Result<MapFile> {
        let json: Value = serde_json::from_str(text).context("not valid JSON")?;
        let object = json
            .as_object()
            .context("expected a JSON object with \"bounds\" and \"obstacles\"")?;
        let bounds_value = object.get("bounds").context("no \"bounds\"")?;
        let bounds = match bounds_value.as_array() {
            // [xmin, ymin, xmax, ymax]
            Some(b) if b.len() == 4 && b.iter().all(Value::is_number) => {
                let [xmin, ymin, xmax, ymax] = [0, 1, 2, 3].map(|i| number(&b[i], "bounds"));
                let (xmin, ymin, xmax, ymax) = (xmin?, ymin?, xmax?, ymax?);
                anyhow::ensure!(
                    xmin < xmax && ymin < ymax,
                    "bounds: [xmin, ymin, xmax, ymax] = {bounds_value} is empty"
                );
                vec![(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)]
            }
            _ => points(bounds_value, "bounds")?,
        };
        let mut obstacles = Vec::new();
        if let Some(list) = object.get("obstacles") {
            let list = list
                .as_array()
                .with_context(|| format!("obstacles: expected a list, found {list}"))?;
            for (i, o) in list.iter().enumerate() {
                let what = format!("obstacles[{i}]");
                if let Some(fields) = o.as_object() {
                    let id = match fields.get("id") {
                        None => String::new(),
                        Some(id) => id
                            .as_str()
                            .with_context(|| format!("{what}.id: expected a string, found {id}"))?
                            .to_owned(),
                    };
                    let outline = fields
                        .get("points")
                        .with_context(|| format!("{what}: no \"points\""))?;
                    obstacles.push((id, points(outline, &format!("{what}.points"))?));
                } else {
                    obstacles.push((String::new(), points(o, &what)?));
                }
            }
        }
        let id = match object.get("id") {
            None | Some(Value::Null) => None,
            Some(id) => Some(
                id.as_str()
                    .with_context(|| format!("id: expected a string, found {id}"))?
                    .to_owned(),
            ),
        };
        let start = object.get("start").map(|v| point(v, "start")).transpose()?;
        let goal = object.get("goal").map(|v| point(v, "goal")).transpose()?;
        Ok(MapFile {
            id,
            bounds,
            obstacles,
            start,
            goal,
        })
    }

    /// The contract's `Map` under `id`.
    pub(crate) fn to_proto(&self, id: &str) -> common::Map {
        common::Map {
            id: id.to_owned(),
            bounds: Some(polygon(&self.bounds)),
            obstacles: self
                .obstacles
                .iter()
                .map(|(oid, outline)| common::Obstacle {
                    id: oid.clone(),
                    polygon: Some(polygon(outline)),
                })
                .collect(),
        }
    }

    /// Back from the contract's `Map` (no start or goal).
    pub(crate) fn from_proto(map: &common::Map) -> MapFile {
        MapFile {
            id: Some(map.id.clone()),
            bounds: map.bounds.as_ref().map(xys).unwrap_or_default(),
            obstacles: map
                .obstacles
                .iter()
                .map(|o| {
                    (
                        o.id.clone(),
                        o.polygon.as_ref().map(xys).unwrap_or_default(),
                    )
                })
                .collect(),
            start: None,
            goal: None,
        }
    }

    /// The rumbo map format, as JSON.
    pub(crate) fn to_json(&self) -> Value {
        let pts = |p: &[Xy]| p.iter().map(|&(x, y)| json!([x, y])).collect::<Vec<_>>();
        let mut out = json!({
            "id": self.id,
            "bounds": pts(&self.bounds),
            "obstacles": self.obstacles.iter().map(|(id, outline)| json!({"id": id, "points": pts(outline)})).collect::<Vec<_>>(),
        });
        if let Some((x, y)) = self.start {
            out["start"] = json!([x, y]);
        }
        if let Some((x, y)) = self.goal {
            out["goal"] = json!([x, y]);
        }
        out
    }
}

/// A contract polygon from points.
pub(crate) fn polygon(points: &[Xy]) -> common::Polygon {
    common::Polygon {
        points: points.iter().map(|&(x, y)| common::Vec2 { x, y }).collect(),
    }
}

/// Points of a contract polygon.
pub(crate) fn xys(polygon: &common::Polygon) -> Vec<Xy> {
    polygon.points.iter().map(|p| (p.x, p.y)).collect()
}

/// Parses `X,Y` (m).
pub(crate) fn parse_point(text: &str) -> Result<Xy, String> {
    parse_numbers::<2>(text, "X,Y", "1.2,0").map(|[x, y]| (x, y))
}

/// `N` finite numbers separated by commas, named `names` (e.g. `X,Y,THETA`) in errors,
/// with `example`.
pub(crate) fn parse_numbers<const N: usize>(
    text: &str,
    names: &str,
    example: &str,
) -> Result<[f64; N], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!(
            "expected {names} ({N} numbers, e.g. {example}), found {text:?}"
        ));
    }
    let mut values = [0.0_f64; N];
    for (v, s) in values.iter_mut().zip(parts) {
        *v = s
            .parse()
            .map_err(|_| format!("{s:?} is not a number (expected {names}, e.g. {example})"))?;
        if !v.is_finite() {
            return Err(format!("{s:?} is not finite"));
        }
    }
    Ok(values)
}

/// The robot's shape for planning, from `--footprint`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Shape {
    /// A disc of this radius (m); 0 is a point robot.
    Radius(f64),
    /// A convex polygon in the robot frame (m).
    Polygon(Vec<Xy>),
}

impl Shape {
    /// The contract's footprint with `margin`.
    pub(crate) fn to_proto(&self, margin: f64) -> common::Footprint {
        let shape = match self {
            Shape::Radius(r) => common::footprint::Shape::Radius(*r),
            Shape::Polygon(points) => common::footprint::Shape::Polygon(polygon(points)),
        };
        common::Footprint {
            shape: Some(shape),
            margin,
        }
    }

    /// As JSON: `{"radius": r}` or `{"polygon": [[x, y], ...]}`.
    pub(crate) fn to_json(&self) -> Value {
        match self {
            Shape::Radius(r) => json!({ "radius": r }),
            Shape::Polygon(points) => {
                json!({ "polygon": points.iter().map(|&(x, y)| json!([x, y])).collect::<Vec<_>>() })
            }
        }
    }
}

const FOOTPRINT_FORMS: &str =
    "expected radius:R, square:H (half-side) or polygon:x1,y1;x2,y2;x3,y3 (metres)";

/// Parses `radius:R`, `square:H` or `polygon:x1,y1;x2,y2;...`.
pub(crate) fn parse_footprint(text: &str) -> Result<Shape, String> {
    let (kind, value) = text
        .split_once(':')
        .ok_or_else(|| format!("{text:?}: {FOOTPRINT_FORMS}"))?;
    let length = |what: &str| -> Result<f64, String> {
        let v: f64 = value.trim().parse().map_err(|_| {
            format!("{text:?}: {what} {value:?} is not a number; {FOOTPRINT_FORMS}")
        })?;
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(format!("{text:?}: {what} must be a finite number >= 0"))
        }
    };
    match kind.trim() {
        "radius" => Ok(Shape::Radius(length("radius")?)),
        "square" => {
            let h = length("half-side")?;
            if h <= 0.0 {
                return Err(format!("{text:?}: the half-side must be > 0"));
            }
            Ok(Shape::Polygon(vec![(-h, -h), (h, -h), (h, h), (-h, h)]))
        }
        "polygon" => {
            let points = value
                .split(';')
                .filter(|p| !p.trim().is_empty())
                .map(parse_point)
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| format!("{text:?}: {e}"))?;
            if points.len() < 3 {
                return Err(format!(
                    "{text:?}: a polygon needs at least 3 vertices, found {}",
                    points.len()
                ));
            }
            Ok(Shape::Polygon(points))
        }
        other => Err(format!(
            "{text:?}: unknown shape {other:?}; {FOOTPRINT_FORMS}"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_benchmark_format() {
        let map = MapFile::parse(
            r#"{"bounds":[-2,-2,2,2],"obstacles":[[[0,0],[1,0],[0,1]]],"start":[1.2,0],"goal":[-1,0]}"#,
        )
        .unwrap();
        assert_eq!(
            map.bounds,
            vec![(-2.0, -2.0), (2.0, -2.0), (2.0, 2.0), (-2.0, 2.0)]
        );
        assert_eq!(map.obstacles.len(), 1);
        assert_eq!(map.obstacles[0].0, "");
        assert_eq!(map.start, Some((1.2, 0.0)));
        assert_eq!(map.goal, Some((-1.0, 0.0)));
        assert_eq!(map.id, None);
    }

    #[test]
    fn reads_the_rumbo_format_and_writes_it_back() {
        let text = r#"{"id":"lab","bounds":[[0,0],[4,0],[4,3],[0,3]],"obstacles":[{"id":"table","points":[[1,1],[2,1],[2,2]]}]}"#;
        let map = MapFile::parse(text).unwrap();
        assert_eq!(map.id.as_deref(), Some("lab"));
        assert_eq!(map.obstacles[0].0, "table");
        let again = MapFile::parse(&map.to_json().to_string()).unwrap();
        assert_eq!(again, map);
    }

    #[test]
    fn names_what_is_wrong() {
        let err = MapFile::parse(r#"{"bounds":[0,0,1],"obstacles":[]}"#).unwrap_err();
        assert!(format!("{err:#}").contains("bounds"), "{err:#}");
        let err =
            MapFile::parse(r#"{"bounds":[0,0,1,1],"obstacles":[[[0,0],[1,"a"]]]}"#).unwrap_err();
        assert!(format!("{err:#}").contains("obstacles[0][1]"), "{err:#}");
    }

    #[test]
    fn footprints() {
        assert_eq!(parse_footprint("radius:0.2"), Ok(Shape::Radius(0.2)));
        assert_eq!(
            parse_footprint("square:0.18"),
            Ok(Shape::Polygon(vec![
                (-0.18, -0.18),
                (0.18, -0.18),
                (0.18, 0.18),
                (-0.18, 0.18)
            ]))
        );
        assert_eq!(
            parse_footprint("polygon:0.2,0;-0.1,0.1;-0.1,-0.1"),
            Ok(Shape::Polygon(vec![(0.2, 0.0), (-0.1, 0.1), (-0.1, -0.1)]))
        );
        for bad in [
            "circle:1",
            "radius:-1",
            "radius:x",
            "square:0",
            "polygon:0,0;1,1",
            "0.2",
        ] {
            assert!(parse_footprint(bad).is_err(), "{bad} accepted");
        }
    }

    #[test]
    fn yaml_maps_are_imported() {
        assert!(is_yaml(Path::new("office.yaml")) && is_yaml(Path::new("a/b.YML")));
        assert!(!is_yaml(Path::new("office.json")) && !is_yaml(Path::new("yaml")));
        let depot =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/maps/ros/depot.yaml");
        let grid = GridArgs {
            unknown: UnknownCells::Occupied,
            simplify: None,
            min_area: 0.0,
            min_hole_area: rumbo_gridmap::DEFAULT_MIN_HOLE_AREA,
            max_cells: rumbo_gridmap::DEFAULT_MAX_CELLS,
        };
        let map = MapFile::load(&depot, &grid).unwrap();
        assert_eq!(map.bounds.len(), 4);
        assert!(map.obstacles.len() > 100);
        assert!(
            map.obstacles
                .iter()
                .all(|(id, p)| id.starts_with("obstacle-") && p.len() >= 4)
        );
        assert_eq!((map.id.clone(), map.start, map.goal), (None, None, None));
        let bad = GridArgs {
            simplify: Some(-1.0),
            ..grid
        };
        let err = MapFile::load(&depot, &bad).unwrap_err();
        assert_eq!(
            format!("{err:#}"),
            "--simplify -1: must be a finite distance >= 0 (m)"
        );
    }

    #[test]
    fn command_line_points() {
        assert_eq!(parse_point("-1, 0.5"), Ok((-1.0, 0.5)));
        assert!(parse_point("1").is_err());
        assert!(parse_point("1,NaN").is_err());
    }
}
