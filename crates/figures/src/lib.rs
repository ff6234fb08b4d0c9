//! The thesis's figures as SVG (chapter 4, figures 4.1-4.10, and figure 2.6), drawn with
//! `plotters`' SVG backend (text stays SVG `<text>`: no system fonts or libraries). Pure
//! functions from plain data ([`Workspace`], [`Run`], [`TimeSeries`]) to an SVG `String`;
//! [`save`] writes one. Which function draws which figure: docs/tools.md, "Figures".
//!
//! ```
//! use rumbo_figures::{Workspace, FigureOptions, workspace_svg};
//! let ws = Workspace {
//!     bounds: Workspace::rectangle(-2.0, -2.0, 2.0, 2.0),
//!     obstacles: vec![vec![(0.35, -0.30), (0.70, 0.05), (0.30, 0.25)]],
//!     path: vec![(1.2, 0.0), (0.3, 0.25), (-1.0, 0.0)],
//!     start: Some((1.2, 0.0)),
//!     goal: Some((-1.0, 0.0)),
//!     ..Default::default()
//! };
//! let svg = workspace_svg(&ws, &FigureOptions::default()).unwrap();
//! assert!(svg.starts_with("<svg"));
//! ```

mod data;
mod draw;

use std::path::Path;

use plotters::prelude::*;

pub use data::{Point, PoseError, Run, State, TimeSeries, WheelPair, Workspace, wrap_angle};

/// Errors of the figure functions.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// plotters could not draw (a broken invariant of the layout, e.g. a figure too small).
    #[error("cannot draw the figure: {0}")]
    Drawing(String),
    /// The SVG could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for FigureError {
    fn from(err: DrawingAreaErrorKind<E>) -> Self {
        FigureError::Drawing(err.to_string())
    }
}

/// Title and size of a figure. `None`s take each figure's default.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FigureOptions {
    /// The title above the figure.
    pub title: Option<String>,
    /// Width and height (px).
    pub size: Option<(u32, u32)>,
}

impl FigureOptions {
    /// Options with a title.
    pub fn titled(title: impl Into<String>) -> Self {
        Self {
            title: Some(title.into()),
            size: None,
        }
    }

    fn title_or<'a>(&'a self, default: &'a str) -> &'a str {
        self.title.as_deref().unwrap_or(default)
    }
}

/// Which wheel quantity [`wheels_svg`] draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WheelQuantity {
    /// `Run::torques` (N·m), as in figure 4.6.
    Torques,
    /// `Run::wheel_speeds` (rad/s).
    Speeds,
}

fn render(
    size: (u32, u32),
    paint: impl FnOnce(&draw::Area<'_>) -> Result<(), FigureError>,
) -> Result<String, FigureError> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        root.fill(&WHITE)?;
        paint(&root)?;
        root.present()?;
    }
    Ok(out)
}

/// The workspace (figures 2.6, 4.8, 4.9): bounds (black outline), obstacles (filled grey),
/// grown obstacles (red outline), visibility graph edges (thin), path (thick blue), start
/// and goal markers, and the reference (dashed) and actual (solid) trajectories when given.
/// Equal aspect ratio; the legend sits right of the plot. Default size 900 × 700 px.
pub fn workspace_svg(ws: &Workspace, options: &FigureOptions) -> Result<String, FigureError> {
    render(options.size.unwrap_or((900, 700)), |root| {
        draw::plane(root, options.title_or("Workspace"), ws)
    })
}

/// Reference (dashed) and actual (solid) trajectories in the plane (figures 4.1, 4.4), with
/// the robot's first and last measured positions marked. Equal aspect ratio. Default size
/// 800 × 700 px.
pub fn trajectory_svg(run: &Run, options: &FigureOptions) -> Result<String, FigureError> {
    let ws = draw::run_plane(run, None);
    render(options.size.unwrap_or((800, 700)), |root| {
        draw::plane(root, options.title_or("Trajectories"), &ws)
    })
}

/// Linear speed v (m/s, top) and turn rate ω (rad/s, bottom) over time, reference dashed and
/// actual solid (figures 4.2, 4.5). Default size 900 × 650 px.
pub fn speeds_svg(run: &Run, options: &FigureOptions) -> Result<String, FigureError> {
    render(options.size.unwrap_or((900, 650)), |root| {
        let root = root.titled(options.title_or("Speeds"), draw::title_font())?;
        draw::speeds(&root, run)
    })
}

/// Left and right wheel torques (N·m) or wheel speeds (rad/s) over time (figure 4.6).
/// Default size 900 × 450 px.
pub fn wheels_svg(
    run: &Run,
    quantity: WheelQuantity,
    options: &FigureOptions,
) -> Result<String, FigureError> {
    let default_title = match quantity {
        WheelQuantity::Torques => "Wheel torques",
        WheelQuantity::Speeds => "Wheel speeds",
    };
    render(options.size.unwrap_or((900, 450)), |root| {
        draw::wheels(root, options.title_or(default_title), run, quantity, true)
    })
}

/// Position errors x_r − x and y_r − y (m, top) and heading error θ_r − θ (rad, bottom)
/// over time (figures 4.3, 4.7); see [`Run::errors`]. Default size 900 × 650 px.
pub fn errors_svg(run: &Run, options: &FigureOptions) -> Result<String, FigureError> {
    render(options.size.unwrap_or((900, 650)), |root| {
        let root = root.titled(options.title_or("Tracking errors"), draw::title_font())?;
        draw::errors(&root, &run.errors())
    })
}

/// The four panels of figure 4.10: (a) the path in the plane — over `workspace` when given
/// (its obstacles, grown obstacles and planned path) — with the reference and actual
/// trajectories, (b) v and ω, (c) wheel torques (or wheel speeds when the run has no
/// torques), (d) errors. Default size 1400 × 1000 px.
pub fn summary_svg(
    run: &Run,
    workspace: Option<&Workspace>,
    options: &FigureOptions,
) -> Result<String, FigureError> {
    let ws = draw::run_plane(run, workspace);
    render(options.size.unwrap_or((1400, 1000)), |root| {
        let root = root.titled(options.title_or("Experiment"), draw::title_font())?;
        let panels = root.split_evenly((2, 2));
        draw::plane(&panels[0], "(a) Path", &ws)?;
        let b = panels[1].titled("(b) Speeds", draw::panel_font())?;
        draw::speeds(&b, run)?;
        // A speed-commanded robot's run may carry wheel speeds only: draw what there is.
        let (title, quantity) = if run.torques.is_empty() && !run.wheel_speeds.is_empty() {
            ("(c) Wheel speeds", WheelQuantity::Speeds)
        } else {
            ("(c) Wheel torques", WheelQuantity::Torques)
        };
        draw::wheels(&panels[2], title, run, quantity, true)?;
        let d = panels[3].titled("(d) Errors", draw::panel_font())?;
        draw::errors(&d, &run.errors())
    })
}

/// Any named series over time in one panel, with `y_label` (quantity and unit, e.g.
/// `"battery (V)"`) on the vertical axis. Default size 900 × 450 px.
pub fn time_series_svg(
    series: &[TimeSeries],
    y_label: &str,
    options: &FigureOptions,
) -> Result<String, FigureError> {
    let lines: Vec<draw::Line> = series
        .iter()
        .enumerate()
        .map(|(i, s)| draw::Line {
            label: s.name.clone(),
            points: s.t.iter().copied().zip(s.y.iter().copied()).collect(),
            color: draw::palette(i),
            dashed: false,
        })
        .collect();
    render(options.size.unwrap_or((900, 450)), |root| {
        match options.title.as_deref() {
            Some(title) => draw::time_panel(
                &root.titled(title, draw::title_font())?,
                y_label,
                &lines,
                true,
            ),
            None => draw::time_panel(root, y_label, &lines, true),
        }
    })
}

/// Writes an SVG document to `path`.
pub fn save(path: impl AsRef<Path>, svg: &str) -> Result<(), FigureError> {
    let path = path.as_ref();
    std::fs::write(path, svg).map_err(|source| FigureError::Io {
        path: path.display().to_string(),
        source,
    })
}
