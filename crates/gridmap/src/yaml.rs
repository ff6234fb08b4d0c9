//! The map_server YAML description of an occupancy grid: `image`, `mode`, `resolution`,
//! `origin`, `negate`, `occupied_thresh`, `free_thresh` (docs/rosmap.md, "The format").
//! Every bad value is a [`GridMapError`] naming the key and the value.

use std::path::{Path, PathBuf};

use rumbo_math::Pose2;
use yaml_rust2::{Yaml, YamlLoader};

use crate::error::GridMapError;

/// How image values become occupancy (map_server's `mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// Occupied above `occupied_thresh`, free below `free_thresh`, unknown between (the
    /// default).
    #[default]
    Trinary,
    /// Like trinary, but a pixel that is not fully opaque is unknown and values between the
    /// thresholds are graded probabilities (here: unknown, since a polygon map has no grades).
    Scale,
    /// The pixel value is the occupancy in percent (0-100); above 100 is unknown. The
    /// thresholds then apply to value / 100.
    Raw,
}

impl Mode {
    /// The YAML spelling.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Trinary => "trinary",
            Mode::Scale => "scale",
            Mode::Raw => "raw",
        }
    }
}

/// The default `occupied_thresh` when the YAML has none (map_server's map_saver writes it).
pub const DEFAULT_OCCUPIED_THRESH: f64 = 0.65;
/// The default `free_thresh` when the YAML has none (Nav2's map_saver writes it).
pub const DEFAULT_FREE_THRESH: f64 = 0.25;

/// A parsed, checked map_server YAML description.
#[derive(Debug, Clone, PartialEq)]
pub struct MapYaml {
    /// The image file, resolved against the YAML file's directory when relative.
    pub image: PathBuf,
    /// The `image` value as written.
    pub image_as_written: String,
    /// How pixel values become occupancy.
    pub mode: Mode,
    /// Side of a cell (m), > 0.
    pub resolution: f64,
    /// The map-frame pose of the lower-left corner of the lower-left cell: x, y (m) and the
    /// yaw (rad) of the grid's axes.
    pub origin: Pose2,
    /// Whether white is occupied (`negate: 1`).
    pub negate: bool,
    /// Occupancy probability above which a cell is occupied, in [0, 1].
    pub occupied_thresh: f64,
    /// Occupancy probability below which a cell is free, in [0, 1], < `occupied_thresh`.
    pub free_thresh: f64,
}

fn show(v: &Yaml) -> String {
    match v {
        Yaml::Real(s) | Yaml::String(s) => s.clone(),
        Yaml::Integer(i) => i.to_string(),
        Yaml::Boolean(b) => b.to_string(),
        Yaml::Null => "null".into(),
        Yaml::Array(items) => format!(
            "[{}]",
            items.iter().map(show).collect::<Vec<_>>().join(", ")
        ),
        Yaml::Hash(_) => "a mapping".into(),
        Yaml::Alias(_) | Yaml::BadValue => "an unusable value".into(),
    }
}

fn number(key: &str, v: &Yaml) -> Result<f64, GridMapError> {
    let x = match v {
        Yaml::Integer(i) => *i as f64,
        Yaml::Real(_) => v
            .as_f64()
            .ok_or_else(|| GridMapError::value(key, show(v), "is not a number"))?,
        _ => return Err(GridMapError::value(key, show(v), "expected a number")),
    };
    if !x.is_finite() {
        return Err(GridMapError::value(key, show(v), "is not finite"));
    }
    Ok(x)
}

fn threshold(key: &'static str, v: Option<&Yaml>, default: f64) -> Result<f64, GridMapError> {
    let Some(v) = v else { return Ok(default) };
    let x = number(key, v)?;
    if !(0.0..=1.0).contains(&x) {
        return Err(GridMapError::value(
            key,
            show(v),
            "must be in [0, 1] (an occupancy probability)",
        ));
    }
    Ok(x)
}

impl MapYaml {
    /// Reads and checks the YAML file at `path` (its image is resolved against the file's
    /// directory, not read).
    pub fn load(path: &Path) -> Result<MapYaml, GridMapError> {
        let text = std::fs::read_to_string(path).map_err(|e| GridMapError::Yaml {
            reason: format!("cannot read {}: {e}", path.display()),
        })?;
        let dir = path.parent().unwrap_or_else(|| Path::new(""));
        MapYaml::parse(&text, dir)
    }

    /// Parses and checks YAML `text`; a relative `image` is taken relative to `dir`.
    /// Unknown keys are ignored, as map_server does.
    pub fn parse(text: &str, dir: &Path) -> Result<MapYaml, GridMapError> {
        let docs = YamlLoader::load_from_str(text).map_err(|e| GridMapError::Yaml {
            reason: e.to_string(),
        })?;
        let doc = docs.first().ok_or_else(|| GridMapError::Yaml {
            reason: "the file is empty".into(),
        })?;
        let hash = doc.as_hash().ok_or_else(|| GridMapError::Yaml {
            reason: format!("expected a mapping of keys, found {}", show(doc)),
        })?;
        let get = |key: &str| hash.get(&Yaml::String(key.to_owned()));

        let image_value = get("image").ok_or(GridMapError::Missing { key: "image" })?;
        let image_as_written = match image_value {
            Yaml::String(s) if !s.is_empty() => s.clone(),
            other => {
                return Err(GridMapError::value(
                    "image",
                    show(other),
                    "expected the image file's name (a string)",
                ));
            }
        };
        let written = Path::new(&image_as_written);
        let image = if written.is_absolute() {
            written.to_path_buf()
        } else {
            dir.join(written)
        };

        let mode = match get("mode") {
            None => Mode::Trinary,
            Some(Yaml::String(s)) if s == "trinary" => Mode::Trinary,
            Some(Yaml::String(s)) if s == "scale" => Mode::Scale,
            Some(Yaml::String(s)) if s == "raw" => Mode::Raw,
            Some(other) => {
                return Err(GridMapError::value(
                    "mode",
                    show(other),
                    "unknown mode; expected trinary, scale or raw",
                ));
            }
        };

        let resolution_value =
            get("resolution").ok_or(GridMapError::Missing { key: "resolution" })?;
        let resolution = number("resolution", resolution_value)?;
        if resolution <= 0.0 {
            return Err(GridMapError::value(
                "resolution",
                show(resolution_value),
                "must be > 0 (metres per cell)",
            ));
        }

        let origin_value = get("origin").ok_or(GridMapError::Missing { key: "origin" })?;
        let origin = match origin_value.as_vec().map(Vec::as_slice) {
            Some([x, y, yaw]) => Pose2::new(
                number("origin", x)?,
                number("origin", y)?,
                number("origin", yaw)?,
            ),
            _ => {
                return Err(GridMapError::value(
                    "origin",
                    show(origin_value),
                    "expected [x, y, yaw] (m, m, rad)",
                ));
            }
        };

        let negate = match get("negate") {
            None | Some(Yaml::Integer(0)) | Some(Yaml::Boolean(false)) => false,
            Some(Yaml::Integer(1)) | Some(Yaml::Boolean(true)) => true,
            Some(other) => {
                return Err(GridMapError::value(
                    "negate",
                    show(other),
                    "expected 0 or 1",
                ));
            }
        };

        let occupied_thresh = threshold(
            "occupied_thresh",
            get("occupied_thresh"),
            DEFAULT_OCCUPIED_THRESH,
        )?;
        let free_thresh = threshold("free_thresh", get("free_thresh"), DEFAULT_FREE_THRESH)?;
        if free_thresh >= occupied_thresh {
            return Err(GridMapError::value(
                "free_thresh",
                free_thresh,
                format!("must be below occupied_thresh ({occupied_thresh})"),
            ));
        }
        Ok(MapYaml {
            image,
            image_as_written,
            mode,
            resolution,
            origin,
            negate,
            occupied_thresh,
            free_thresh,
        })
    }

    /// The YAML text of this description (`image` as written; numbers in Rust's shortest
    /// round-trip form).
    pub fn to_yaml(&self) -> String {
        format!(
            "image: {}\nmode: {}\nresolution: {}\norigin: [{}, {}, {}]\nnegate: {}\noccupied_thresh: {}\nfree_thresh: {}\n",
            yaml_string(&self.image_as_written),
            self.mode.name(),
            self.resolution,
            self.origin.x,
            self.origin.y,
            self.origin.theta,
            u8::from(self.negate),
            self.occupied_thresh,
            self.free_thresh,
        )
    }
}

/// `s` as a YAML scalar: plain when that reads back as the same string, else double-quoted.
fn yaml_string(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-' | '/'))
        && matches!(Yaml::from_str(s), Yaml::String(_));
    if plain {
        s.to_owned()
    } else {
        let escaped: String = s
            .chars()
            .flat_map(|c| match c {
                '"' => vec!['\\', '"'],
                '\\' => vec!['\\', '\\'],
                c => vec![c],
            })
            .collect();
        format!("\"{escaped}\"")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEPOT: &str = "image: depot.pgm\nmode: trinary\nresolution: 0.05\norigin: [0.0, 0.0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\n";

    #[test]
    fn reads_the_depot_description() {
        let y = MapYaml::parse(DEPOT, Path::new("/maps")).unwrap();
        assert_eq!(y.image, Path::new("/maps/depot.pgm"));
        assert_eq!(y.mode, Mode::Trinary);
        assert_eq!(y.resolution, 0.05);
        assert_eq!(y.origin, Pose2::new(0.0, 0.0, 0.0));
        assert!(!y.negate);
        assert_eq!((y.occupied_thresh, y.free_thresh), (0.65, 0.25));
        // And writes it back.
        assert_eq!(MapYaml::parse(&y.to_yaml(), Path::new("/maps")).unwrap(), y);
    }

    #[test]
    fn defaults_and_absolute_images() {
        let y = MapYaml::parse(
            "image: /abs/m.png\nresolution: 1\norigin: [-1, 2.5, 0.1]\n",
            Path::new("/x"),
        )
        .unwrap();
        assert_eq!(y.image, Path::new("/abs/m.png"));
        assert_eq!(y.mode, Mode::Trinary);
        assert_eq!(y.origin, Pose2::new(-1.0, 2.5, 0.1));
        assert_eq!(
            (y.occupied_thresh, y.free_thresh),
            (DEFAULT_OCCUPIED_THRESH, DEFAULT_FREE_THRESH)
        );
    }

    #[test]
    fn bad_values_name_the_key_and_the_value() {
        let with = |key: &str, value: &str| {
            let mut text = String::new();
            for line in DEPOT.lines() {
                if line.starts_with(&format!("{key}:")) {
                    if !value.is_empty() {
                        text.push_str(&format!("{key}: {value}\n"));
                    }
                } else {
                    text.push_str(line);
                    text.push('\n');
                }
            }
            MapYaml::parse(&text, Path::new(".")).unwrap_err()
        };
        let cases = [
            ("resolution", "0", "resolution: 0: must be > 0"),
            ("resolution", "-0.05", "resolution: -0.05: must be > 0"),
            ("resolution", "fine", "resolution: fine: expected a number"),
            ("resolution", ".nan", "resolution: .nan: is not finite"),
            (
                "occupied_thresh",
                "1.5",
                "occupied_thresh: 1.5: must be in [0, 1]",
            ),
            (
                "free_thresh",
                "-0.1",
                "free_thresh: -0.1: must be in [0, 1]",
            ),
            (
                "free_thresh",
                "0.7",
                "free_thresh: 0.7: must be below occupied_thresh (0.65)",
            ),
            ("mode", "binary", "mode: binary: unknown mode"),
            ("negate", "2", "negate: 2: expected 0 or 1"),
            ("origin", "[0, 0]", "origin: [0, 0]: expected [x, y, yaw]"),
            (
                "image",
                "[a, b]",
                "image: [a, b]: expected the image file's name",
            ),
            ("resolution", "", "resolution: missing"),
            ("image", "", "image: missing"),
        ];
        for (key, value, expected) in cases {
            let err = with(key, value);
            assert!(
                err.to_string().starts_with(expected),
                "{key}: {value}: {err} (expected {expected})"
            );
            assert_eq!(err.key(), Some(key));
        }
        assert!(matches!(
            MapYaml::parse("image: [", Path::new(".")),
            Err(GridMapError::Yaml { .. })
        ));
        assert!(matches!(
            MapYaml::parse("- a\n- b\n", Path::new(".")),
            Err(GridMapError::Yaml { .. })
        ));
    }

    #[test]
    fn image_names_that_need_quotes_are_quoted() {
        assert_eq!(yaml_string("office.pgm"), "office.pgm");
        assert_eq!(yaml_string("my map.pgm"), "\"my map.pgm\"");
        assert_eq!(yaml_string("true"), "\"true\"");
        assert_eq!(yaml_string("12"), "\"12\"");
    }
}
