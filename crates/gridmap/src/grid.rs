//! Occupancy grids: cells free, occupied or unknown, with a resolution and an origin, read
//! from a map_server image (PGM P2/P5 or PNG) the way map_server reads it, and written back
//! as a PGM (P5). The grid frame: cell `(i, j)` is column `i` from the left and row `j`
//! from the *bottom* (image row `height - 1 - j`), covering `[i, i+1] × [j, j+1]` in cell
//! units; the map frame is `origin + R(yaw) · resolution · (x, y)`.

use image::{DynamicImage, ImageDecoder, ImageReader, Limits};
use rumbo_math::{Point2, Pose2};

use crate::error::GridMapError;
use crate::yaml::{MapYaml, Mode};

/// What one cell holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Cell {
    /// Known to be free.
    Free,
    /// Known to be occupied.
    Occupied,
    /// Not known (never observed, or between the thresholds).
    Unknown,
}

/// The default limit on the cells of an image (25 million, e.g. 5000 × 5000: a 250 m
/// square at 0.05 m). Importing needs about 14 bytes a cell.
pub const DEFAULT_MAX_CELLS: usize = 25_000_000;

/// A rectangular occupancy grid.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    width: usize,
    height: usize,
    resolution: f64,
    origin: Pose2,
    cells: Vec<Cell>,
}

/// The PGM value map_saver writes for each kind of cell.
fn pgm_value(cell: Cell) -> u8 {
    match cell {
        Cell::Free => 254,
        Cell::Occupied => 0,
        Cell::Unknown => 205,
    }
}

impl OccupancyGrid {
    /// A grid of `width × height` cells (row-major from the bottom row: `cells[j * width +
    /// i]`), each `resolution` m wide, its lower-left corner at `origin` (m, m, rad).
    /// Errors name the offending argument.
    pub fn new(
        width: usize,
        height: usize,
        resolution: f64,
        origin: Pose2,
        cells: Vec<Cell>,
    ) -> Result<OccupancyGrid, GridMapError> {
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(GridMapError::value(
                "resolution",
                resolution,
                "must be a finite number > 0 (metres per cell)",
            ));
        }
        if !(origin.x.is_finite() && origin.y.is_finite() && origin.theta.is_finite()) {
            return Err(GridMapError::value(
                "origin",
                format!("[{}, {}, {}]", origin.x, origin.y, origin.theta),
                "is not finite",
            ));
        }
        if width == 0
            || height == 0
            || width > i32::MAX as usize / 4
            || height > i32::MAX as usize / 4
        {
            return Err(GridMapError::value(
                "image",
                format!("{width} × {height} cells"),
                "a grid needs 1 to 536870911 cells a side",
            ));
        }
        if cells.len() != width * height {
            return Err(GridMapError::Internal(format!(
                "{} cells for a {width} × {height} grid",
                cells.len()
            )));
        }
        Ok(OccupancyGrid {
            width,
            height,
            resolution,
            origin,
            cells,
        })
    }

    /// Cells along x (image columns).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Cells along y (image rows).
    pub fn height(&self) -> usize {
        self.height
    }

    /// Side of a cell (m).
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// The map-frame pose of the grid's lower-left corner.
    pub fn origin(&self) -> Pose2 {
        self.origin
    }

    /// All cells, row-major from the bottom row.
    pub fn cells(&self) -> &[Cell] {
        &self.cells
    }

    /// Cell `(i, j)` (column, row from the bottom). Panics outside the grid.
    pub fn get(&self, i: usize, j: usize) -> Cell {
        self.cells[j * self.width + i]
    }

    /// The map-frame point of grid-frame point `(x, y)` (cell units; corners are integers).
    pub fn to_map(&self, x: f64, y: f64) -> Point2 {
        let (s, c) = self.origin.theta.sin_cos();
        let (x, y) = (x * self.resolution, y * self.resolution);
        Point2::new(self.origin.x + c * x - s * y, self.origin.y + s * x + c * y)
    }

    /// How many cells hold `kind`.
    pub fn count(&self, kind: Cell) -> usize {
        self.cells.iter().filter(|&&c| c == kind).count()
    }

    /// Reads the grid a map_server YAML describes: the image's header is checked against
    /// `max_cells` before the pixels are decoded. Pixel rules (map_server's): the shade is
    /// the mean of the colour channels in [0, 1] (in trinary mode with an alpha channel,
    /// the alpha is averaged in too); occupancy p = 1 − shade (shade when `negate`);
    /// occupied when p > occupied_thresh, free when p < free_thresh, else unknown. Scale
    /// mode: a pixel that is not opaque is unknown. Raw mode: the gray value v is the
    /// occupancy in percent (v > 100 unknown), thresholded as v / 100.
    pub fn from_yaml(yaml: &MapYaml, max_cells: usize) -> Result<OccupancyGrid, GridMapError> {
        let shown = format!("{:?} ({})", yaml.image_as_written, yaml.image.display());
        let reader = ImageReader::open(&yaml.image)
            .map_err(|e| GridMapError::value("image", &shown, format!("cannot be read: {e}")))?;
        Self::decoded(yaml, reader, &shown, max_cells)
    }

    /// [`OccupancyGrid::from_yaml`] with the image's file given as bytes (received rather
    /// than read: `yaml.image` is only named in errors).
    pub fn from_yaml_and_image(
        yaml: &MapYaml,
        image: &[u8],
        max_cells: usize,
    ) -> Result<OccupancyGrid, GridMapError> {
        let shown = format!("{:?}", yaml.image_as_written);
        let reader = ImageReader::new(std::io::Cursor::new(image));
        Self::decoded(yaml, reader, &shown, max_cells)
    }

    fn decoded<R: std::io::BufRead + std::io::Seek>(
        yaml: &MapYaml,
        reader: ImageReader<R>,
        shown: &str,
        max_cells: usize,
    ) -> Result<OccupancyGrid, GridMapError> {
        let image = decode_image(reader, shown, max_cells)?;
        let (width, height) = (image.width() as usize, image.height() as usize);
        let classify = Classifier::new(yaml);
        let mut cells = vec![Cell::Unknown; width * height];
        match &image {
            DynamicImage::ImageLuma8(gray) => {
                // The common case: a gray PGM or PNG without alpha. A table of 256.
                let table: Vec<Cell> = (0..=255u8)
                    .map(|v| classify.cell(f64::from(v) / 255.0, f64::from(v), 1.0, false))
                    .collect();
                for (r, row) in gray.rows().enumerate() {
                    let j = height - 1 - r;
                    for (i, px) in row.enumerate() {
                        cells[j * width + i] = table[px.0[0] as usize];
                    }
                }
            }
            other => {
                let has_alpha = other.color().has_alpha();
                let rgba = other.to_rgba16();
                for (r, row) in rgba.rows().enumerate() {
                    let j = height - 1 - r;
                    for (i, px) in row.enumerate() {
                        let [red, green, blue, alpha] = px.0.map(|c| f64::from(c) / 65535.0);
                        let shade = (red + green + blue) / 3.0;
                        cells[j * width + i] =
                            classify.cell(shade, (shade * 255.0).round(), alpha, has_alpha);
                    }
                }
            }
        }
        OccupancyGrid::new(width, height, yaml.resolution, yaml.origin, cells)
    }

    /// The grid as a binary PGM (P5, 8 bits): free 254, occupied 0, unknown 205, the top row
    /// first (map_saver's values).
    pub fn to_pgm(&self) -> Vec<u8> {
        let mut out = format!("P5\n{} {}\n255\n", self.width, self.height).into_bytes();
        out.reserve(self.width * self.height);
        for j in (0..self.height).rev() {
            out.extend(
                self.cells[j * self.width..(j + 1) * self.width]
                    .iter()
                    .map(|&c| pgm_value(c)),
            );
        }
        out
    }
}

/// map_server's rule from shade and alpha to a cell.
struct Classifier {
    mode: Mode,
    negate: bool,
    occupied: f64,
    free: f64,
}

impl Classifier {
    fn new(yaml: &MapYaml) -> Self {
        Classifier {
            mode: yaml.mode,
            negate: yaml.negate,
            occupied: yaml.occupied_thresh,
            free: yaml.free_thresh,
        }
    }

    /// `shade` in [0, 1] (mean of the colour channels), `value` the 8-bit gray value (raw
    /// mode), `alpha` in [0, 1] (1 opaque) and whether the image has an alpha channel.
    fn cell(&self, shade: f64, value: f64, alpha: f64, has_alpha: bool) -> Cell {
        let p = match self.mode {
            Mode::Trinary => {
                let shade = if has_alpha {
                    (3.0 * shade + alpha) / 4.0
                } else {
                    shade
                };
                if self.negate { shade } else { 1.0 - shade }
            }
            Mode::Scale => {
                if has_alpha && alpha < 1.0 {
                    return Cell::Unknown;
                }
                if self.negate { shade } else { 1.0 - shade }
            }
            Mode::Raw => {
                if value > 100.0 {
                    return Cell::Unknown;
                }
                value / 100.0
            }
        };
        if p > self.occupied {
            Cell::Occupied
        } else if p < self.free {
            Cell::Free
        } else {
            Cell::Unknown
        }
    }
}

/// Decodes the image at `path` (PGM P2/P5 or PNG, by content), refusing one of more than
/// `max_cells` cells from its header. `written` is the YAML's `image` value, for errors.
/// The image behind `reader` (named `shown` in errors), its size checked against `max_cells`
/// before its pixels are decoded.
fn decode_image<R: std::io::BufRead + std::io::Seek>(
    reader: ImageReader<R>,
    shown: &str,
    max_cells: usize,
) -> Result<DynamicImage, GridMapError> {
    let bad = |reason: String| GridMapError::value("image", shown, reason);
    let reader = reader
        .with_guessed_format()
        .map_err(|e| bad(format!("cannot be read: {e}")))?;
    let mut decoder = reader
        .into_decoder()
        .map_err(|e| bad(format!("not a PGM or PNG image: {e}")))?;
    let (w, h) = decoder.dimensions();
    let cells = u64::from(w) * u64::from(h);
    if cells > max_cells as u64 {
        return Err(bad(format!(
            "{w} × {h} = {cells} cells is over the limit of {max_cells} cells"
        )));
    }
    if cells == 0 {
        return Err(bad("the image has no pixels".into()));
    }
    let mut limits = Limits::default();
    // The decoded image (up to 8 bytes a pixel) and the decoder's own buffers.
    limits.max_alloc = Some(cells.saturating_mul(16).max(1 << 20));
    decoder
        .set_limits(limits)
        .map_err(|e| bad(format!("cannot be decoded: {e}")))?;
    DynamicImage::from_decoder(decoder).map_err(|e| bad(format!("cannot be decoded: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::yaml::{DEFAULT_FREE_THRESH, DEFAULT_OCCUPIED_THRESH};

    fn yaml(mode: Mode, negate: bool) -> MapYaml {
        MapYaml {
            image: "x".into(),
            image_as_written: "x".into(),
            mode,
            resolution: 0.05,
            origin: Pose2::default(),
            negate,
            occupied_thresh: DEFAULT_OCCUPIED_THRESH,
            free_thresh: DEFAULT_FREE_THRESH,
        }
    }

    #[test]
    fn map_server_classification() {
        let c = Classifier::new(&yaml(Mode::Trinary, false));
        let gray = |v: u8| c.cell(f64::from(v) / 255.0, f64::from(v), 1.0, false);
        assert_eq!(gray(0), Cell::Occupied);
        assert_eq!(gray(254), Cell::Free);
        assert_eq!(gray(205), Cell::Free); // p = 0.196 < 0.25
        assert_eq!(gray(150), Cell::Unknown); // p = 0.41
        // p > 0.65 strictly: 255 − v > 165.75, v ≤ 89.
        assert_eq!(gray(89), Cell::Occupied);
        assert_eq!(gray(90), Cell::Unknown);
        let n = Classifier::new(&yaml(Mode::Trinary, true));
        assert_eq!(n.cell(1.0, 255.0, 1.0, false), Cell::Occupied);
        // Alpha averaged in (trinary): a transparent white pixel is darker.
        // shade (3 · 1 + 0) / 4 = 0.75, p = 0.25: not below free_thresh 0.25.
        assert_eq!(c.cell(1.0, 255.0, 0.0, true), Cell::Unknown);
        let s = Classifier::new(&yaml(Mode::Scale, false));
        assert_eq!(s.cell(1.0, 255.0, 0.5, true), Cell::Unknown);
        assert_eq!(s.cell(1.0, 255.0, 1.0, true), Cell::Free);
        let r = Classifier::new(&yaml(Mode::Raw, false));
        assert_eq!(r.cell(0.0, 100.0, 1.0, false), Cell::Occupied);
        assert_eq!(r.cell(0.0, 0.0, 1.0, false), Cell::Free);
        assert_eq!(r.cell(0.0, 50.0, 1.0, false), Cell::Unknown);
        assert_eq!(r.cell(0.0, 101.0, 1.0, false), Cell::Unknown);
    }

    #[test]
    fn frames_and_pgm() {
        let cells = vec![Cell::Occupied, Cell::Free, Cell::Unknown, Cell::Free];
        let g = OccupancyGrid::new(2, 2, 0.5, Pose2::new(1.0, 2.0, 0.0), cells).unwrap();
        assert_eq!(g.get(0, 0), Cell::Occupied);
        assert_eq!(g.get(0, 1), Cell::Unknown);
        assert_eq!(g.to_map(2.0, 2.0), Point2::new(2.0, 3.0));
        // Top row first.
        assert_eq!(g.to_pgm(), b"P5\n2 2\n255\n\xcd\xfe\x00\xfe".to_vec());
        let r = OccupancyGrid::new(
            1,
            1,
            1.0,
            Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
            vec![Cell::Free],
        )
        .unwrap();
        let p = r.to_map(1.0, 0.0);
        assert!(p.x.abs() < 1e-15 && (p.y - 1.0).abs() < 1e-15);
        assert!(OccupancyGrid::new(0, 1, 1.0, Pose2::default(), vec![]).is_err());
        assert!(OccupancyGrid::new(1, 1, 0.0, Pose2::default(), vec![Cell::Free]).is_err());
    }
}
