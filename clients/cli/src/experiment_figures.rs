//! The figures of `rumbo experiment`, as the thesis draws them (chapter 4): reference and
//! actual trajectory (4.1, 4.4), v and ω (4.2, 4.5), wheel speeds (4.6), errors (4.3, 4.7),
//! the workspace with grown obstacles, graph and path (4.8-4.9), and the 4-panel summary
//! (4.10).

use std::path::Path;

use anyhow::Context;
use rumbo_figures::{FigureOptions, Run, State, WheelPair, WheelQuantity, Workspace};
use rumbo_lab::experiment::ExperimentResult;

fn run_of(r: &ExperimentResult) -> Run {
    let reference = r
        .steps
        .iter()
        .map(|s| State {
            t: s.t,
            x: s.ref_x,
            y: s.ref_y,
            theta: s.ref_theta,
            v: s.ref_v,
            omega: s.ref_omega,
        })
        .collect();
    let actual = r
        .steps
        .iter()
        .map(|s| State {
            t: s.t,
            x: s.x,
            y: s.y,
            theta: s.theta,
            v: s.cmd_v,
            omega: s.cmd_omega,
        })
        .collect();
    let wheel_speeds = r
        .steps
        .iter()
        .map(|s| WheelPair {
            t: s.t,
            left: s.cmd_left,
            right: s.cmd_right,
        })
        .collect();
    Run {
        reference,
        actual,
        torques: Vec::new(),
        wheel_speeds,
    }
}

fn workspace_of(r: &ExperimentResult) -> Option<Workspace> {
    let p = r.plan.as_ref()?;
    let pt = |v: &[f64; 2]| (v[0], v[1]);
    Some(Workspace {
        bounds: p.bounds.iter().map(pt).collect(),
        obstacles: p
            .obstacles
            .iter()
            .map(|o| o.iter().map(pt).collect())
            .collect(),
        grown: p.grown.iter().map(|o| o.iter().map(pt).collect()).collect(),
        graph_edges: p
            .graph_edges
            .iter()
            .map(|e| (pt(&e[0]), pt(&e[1])))
            .collect(),
        path: p.path.iter().map(pt).collect(),
        start: p.path.first().map(pt),
        goal: p.path.last().map(pt),
        ..Default::default()
    })
}

/// Writes every figure of every result into `out`.
pub(crate) fn write(results: &[ExperimentResult], out: &Path) -> anyhow::Result<()> {
    for r in results {
        let stem = format!("{}-{}", r.id.to_lowercase(), r.settings.key());
        let run = run_of(r);
        let title =
            |what: &str| FigureOptions::titled(format!("{} ({}): {what}", r.id, r.settings.key()));
        let mut figures = vec![
            (
                "trajectory",
                rumbo_figures::trajectory_svg(&run, &title("reference and actual trajectory"))?,
            ),
            (
                "speeds",
                rumbo_figures::speeds_svg(
                    &run,
                    &title("v and ω (commanded) against the reference"),
                )?,
            ),
            (
                "wheels",
                rumbo_figures::wheels_svg(
                    &run,
                    WheelQuantity::Speeds,
                    &title("commanded wheel speeds"),
                )?,
            ),
            (
                "errors",
                rumbo_figures::errors_svg(&run, &title("tracking errors"))?,
            ),
        ];
        let ws = workspace_of(r);
        if let Some(ws) = &ws {
            figures.push((
                "workspace",
                rumbo_figures::workspace_svg(
                    ws,
                    &title("grown obstacles, visibility graph and path"),
                )?,
            ));
        }
        figures.push((
            "summary",
            rumbo_figures::summary_svg(&run, ws.as_ref(), &title(&r.title))?,
        ));
        for (name, svg) in figures {
            let path = out.join(format!("{stem}-{name}.svg"));
            std::fs::write(&path, svg)
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
    }
    Ok(())
}
