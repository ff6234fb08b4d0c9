//! Drawing: the plane panel, the time panel and the layouts built from them.

use plotters::coord::Shift;
use plotters::element::ComposedElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::data::{Point, PoseError, Run, Workspace};
use crate::{FigureError, WheelQuantity};

/// A drawing area of the SVG backend.
pub(crate) type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

const FONT: &str = "sans-serif";

// Layout of a panel (px).
const MARGIN: u32 = 12;
const X_LABEL_AREA: u32 = 42;
const Y_LABEL_AREA: u32 = 62;
const LEGEND_WIDTH: u32 = 190;

// Colours (colour-blind safe: Okabe-Ito).
const BLUE: RGBColor = RGBColor(0, 114, 178);
const ORANGE: RGBColor = RGBColor(230, 159, 0);
const GREEN: RGBColor = RGBColor(0, 158, 115);
const VERMILION: RGBColor = RGBColor(213, 94, 0);
const PURPLE: RGBColor = RGBColor(204, 121, 167);
const SKY: RGBColor = RGBColor(86, 180, 233);
const INK: RGBColor = RGBColor(30, 30, 30);
const OBSTACLE: RGBColor = RGBColor(120, 120, 120);
const GRAPH: RGBColor = RGBColor(150, 150, 150);

pub(crate) fn title_font() -> TextStyle<'static> {
    (FONT, 22).into_font().color(&INK)
}

pub(crate) fn panel_font() -> TextStyle<'static> {
    (FONT, 18).into_font().color(&INK)
}

fn label_font() -> TextStyle<'static> {
    (FONT, 15).into_font().color(&INK)
}

fn tick_font() -> TextStyle<'static> {
    (FONT, 13).into_font().color(&INK)
}

/// The i-th colour of the line palette.
pub(crate) fn palette(i: usize) -> RGBColor {
    [BLUE, VERMILION, GREEN, ORANGE, PURPLE, SKY][i % 6]
}

/// One line of a time panel.
pub(crate) struct Line {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub color: RGBColor,
    pub dashed: bool,
}

/// A tick label: at most 3 decimals, no trailing zeros, no "-0".
pub(crate) fn tick(v: &f64) -> String {
    let text = format!("{v:.3}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    match text {
        "-0" | "" => "0".to_owned(),
        t => t.to_owned(),
    }
}

/// A closed `[lo, hi]` range that grows to hold finite values.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Span {
    lo: f64,
    hi: f64,
}

impl Span {
    pub(crate) const EMPTY: Span = Span {
        lo: f64::INFINITY,
        hi: f64::NEG_INFINITY,
    };

    pub(crate) fn add(&mut self, v: f64) {
        if v.is_finite() {
            self.lo = self.lo.min(v);
            self.hi = self.hi.max(v);
        }
    }

    fn is_empty(&self) -> bool {
        self.lo > self.hi
    }

    /// Padded by `fraction` of its width on each side; an empty span is [0, 1], a single
    /// value v is [v − 1, v + 1] scaled to its magnitude.
    pub(crate) fn padded(&self, fraction: f64) -> (f64, f64) {
        if self.is_empty() {
            return (0.0, 1.0);
        }
        let width = self.hi - self.lo;
        if width <= f64::EPSILON * self.lo.abs().max(self.hi.abs()).max(1.0) {
            let half = (self.lo.abs() * 0.1).max(0.5);
            return (self.lo - half, self.hi + half);
        }
        (self.lo - fraction * width, self.hi + fraction * width)
    }
}

/// Grows `(x, y)` ranges so that one metre spans as many pixels across as up in a plot of
/// `pixels` (w, h). Keeps each range centred.
pub(crate) fn equal_aspect(
    x: (f64, f64),
    y: (f64, f64),
    pixels: (u32, u32),
) -> ((f64, f64), (f64, f64)) {
    let (w, h) = (f64::from(pixels.0.max(1)), f64::from(pixels.1.max(1)));
    let scale = ((x.1 - x.0) / w).max((y.1 - y.0) / h);
    let (cx, cy) = ((x.0 + x.1) / 2.0, (y.0 + y.1) / 2.0);
    let (hx, hy) = (scale * w / 2.0, scale * h / 2.0);
    ((cx - hx, cx + hx), (cy - hy, cy + hy))
}

/// A [`Workspace`] holding a run's reference and actual paths, over `base` when given.
pub(crate) fn run_plane(run: &Run, base: Option<&Workspace>) -> Workspace {
    let mut ws = base.cloned().unwrap_or_default();
    if !run.reference.is_empty() {
        ws.reference = run.reference.iter().map(|s| (s.x, s.y)).collect();
    }
    if !run.actual.is_empty() {
        ws.actual = run.actual.iter().map(|s| (s.x, s.y)).collect();
    }
    ws
}

fn closed(points: &[Point]) -> Vec<Point> {
    let mut out = points.to_vec();
    if let Some(&first) = points.first() {
        out.push(first);
    }
    out
}

fn finite(points: &[Point]) -> Vec<Point> {
    points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect()
}

/// A legend sample: a 20 px line, dashed or solid (the same element type for both, so that
/// no boxed element is needed).
fn legend_line<DB: DrawingBackend>(
    color: RGBColor,
    width: u32,
    dashed: bool,
) -> impl Fn((i32, i32)) -> EmptyAndTwoPaths<DB> {
    let style = color.stroke_width(width);
    let (a, b) = if dashed { (7, 12) } else { (10, 10) };
    move |(x, y)| {
        EmptyElement::at((x, y))
            + PathElement::new(vec![(0, 0), (a, 0)], style)
            + PathElement::new(vec![(b, 0), (20, 0)], style)
    }
}

type EmptyAndTwoPaths<DB> =
    ComposedElement<(i32, i32), DB, PathElement<(i32, i32)>, PathElement<(i32, i32)>>;

/// What a legend entry shows beside its text.
#[derive(Clone, Copy)]
enum Swatch {
    Line {
        color: RGBColor,
        width: u32,
        dashed: bool,
    },
    Fill(RGBColor),
    Dot(RGBColor),
}

/// A legend drawn by hand in its own strip (plotters clips shapes to the plotting area,
/// so its own legend cannot sit outside the plot).
fn legend(area: &Area<'_>, entries: &[(&str, Swatch)]) -> Result<(), FigureError> {
    if entries.is_empty() {
        return Ok(());
    }
    const ROW: i32 = 22;
    let (w, _) = area.dim_in_pixel();
    let x0 = 10;
    let y0 = MARGIN as i32 + 4;
    let h = ROW * entries.len() as i32 + 12;
    area.draw(&Rectangle::new(
        [(x0, y0), (w as i32 - 6, y0 + h)],
        WHITE.filled(),
    ))?;
    area.draw(&Rectangle::new(
        [(x0, y0), (w as i32 - 6, y0 + h)],
        INK.mix(0.4),
    ))?;
    for (i, (label, swatch)) in entries.iter().enumerate() {
        let y = y0 + 6 + ROW * i as i32 + ROW / 2;
        let x = x0 + 10;
        match *swatch {
            Swatch::Line {
                color,
                width,
                dashed,
            } => {
                let style = color.stroke_width(width);
                if dashed {
                    area.draw(&PathElement::new(vec![(x, y), (x + 9, y)], style))?;
                    area.draw(&PathElement::new(vec![(x + 15, y), (x + 24, y)], style))?;
                } else {
                    area.draw(&PathElement::new(vec![(x, y), (x + 24, y)], style))?;
                }
            }
            Swatch::Fill(color) => {
                area.draw(&Rectangle::new(
                    [(x, y - 6), (x + 24, y + 6)],
                    color.mix(0.85).filled(),
                ))?;
            }
            Swatch::Dot(color) => area.draw(&Circle::new((x + 12, y), 6, color.filled()))?,
        }
        area.draw(&Text::new(
            label.to_string(),
            (x + 32, y),
            tick_font().pos(Pos::new(HPos::Left, VPos::Center)),
        ))?;
    }
    Ok(())
}

/// The plane panel: everything of `ws` that is there, equal aspect ratio, axes in metres,
/// the legend in a strip right of the plot.
pub(crate) fn plane(area: &Area<'_>, title: &str, ws: &Workspace) -> Result<(), FigureError> {
    let area = area.titled(title, panel_font())?;
    let mut xs = Span::EMPTY;
    let mut ys = Span::EMPTY;
    let mut add = |p: &Point| {
        xs.add(p.0);
        ys.add(p.1);
    };
    ws.bounds.iter().for_each(&mut add);
    ws.obstacles.iter().flatten().for_each(&mut add);
    ws.grown.iter().flatten().for_each(&mut add);
    ws.path.iter().for_each(&mut add);
    ws.reference.iter().for_each(&mut add);
    ws.actual.iter().for_each(&mut add);
    ws.start.iter().for_each(&mut add);
    ws.goal.iter().for_each(&mut add);
    if ws.bounds.is_empty() {
        ws.graph_edges.iter().for_each(|(a, b)| {
            add(a);
            add(b);
        });
    }

    let (w, h) = area.dim_in_pixel();
    let legend_width = LEGEND_WIDTH.min(w / 3);
    let (plot_area, legend_area) = area.split_horizontally(w - legend_width);
    let plot = (
        (w - legend_width).saturating_sub(2 * MARGIN + Y_LABEL_AREA),
        h.saturating_sub(2 * MARGIN + X_LABEL_AREA),
    );
    let (xr, yr) = equal_aspect(xs.padded(0.04), ys.padded(0.04), plot);

    let mut chart = ChartBuilder::on(&plot_area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .axis_desc_style(label_font())
        .label_style(tick_font())
        .bold_line_style(INK.mix(0.10))
        .light_line_style(INK.mix(0.0))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .draw()?;

    let mut entries: Vec<(&str, Swatch)> = Vec::new();
    if !ws.graph_edges.is_empty() {
        // Dense graphs (hundreds of obstacles) fade so that the path stays readable.
        let alpha = (0.8 * (200.0 / ws.graph_edges.len() as f64).sqrt()).clamp(0.12, 0.8);
        let style = GRAPH.mix(alpha).stroke_width(1);
        chart.draw_series(
            ws.graph_edges
                .iter()
                .filter(|(a, b)| {
                    a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()
                })
                .map(move |&(a, b)| PathElement::new(vec![a, b], style)),
        )?;
        entries.push((
            "visibility graph",
            Swatch::Line {
                color: GRAPH,
                width: 1,
                dashed: false,
            },
        ));
    }
    if !ws.obstacles.is_empty() {
        chart.draw_series(
            ws.obstacles
                .iter()
                .map(|o| Polygon::new(finite(o), OBSTACLE.mix(0.85).filled())),
        )?;
        entries.push(("obstacle", Swatch::Fill(OBSTACLE)));
    }
    if !ws.grown.is_empty() {
        let style = VERMILION.stroke_width(2);
        chart.draw_series(
            ws.grown
                .iter()
                .map(move |g| PathElement::new(closed(&finite(g)), style)),
        )?;
        entries.push((
            "grown obstacle",
            Swatch::Line {
                color: VERMILION,
                width: 2,
                dashed: false,
            },
        ));
    }
    if !ws.bounds.is_empty() {
        chart.draw_series(std::iter::once(PathElement::new(
            closed(&finite(&ws.bounds)),
            INK.stroke_width(2),
        )))?;
        entries.push((
            "bounds",
            Swatch::Line {
                color: INK,
                width: 2,
                dashed: false,
            },
        ));
    }
    if !ws.path.is_empty() {
        let points = finite(&ws.path);
        chart.draw_series(LineSeries::new(points.clone(), BLUE.stroke_width(3)))?;
        chart.draw_series(points.into_iter().map(|p| Circle::new(p, 3, BLUE.filled())))?;
        entries.push((
            "path",
            Swatch::Line {
                color: BLUE,
                width: 3,
                dashed: false,
            },
        ));
    }
    // The actual trajectory under the dashed reference, so that both show where they meet.
    if !ws.actual.is_empty() {
        chart.draw_series(LineSeries::new(finite(&ws.actual), ORANGE.stroke_width(3)))?;
    }
    if !ws.reference.is_empty() {
        let points = finite(&ws.reference);
        chart.draw_series(DashedLineSeries::new(points, 8, 5, INK.stroke_width(2)))?;
        entries.push((
            "reference",
            Swatch::Line {
                color: INK,
                width: 2,
                dashed: true,
            },
        ));
    }
    if !ws.actual.is_empty() {
        entries.push((
            "actual",
            Swatch::Line {
                color: ORANGE,
                width: 3,
                dashed: false,
            },
        ));
    }
    let marker = |p: Point, label: &str, color: RGBColor| {
        EmptyElement::at(p)
            + Circle::new((0, 0), 6, color.filled())
            + Circle::new((0, 0), 6, WHITE.stroke_width(1))
            + Text::new(label.to_owned(), (9, -18), tick_font())
    };
    if let Some(start) = ws.start {
        chart.draw_series(std::iter::once(marker(start, "start", GREEN)))?;
        entries.push(("start", Swatch::Dot(GREEN)));
    }
    if let Some(goal) = ws.goal {
        chart.draw_series(std::iter::once(marker(goal, "goal", VERMILION)))?;
        entries.push(("goal", Swatch::Dot(VERMILION)));
    }
    if ws.path.is_empty() && ws.start.is_none() && !ws.actual.is_empty() {
        // A bare run: mark where the robot began.
        let first = ws.actual[0];
        chart.draw_series(std::iter::once(Circle::new(first, 5, ORANGE.filled())))?;
        entries.push(("robot start", Swatch::Dot(ORANGE)));
    }
    legend(&legend_area, &entries)
}

/// One time panel: lines over t (s), `y_label` on the vertical axis, a legend when more
/// than one line has a label.
pub(crate) fn time_panel(
    area: &Area<'_>,
    y_label: &str,
    lines: &[Line],
    x_desc: bool,
) -> Result<(), FigureError> {
    let mut ts = Span::EMPTY;
    let mut vs = Span::EMPTY;
    for line in lines {
        for &(t, v) in &line.points {
            if t.is_finite() && v.is_finite() {
                ts.add(t);
                vs.add(v);
            }
        }
    }
    let (t0, t1) = ts.padded(0.0);
    let (v0, v1) = vs.padded(0.08);
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .margin_right(2 * MARGIN)
        .x_label_area_size(if x_desc { X_LABEL_AREA } else { 26 })
        .y_label_area_size(Y_LABEL_AREA + 8)
        .build_cartesian_2d(t0..t1, v0..v1)?;
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(y_label)
        .axis_desc_style(label_font())
        .label_style(tick_font())
        .bold_line_style(INK.mix(0.10))
        .light_line_style(INK.mix(0.04))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .y_labels(6);
    if x_desc {
        mesh.x_desc("t (s)");
    }
    mesh.draw()?;
    // A zero line helps reading errors and signed speeds.
    if v0 < 0.0 && v1 > 0.0 {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(t0, 0.0), (t1, 0.0)],
            INK.mix(0.35).stroke_width(1),
        )))?;
    }
    let mut labelled = 0;
    for line in lines {
        let points: Vec<(f64, f64)> = line
            .points
            .iter()
            .copied()
            .filter(|(t, v)| t.is_finite() && v.is_finite())
            .collect();
        if points.is_empty() {
            continue;
        }
        let style = line.color.stroke_width(2);
        let anno = if line.dashed {
            chart.draw_series(DashedLineSeries::new(points, 8, 5, style))?
        } else {
            chart.draw_series(LineSeries::new(points, style))?
        };
        if !line.label.is_empty() {
            labelled += 1;
            anno.label(line.label.clone())
                .legend(legend_line(line.color, 2, line.dashed));
        }
    }
    if labelled > 0 {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(tick_font())
            .background_style(WHITE.mix(0.85))
            .border_style(INK.mix(0.4))
            .legend_area_size(26)
            .margin(8)
            .draw()?;
    }
    Ok(())
}

/// v over ω, reference dashed and actual solid (figures 4.2, 4.5).
pub(crate) fn speeds(area: &Area<'_>, run: &Run) -> Result<(), FigureError> {
    let panels = area.split_evenly((2, 1));
    let line = |label: &str, points: Vec<(f64, f64)>, color, dashed| Line {
        label: label.to_owned(),
        points,
        color,
        dashed,
    };
    let v = [
        line(
            "v reference",
            run.reference.iter().map(|s| (s.t, s.v)).collect(),
            GREEN,
            true,
        ),
        line(
            "v actual",
            run.actual.iter().map(|s| (s.t, s.v)).collect(),
            BLUE,
            false,
        ),
    ];
    let omega = [
        line(
            "ω reference",
            run.reference.iter().map(|s| (s.t, s.omega)).collect(),
            GREEN,
            true,
        ),
        line(
            "ω actual",
            run.actual.iter().map(|s| (s.t, s.omega)).collect(),
            VERMILION,
            false,
        ),
    ];
    time_panel(&panels[0], "v (m/s)", &v, false)?;
    time_panel(&panels[1], "ω (rad/s)", &omega, true)
}

/// Left and right wheel torques or speeds (figure 4.6), titled.
pub(crate) fn wheels(
    area: &Area<'_>,
    title: &str,
    run: &Run,
    quantity: WheelQuantity,
    x_desc: bool,
) -> Result<(), FigureError> {
    let area = area.titled(title, panel_font())?;
    let (samples, y_label, name) = match quantity {
        WheelQuantity::Torques => (&run.torques, "torque (N·m)", "τ"),
        WheelQuantity::Speeds => (&run.wheel_speeds, "wheel speed (rad/s)", "ω"),
    };
    let lines = [
        Line {
            label: format!("{name} left"),
            points: samples.iter().map(|w| (w.t, w.left)).collect(),
            color: BLUE,
            dashed: false,
        },
        Line {
            label: format!("{name} right"),
            points: samples.iter().map(|w| (w.t, w.right)).collect(),
            color: VERMILION,
            dashed: false,
        },
    ];
    time_panel(&area, y_label, &lines, x_desc)
}

/// Position errors (top) and heading error (bottom) (figures 4.3, 4.7).
pub(crate) fn errors(area: &Area<'_>, errors: &[PoseError]) -> Result<(), FigureError> {
    let panels = area.split_evenly((2, 1));
    let position = [
        Line {
            label: "x error".to_owned(),
            points: errors.iter().map(|e| (e.t, e.x)).collect(),
            color: BLUE,
            dashed: false,
        },
        Line {
            label: "y error".to_owned(),
            points: errors.iter().map(|e| (e.t, e.y)).collect(),
            color: VERMILION,
            dashed: false,
        },
    ];
    let heading = [Line {
        label: "heading error".to_owned(),
        points: errors.iter().map(|e| (e.t, e.theta)).collect(),
        color: GREEN,
        dashed: false,
    }];
    time_panel(&panels[0], "position error (m)", &position, false)?;
    time_panel(&panels[1], "heading error (rad)", &heading, true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_aspect_gives_one_scale_on_both_axes() {
        let ((x0, x1), (y0, y1)) = equal_aspect((-2.0, 2.0), (-1.0, 1.0), (600, 500));
        let sx = (x1 - x0) / 600.0;
        let sy = (y1 - y0) / 500.0;
        assert!((sx - sy).abs() < 1e-12, "{sx} vs {sy}");
        assert!(
            x0 <= -2.0 && x1 >= 2.0 && y0 <= -1.0 && y1 >= 1.0,
            "contains the data"
        );
        assert!(
            ((x0 + x1) / 2.0).abs() < 1e-12 && ((y0 + y1) / 2.0).abs() < 1e-12,
            "centred"
        );
    }

    #[test]
    fn ticks_are_short() {
        assert_eq!(tick(&0.6000000000000001), "0.6");
        assert_eq!(tick(&-0.00001), "0");
        assert_eq!(tick(&10.0), "10");
        assert_eq!(tick(&-1.25), "-1.25");
    }

    #[test]
    fn spans_of_nothing_or_one_value_are_usable_ranges() {
        assert_eq!(Span::EMPTY.padded(0.1), (0.0, 1.0));
        let mut s = Span::EMPTY;
        s.add(f64::NAN);
        s.add(3.0);
        let (lo, hi) = s.padded(0.1);
        assert!(lo < 3.0 && hi > 3.0);
    }
}
