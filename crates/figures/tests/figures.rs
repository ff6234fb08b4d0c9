//! Every figure renders to well-formed SVG with the labels a reader needs.

use rumbo_figures::{
    FigureOptions, Run, State, TimeSeries, WheelPair, WheelQuantity, Workspace, errors_svg,
    speeds_svg, summary_svg, time_series_svg, trajectory_svg, wheels_svg, workspace_svg,
};

/// The thesis map (scenarios/maps/thesis.json) with a hand-made plan over it.
fn thesis_workspace() -> Workspace {
    let tri1 = vec![(0.35, -0.30), (0.70, 0.05), (0.30, 0.25)];
    let tri2 = vec![(-0.55, -0.20), (-0.15, -0.25), (-0.35, 0.30)];
    let grow = |t: &[(f64, f64)]| -> Vec<(f64, f64)> {
        let (cx, cy) = t
            .iter()
            .fold((0.0, 0.0), |a, p| (a.0 + p.0 / 3.0, a.1 + p.1 / 3.0));
        t.iter()
            .map(|p| (cx + 1.6 * (p.0 - cx), cy + 1.6 * (p.1 - cy)))
            .collect()
    };
    let grown = vec![grow(&tri1), grow(&tri2)];
    let mut nodes: Vec<(f64, f64)> = grown.iter().flatten().copied().collect();
    nodes.push((1.2, 0.0));
    nodes.push((-1.0, 0.0));
    let mut graph_edges = Vec::new();
    for (i, a) in nodes.iter().enumerate() {
        for b in &nodes[i + 1..] {
            graph_edges.push((*a, *b));
        }
    }
    Workspace {
        bounds: Workspace::rectangle(-2.0, -2.0, 2.0, 2.0),
        obstacles: vec![tri1, tri2],
        grown,
        graph_edges,
        path: vec![(1.2, 0.0), (0.29, 0.45), (-0.35, 0.5), (-1.0, 0.0)],
        start: Some((1.2, 0.0)),
        goal: Some((-1.0, 0.0)),
        ..Default::default()
    }
}

/// The E1 epicycle (docs/design.md, "The thesis's experiments") and a robot that lags behind
/// it.
fn epicycle_run() -> Run {
    let (a1, a2, w1, w2) = (1.0, 0.25, 0.2, 0.6);
    let reference_at = |t: f64| {
        let (x, y) = (
            a1 * (w1 * t).cos() + a2 * (w2 * t).cos(),
            a1 * (w1 * t).sin() + a2 * (w2 * t).sin(),
        );
        let (dx, dy) = (
            -a1 * w1 * (w1 * t).sin() - a2 * w2 * (w2 * t).sin(),
            a1 * w1 * (w1 * t).cos() + a2 * w2 * (w2 * t).cos(),
        );
        let (ddx, ddy) = (
            -a1 * w1 * w1 * (w1 * t).cos() - a2 * w2 * w2 * (w2 * t).cos(),
            -a1 * w1 * w1 * (w1 * t).sin() - a2 * w2 * w2 * (w2 * t).sin(),
        );
        let v2 = dx * dx + dy * dy;
        State {
            t,
            x,
            y,
            theta: dy.atan2(dx),
            v: v2.sqrt(),
            omega: (ddy * dx - dy * ddx) / v2,
        }
    };
    let times: Vec<f64> = (0..=600).map(|i| i as f64 * 0.1).collect();
    let reference: Vec<State> = times.iter().map(|&t| reference_at(t)).collect();
    let actual: Vec<State> = times
        .iter()
        .map(|&t| {
            let mut s = reference_at((t - 0.8).max(0.0));
            s.t = t;
            let decay = (-t / 2.0).exp();
            s.x += 0.3 * decay;
            s.v *= 1.0 - 0.5 * decay;
            s
        })
        .collect();
    let torques = times
        .iter()
        .map(|&t| WheelPair {
            t,
            left: 0.4 * (-t / 2.0).exp() + 0.05 * (0.6 * t).sin(),
            right: 0.3 * (-t / 2.0).exp() - 0.05 * (0.6 * t).sin(),
        })
        .collect();
    Run {
        reference,
        actual,
        torques,
        wheel_speeds: Vec::new(),
    }
}

fn check(svg: &str, labels: &[&str]) {
    let doc =
        roxmltree::Document::parse(svg).unwrap_or_else(|e| panic!("not well-formed XML: {e}"));
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let texts: Vec<String> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or("").trim().to_owned())
        .collect();
    for label in labels {
        assert!(
            texts.iter().any(|t| t == label),
            "no text {label:?} in {texts:?}"
        );
    }
}

fn keep(name: &str, svg: &str) {
    // Kept for a person to look at: target/figures/<name>.svg.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/figures");
    std::fs::create_dir_all(&dir).unwrap();
    rumbo_figures::save(dir.join(format!("{name}.svg")), svg).unwrap();
}

#[test]
fn workspace_figure_has_every_layer_and_its_legend() {
    let svg = workspace_svg(
        &thesis_workspace(),
        &FigureOptions::titled("Thesis map (figure 4.9)"),
    )
    .unwrap();
    check(
        &svg,
        &[
            "Thesis map (figure 4.9)",
            "x (m)",
            "y (m)",
            "obstacle",
            "grown obstacle",
            "visibility graph",
            "path",
            "start",
            "goal",
            "bounds",
        ],
    );
    // Obstacles are filled polygons.
    assert!(svg.contains("<polygon"), "no filled obstacle");
    keep("workspace", &svg);
}

#[test]
fn workspace_with_trajectories_overlays_them() {
    let mut ws = thesis_workspace();
    ws.reference = ws.path.clone();
    ws.actual = ws.path.iter().map(|p| (p.0 + 0.02, p.1 - 0.02)).collect();
    let svg = workspace_svg(&ws, &FigureOptions::default()).unwrap();
    check(&svg, &["Workspace", "reference", "actual", "path"]);
}

#[test]
fn an_empty_workspace_still_renders() {
    let svg = workspace_svg(&Workspace::default(), &FigureOptions::default()).unwrap();
    check(&svg, &["x (m)", "y (m)"]);
}

#[test]
fn trajectory_figure_shows_reference_and_actual() {
    let svg = trajectory_svg(&epicycle_run(), &FigureOptions::default()).unwrap();
    check(
        &svg,
        &["Trajectories", "x (m)", "y (m)", "reference", "actual"],
    );
    keep("trajectory", &svg);
}

#[test]
fn speeds_figure_has_v_and_omega() {
    let svg = speeds_svg(&epicycle_run(), &FigureOptions::default()).unwrap();
    check(
        &svg,
        &[
            "Speeds",
            "v (m/s)",
            "ω (rad/s)",
            "t (s)",
            "v reference",
            "v actual",
            "ω reference",
            "ω actual",
        ],
    );
    keep("speeds", &svg);
}

#[test]
fn wheels_figure_has_both_wheels() {
    let run = epicycle_run();
    let svg = wheels_svg(&run, WheelQuantity::Torques, &FigureOptions::default()).unwrap();
    check(
        &svg,
        &[
            "Wheel torques",
            "torque (N·m)",
            "t (s)",
            "τ left",
            "τ right",
        ],
    );
    keep("torques", &svg);
    let svg = wheels_svg(&run, WheelQuantity::Speeds, &FigureOptions::default()).unwrap();
    check(&svg, &["Wheel speeds", "wheel speed (rad/s)"]);
}

#[test]
fn errors_figure_has_position_and_heading() {
    let svg = errors_svg(&epicycle_run(), &FigureOptions::default()).unwrap();
    check(
        &svg,
        &[
            "Tracking errors",
            "position error (m)",
            "heading error (rad)",
            "x error",
            "y error",
            "heading error",
        ],
    );
    keep("errors", &svg);
}

#[test]
fn summary_has_the_four_panels() {
    let svg = summary_svg(
        &epicycle_run(),
        Some(&thesis_workspace()),
        &FigureOptions::titled("E3"),
    )
    .unwrap();
    check(
        &svg,
        &[
            "E3",
            "(a) Path",
            "(b) Speeds",
            "(c) Wheel torques",
            "(d) Errors",
            "x (m)",
            "v (m/s)",
            "torque (N·m)",
            "heading error (rad)",
        ],
    );
    keep("summary", &svg);
}

#[test]
fn time_series_figure_draws_any_series() {
    let series = [
        TimeSeries {
            name: "battery".into(),
            t: vec![0.0, 1.0, 2.0],
            y: vec![12.0, 11.9, 11.7],
        },
        TimeSeries {
            name: "limit".into(),
            t: vec![0.0, 2.0],
            y: vec![11.5, 11.5],
        },
    ];
    let svg = time_series_svg(
        &series,
        "voltage (V)",
        &FigureOptions::titled("Battery & <limit>"),
    )
    .unwrap();
    check(
        &svg,
        &[
            "Battery & <limit>",
            "voltage (V)",
            "battery",
            "limit",
            "t (s)",
        ],
    );
}

#[test]
fn non_finite_values_are_skipped_not_fatal() {
    let mut run = epicycle_run();
    run.actual[3].x = f64::NAN;
    run.actual[4].v = f64::INFINITY;
    let figures = [
        (
            trajectory_svg(&run, &FigureOptions::default()).unwrap(),
            "reference",
        ),
        (
            speeds_svg(&run, &FigureOptions::default()).unwrap(),
            "v reference",
        ),
    ];
    for (svg, label) in figures {
        check(&svg, &[label]);
        assert!(
            !svg.contains("NaN") && !svg.contains("inf"),
            "non-finite value leaked into the SVG"
        );
    }
}

// ---------------------------------------------------------------------------------------
// The plotted data: the SVG's polylines (integer pixels) are the data given, mapped
// through one affine map per axis (checked to 1.5 px, the rounding of both ends of the
// fit and of the point).

/// One `<polyline>` of an SVG.
#[derive(Debug)]
struct Polyline {
    /// Its `stroke` colour.
    stroke: String,
    /// Its `stroke-width` (px).
    width: String,
    /// Its points (px).
    points: Vec<(f64, f64)>,
}

/// Every `<polyline>`.
fn polylines(svg: &str) -> Vec<Polyline> {
    let doc = roxmltree::Document::parse(svg).unwrap();
    doc.descendants()
        .filter(|n| n.has_tag_name("polyline"))
        .map(|n| {
            let points = n
                .attribute("points")
                .unwrap_or("")
                .split_whitespace()
                .map(|p| {
                    let (x, y) = p.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect();
            Polyline {
                stroke: n.attribute("stroke").unwrap_or("").to_owned(),
                width: n.attribute("stroke-width").unwrap_or("").to_owned(),
                points,
            }
        })
        .collect()
}

/// The affine map `pixel = a + b · value` through the smallest and largest values.
fn fit(values: &[f64], pixels: &[f64]) -> (f64, f64) {
    assert_eq!(values.len(), pixels.len());
    let lo = (0..values.len())
        .min_by(|&i, &j| values[i].total_cmp(&values[j]))
        .unwrap();
    let hi = (0..values.len())
        .max_by(|&i, &j| values[i].total_cmp(&values[j]))
        .unwrap();
    let b = (pixels[hi] - pixels[lo]) / (values[hi] - values[lo]);
    (pixels[lo] - b * values[lo], b)
}

fn assert_mapped(what: &str, (a, b): (f64, f64), values: &[f64], pixels: &[f64]) {
    assert_eq!(values.len(), pixels.len(), "{what}: point count");
    for (k, (&v, &p)) in values.iter().zip(pixels).enumerate() {
        assert!(
            (a + b * v - p).abs() <= 1.5,
            "{what} point {k}: value {v} drawn at {p} px, the axis puts it at {} px",
            a + b * v
        );
    }
}

#[test]
fn time_series_lines_are_the_data_through_the_axes() {
    let series = [
        TimeSeries {
            name: "battery".into(),
            t: vec![0.0, 1.0, 2.0],
            y: vec![12.0, 11.9, 11.7],
        },
        TimeSeries {
            name: "limit".into(),
            t: vec![0.0, 2.0],
            y: vec![11.5, 11.5],
        },
    ];
    let svg = time_series_svg(&series, "voltage (V)", &FigureOptions::default()).unwrap();
    let lines = polylines(&svg);
    let battery: Vec<_> = lines.iter().filter(|l| l.points.len() == 3).collect();
    assert_eq!(battery.len(), 1, "one 3-point line: {lines:?}");
    let Polyline {
        stroke, points: b, ..
    } = battery[0];
    let xs: Vec<f64> = b.iter().map(|p| p.0).collect();
    let ys: Vec<f64> = b.iter().map(|p| p.1).collect();
    let x_map = fit(&series[0].t, &xs);
    let y_map = fit(&series[0].y, &ys);
    assert_mapped("battery t", x_map, &series[0].t, &xs);
    assert_mapped("battery y", y_map, &series[0].y, &ys);
    assert!(x_map.1 > 0.0 && y_map.1 < 0.0, "t grows right, volts up");
    // The limit: another colour, over the whole time axis, at 11.5 V on the same axes.
    let limit: Vec<_> = lines
        .iter()
        .filter(|l| {
            l.points.len() == 2
                && &l.stroke != stroke
                && l.width == "2"
                && (l.points[1].0 - l.points[0].0).abs() > 100.0
        })
        .collect();
    assert_eq!(limit.len(), 1, "{lines:?}");
    let l = &limit[0].points;
    assert_mapped("limit t", x_map, &series[1].t, &[l[0].0, l[1].0]);
    assert_mapped("limit y", y_map, &series[1].y, &[l[0].1, l[1].1]);
}

#[test]
fn trajectory_and_speed_lines_are_every_sample() {
    let run = epicycle_run();
    let n = run.actual.len();
    // The actual path: one solid line of every sample, x and y each through its axis.
    let svg = trajectory_svg(&run, &FigureOptions::default()).unwrap();
    let lines = polylines(&svg);
    let full: Vec<_> = lines.iter().filter(|l| l.points.len() == n).collect();
    assert_eq!(full.len(), 1, "one line of {n} points");
    let px: Vec<f64> = full[0].points.iter().map(|p| p.0).collect();
    let py: Vec<f64> = full[0].points.iter().map(|p| p.1).collect();
    let x: Vec<f64> = run.actual.iter().map(|s| s.x).collect();
    let y: Vec<f64> = run.actual.iter().map(|s| s.y).collect();
    let (xm, ym) = (fit(&x, &px), fit(&y, &py));
    assert_mapped("actual x", xm, &x, &px);
    assert_mapped("actual y", ym, &y, &py);
    assert!(xm.1 > 0.0 && ym.1 < 0.0);
    // Speeds: v actual and ω actual, every sample, over the same time axis.
    let svg = speeds_svg(&run, &FigureOptions::default()).unwrap();
    let lines = polylines(&svg);
    let full: Vec<_> = lines.iter().filter(|l| l.points.len() == n).collect();
    assert_eq!(full.len(), 2, "v actual and ω actual");
    let t: Vec<f64> = run.actual.iter().map(|s| s.t).collect();
    let v: Vec<f64> = run.actual.iter().map(|s| s.v).collect();
    let w: Vec<f64> = run.actual.iter().map(|s| s.omega).collect();
    let mut matched = [false, false];
    for Polyline { points: pts, .. } in &full {
        let pt: Vec<f64> = pts.iter().map(|p| p.0).collect();
        let pv: Vec<f64> = pts.iter().map(|p| p.1).collect();
        assert_mapped("t", fit(&t, &pt), &t, &pt);
        for (k, data) in [&v, &w].into_iter().enumerate() {
            let m = fit(data, &pv);
            if m.1 < 0.0
                && data
                    .iter()
                    .zip(&pv)
                    .all(|(d, p)| (m.0 + m.1 * d - p).abs() <= 1.5)
            {
                matched[k] = true;
            }
        }
    }
    assert_eq!(matched, [true, true], "v and ω each drawn as their samples");
}

#[test]
fn workspace_layers_are_the_map_through_the_axes() {
    let ws = thesis_workspace();
    let svg = workspace_svg(&ws, &FigureOptions::default()).unwrap();
    let lines = polylines(&svg);
    // The bounds: the one closed 5-point line, corners (−2, −2) … (−2, 2).
    let bounds: Vec<_> = lines
        .iter()
        .filter(|l| l.points.len() == ws.bounds.len() + 1)
        .collect();
    assert_eq!(bounds.len(), 1, "{lines:?}");
    let b = &bounds[0].points;
    let bx: Vec<f64> = ws
        .bounds
        .iter()
        .chain(&ws.bounds[..1])
        .map(|p| p.0)
        .collect();
    let by: Vec<f64> = ws
        .bounds
        .iter()
        .chain(&ws.bounds[..1])
        .map(|p| p.1)
        .collect();
    let xm = fit(&bx, &b.iter().map(|p| p.0).collect::<Vec<_>>());
    let ym = fit(&by, &b.iter().map(|p| p.1).collect::<Vec<_>>());
    assert!(xm.1 > 0.0 && ym.1 < 0.0);
    let check = |what: &str, data: &[(f64, f64)], pixels: &[(f64, f64)]| {
        let dx: Vec<f64> = data.iter().map(|p| p.0).collect();
        let dy: Vec<f64> = data.iter().map(|p| p.1).collect();
        assert_mapped(
            what,
            xm,
            &dx,
            &pixels.iter().map(|p| p.0).collect::<Vec<_>>(),
        );
        assert_mapped(
            what,
            ym,
            &dy,
            &pixels.iter().map(|p| p.1).collect::<Vec<_>>(),
        );
    };
    // The path: the one line of width 3 (its legend swatch aside), every waypoint.
    let path: Vec<_> = lines
        .iter()
        .filter(|l| l.width == "3" && l.points.len() > 2)
        .collect();
    assert_eq!(path.len(), 1, "{lines:?}");
    check("path", &ws.path, &path[0].points);
    // Each grown obstacle: a closed outline of its vertices.
    for (i, g) in ws.grown.iter().enumerate() {
        let closed: Vec<(f64, f64)> = g.iter().chain(&g[..1]).copied().collect();
        let found = lines
            .iter()
            .filter(|l| l.points.len() == closed.len())
            .any(|l| {
                closed.iter().zip(&l.points).all(|(d, p)| {
                    (xm.0 + xm.1 * d.0 - p.0).abs() <= 1.5 && (ym.0 + ym.1 * d.1 - p.1).abs() <= 1.5
                })
            });
        assert!(found, "grown obstacle {i} not drawn at its vertices");
    }
    // Each obstacle: a filled polygon at its vertices.
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let polygons: Vec<Vec<(f64, f64)>> = doc
        .descendants()
        .filter(|n| n.has_tag_name("polygon"))
        .map(|n| {
            n.attribute("points")
                .unwrap()
                .split_whitespace()
                .map(|p| {
                    let (x, y) = p.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect()
        })
        .collect();
    for (i, o) in ws.obstacles.iter().enumerate() {
        assert!(
            polygons.iter().any(|p| p.len() == o.len()
                && o.iter()
                    .zip(p)
                    .all(|(d, q)| (xm.0 + xm.1 * d.0 - q.0).abs() <= 1.5
                        && (ym.0 + ym.1 * d.1 - q.1).abs() <= 1.5)),
            "obstacle {i} not filled at its vertices: {polygons:?}"
        );
    }
}
