//! Compact, `arbitrary`-built descriptions of maps, footprints and points, turned into the
//! contract's messages (`rumbo.common.v1`). Mostly small grid coordinates (degenerate
//! geometry on purpose), sometimes any `f64` (NaN, infinities, huge values).

use arbitrary::Arbitrary;
use rumbo_proto::common::v1 as common;

/// Most vertices of one structured map (bounds, obstacles and footprint together), so one
/// execution stays in the milliseconds.
pub const MAX_VERTICES: usize = 40;
/// Most obstacles of one structured map.
pub const MAX_OBSTACLES: usize = 8;

/// One coordinate.
#[derive(Debug, Clone, Copy, Arbitrary)]
pub enum Coord {
    /// A multiple of 0.25 in [-32, 31.75]: exact, and collinear/touching often.
    Grid(i8),
    /// A multiple of 1/256 in [-128, 128).
    Fine(i16),
    /// Anything, NaN and infinities included.
    Raw(f64),
}

impl Coord {
    pub fn value(self) -> f64 {
        match self {
            Coord::Grid(i) => f64::from(i) * 0.25,
            Coord::Fine(i) => f64::from(i) / 256.0,
            Coord::Raw(v) => v,
        }
    }
}

/// A point.
#[derive(Debug, Clone, Copy, Arbitrary)]
pub struct P(pub Coord, pub Coord);

impl P {
    pub fn vec2(self) -> common::Vec2 {
        common::Vec2 {
            x: self.0.value(),
            y: self.1.value(),
        }
    }
}

/// A non-negative length (radius, margin, rectangle side).
#[derive(Debug, Clone, Copy, Arbitrary)]
pub enum Length {
    Zero,
    /// Centimetres, 0.01 m to 2.56 m.
    Cm(u8),
    /// Anything.
    Raw(f64),
}

impl Length {
    pub fn value(self) -> f64 {
        match self {
            Length::Zero => 0.0,
            Length::Cm(c) => (f64::from(c) + 1.0) / 100.0,
            Length::Raw(v) => v,
        }
    }
}

/// A polygon.
#[derive(Debug, Clone, Arbitrary)]
pub enum Shape {
    /// Vertices as given (any order, any degeneracy).
    Points(Vec<P>),
    /// An axis-aligned rectangle, in either orientation.
    Rect {
        corner: P,
        w: u8,
        h: u8,
        clockwise: bool,
    },
    /// A regular n-gon (3 ≤ n ≤ 10) of radius `r` quarter-units, rotated by `turn`/256.
    Regular { center: P, r: u8, n: u8, turn: u8 },
}

impl Shape {
    pub fn points(&self) -> Vec<common::Vec2> {
        match self {
            Shape::Points(v) => v.iter().map(|p| p.vec2()).collect(),
            Shape::Rect {
                corner,
                w,
                h,
                clockwise,
            } => {
                let c = corner.vec2();
                let (w, h) = (f64::from(*w) * 0.25, f64::from(*h) * 0.25);
                let mut v = vec![
                    (c.x, c.y),
                    (c.x + w, c.y),
                    (c.x + w, c.y + h),
                    (c.x, c.y + h),
                ];
                if *clockwise {
                    v.reverse();
                }
                v.into_iter().map(|(x, y)| common::Vec2 { x, y }).collect()
            }
            Shape::Regular { center, r, n, turn } => {
                let c = center.vec2();
                let n = 3 + usize::from(n % 8);
                let r = f64::from(*r) * 0.25;
                let phase = f64::from(*turn) / 256.0 * std::f64::consts::TAU;
                (0..n)
                    .map(|k| {
                        let a = phase + std::f64::consts::TAU * k as f64 / n as f64;
                        common::Vec2 {
                            x: c.x + r * a.cos(),
                            y: c.y + r * a.sin(),
                        }
                    })
                    .collect()
            }
        }
    }
}

/// An obstacle id.
#[derive(Debug, Clone, Arbitrary)]
pub enum Id {
    /// Empty: the service names it `obstacle-<index>`.
    Empty,
    /// `o<n>`: few distinct values, so duplicates happen.
    Small(u8),
    /// Anything (invalid characters, too long).
    Raw(String),
}

impl Id {
    fn value(&self) -> String {
        match self {
            Id::Empty => String::new(),
            Id::Small(n) => format!("o{}", n % 8),
            Id::Raw(s) => s.clone(),
        }
    }
}

/// A map: bounds (a rectangle around the origin, or any polygon) and obstacles.
#[derive(Debug, Clone, Arbitrary)]
pub struct MapSpec {
    pub bounds: Bounds,
    pub obstacles: Vec<(Id, Shape)>,
}

#[derive(Debug, Clone, Arbitrary)]
pub enum Bounds {
    /// `[-w, w] × [-h, h]` in quarter units (+1, so never empty).
    Centered {
        w: u8,
        h: u8,
    },
    /// Unset bounds.
    Missing,
    Shape(Shape),
}

/// A footprint.
#[derive(Debug, Clone, Arbitrary)]
pub enum FootprintSpec {
    /// No shape, only a margin.
    Margin(Length),
    Radius(Length, Length),
    /// A square of half-side `half` plus a margin.
    Square(Length, Length),
    Polygon(Shape, Length),
}

/// Keeps a running vertex budget; shapes beyond it are cut.
pub struct Budget(pub usize);

impl Budget {
    pub fn take(&mut self, mut points: Vec<common::Vec2>) -> Vec<common::Vec2> {
        points.truncate(self.0);
        self.0 -= points.len();
        points
    }
}

impl MapSpec {
    pub fn to_proto(&self, id: &str, budget: &mut Budget) -> common::Map {
        let bounds = match &self.bounds {
            Bounds::Missing => None,
            Bounds::Centered { w, h } => {
                let (w, h) = ((f64::from(*w) + 1.0) * 0.25, (f64::from(*h) + 1.0) * 0.25);
                Some(common::Polygon {
                    points: budget.take(
                        [(-w, -h), (w, -h), (w, h), (-w, h)]
                            .into_iter()
                            .map(|(x, y)| common::Vec2 { x, y })
                            .collect(),
                    ),
                })
            }
            Bounds::Shape(s) => Some(common::Polygon {
                points: budget.take(s.points()),
            }),
        };
        let obstacles = self
            .obstacles
            .iter()
            .take(MAX_OBSTACLES)
            .map(|(id, shape)| common::Obstacle {
                id: id.value(),
                polygon: Some(common::Polygon {
                    points: budget.take(shape.points()),
                }),
            })
            .collect();
        common::Map {
            id: id.to_owned(),
            bounds,
            obstacles,
        }
    }
}

impl FootprintSpec {
    pub fn to_proto(&self, budget: &mut Budget) -> common::Footprint {
        use common::footprint::Shape as S;
        match self {
            FootprintSpec::Margin(m) => common::Footprint {
                shape: None,
                margin: m.value(),
            },
            FootprintSpec::Radius(r, m) => common::Footprint {
                shape: Some(S::Radius(r.value())),
                margin: m.value(),
            },
            FootprintSpec::Square(half, m) => {
                let h = half.value();
                common::Footprint {
                    shape: Some(S::Polygon(common::Polygon {
                        points: budget.take(
                            [(-h, -h), (h, -h), (h, h), (-h, h)]
                                .into_iter()
                                .map(|(x, y)| common::Vec2 { x, y })
                                .collect(),
                        ),
                    })),
                    margin: m.value(),
                }
            }
            FootprintSpec::Polygon(shape, m) => common::Footprint {
                shape: Some(S::Polygon(common::Polygon {
                    points: budget.take(shape.points()),
                })),
                margin: m.value(),
            },
        }
    }
}

/// The vertices of a contract map and footprint, for bounding raw (decoded) inputs.
pub fn vertex_count(map: Option<&common::Map>, footprint: Option<&common::Footprint>) -> usize {
    let poly = |p: Option<&common::Polygon>| p.map_or(0, |p| p.points.len());
    let m = map.map_or(0, |m| {
        poly(m.bounds.as_ref())
            + m.obstacles
                .iter()
                .map(|o| poly(o.polygon.as_ref()))
                .sum::<usize>()
    });
    let f = match footprint.and_then(|f| f.shape.as_ref()) {
        Some(common::footprint::Shape::Polygon(p)) => p.points.len(),
        _ => 0,
    };
    m + f
}

/// Raw inputs with more vertices than this are skipped (the visibility graph is
/// quadratic; the structured inputs are bounded by [`MAX_VERTICES`]).
pub const MAX_RAW_VERTICES: usize = 64;

/// Raw inputs with more obstacles than this are skipped.
pub const MAX_RAW_OBSTACLES: usize = 16;
