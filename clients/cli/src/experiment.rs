//! `rumbo experiment e1|e2|e3|all`: the thesis's experiments (chapter 4; their scenario
//! files are in `scenarios/`) through the five services, started here in lock-step mode,
//! with the metrics printed beside the thesis's and the figures written to `--out`.

use std::path::PathBuf;
use std::process::ExitCode;

use crate::output::{out, outln};
use anyhow::Context;
use clap::{Args, ValueEnum};
use rumbo_lab::experiment::{self, ExperimentResult, Settings};
use rumbo_lab::scenario;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum Which {
    /// De Luca tracking of the epicycle (thesis 4.2).
    E1,
    /// Artificial-potential tracking from 0.3 m off the curve (thesis 4.3).
    E2,
    /// The full mission: plan, smooth, track (thesis 4.4).
    E3,
    /// All three.
    All,
}

#[derive(Debug, Args)]
#[command(
    after_help = "Examples:\n  rumbo experiment all\n  rumbo experiment e2 --thesis-gains\n  rumbo experiment e3 --out figures --json"
)]
pub(crate) struct ExperimentArgs {
    /// Which experiment.
    which: Which,
    /// Run the thesis's exact laws and gains instead of rumbo's best settings.
    #[arg(long)]
    thesis_gains: bool,
    /// Where to write the figures (SVG) and results.json.
    #[arg(long, default_value = "out/experiments")]
    out: PathBuf,
    /// Print one JSON document instead of the table.
    #[arg(long)]
    json: bool,
    /// Folder of the scenario files (default: `scenarios/` of this checkout).
    #[arg(long)]
    scenarios: Option<PathBuf>,
    /// Folder of the service binaries (default: next to this `rumbo`).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
}

fn ids(which: Which) -> Vec<&'static str> {
    match which {
        Which::E1 => vec!["e1"],
        Which::E2 => vec!["e2"],
        Which::E3 => vec!["e3"],
        Which::All => vec!["e1", "e2", "e3"],
    }
}

/// The metrics of a result beside the thesis's, one line per figure.
fn table(results: &[ExperimentResult]) -> String {
    let mut out = String::new();
    out.push_str("| experiment | settings | arrived | max pos. error (m) | RMS pos. error (m) | max heading error (rad) | mean distance (m) | max wheel torque (N·m) | thesis | wall time (s) |\n");
    out.push_str("|---|---|---|---:|---:|---:|---:|---:|---|---:|\n");
    for r in results {
        let thesis: Vec<String> = r.thesis.iter().map(|(k, v)| format!("{k} {v}")).collect();
        out.push_str(&format!(
            "| {} | {} | {} | {:.4} | {:.4} | {:.3} | {:.4} | {:.3} | {} | {:.2} |\n",
            r.id,
            r.settings.key(),
            if r.arrived { "yes" } else { "no" },
            r.metrics.max_position_error,
            r.metrics.rms_position_error,
            r.metrics.max_heading_error,
            r.metrics.mean_distance,
            r.metrics.max_wheel_torque,
            thesis.join(", "),
            r.wall_time
        ));
    }
    for r in results {
        for e in &r.expectations {
            out.push_str(&format!(
                "{} {}: {} = {:.4} (needs {} {}) {}\n",
                r.id,
                r.settings.key(),
                e.name,
                e.value,
                if e.name == "vertices_touched" || e.name == "arrived" {
                    "="
                } else {
                    "<"
                },
                e.bound,
                if e.ok { "ok" } else { "NOT MET" }
            ));
        }
    }
    out
}

pub(crate) async fn run(args: ExperimentArgs) -> anyhow::Result<ExitCode> {
    let dir = args
        .scenarios
        .clone()
        .unwrap_or_else(scenario::scenarios_dir);
    let bin = args
        .bin_dir
        .clone()
        .unwrap_or_else(rumbo_lab::stack::bin_dir);
    let settings = if args.thesis_gains {
        Settings::Thesis
    } else {
        Settings::Rumbo
    };
    let ids = ids(args.which);
    if !args.json {
        eprintln!(
            "starting the five services in lock-step mode ({})",
            bin.display()
        );
    }
    let lab = experiment::lab_for(&bin, &dir, &ids, "warn")
        .await
        .context("cannot start the services")?;
    let mut results = Vec::new();
    let mut failure = None;
    for id in &ids {
        let result = match *id {
            "e3" => {
                let s = scenario::mission(&dir)?;
                experiment::run_mission(&lab, id, &s, &dir, settings).await
            }
            _ => {
                let s = scenario::tracking(&dir, id)?;
                experiment::run_tracking(&lab, id, &s, settings).await
            }
        };
        match result {
            Ok(r) => results.push(r),
            Err(e) => {
                failure = Some(format!("{id}: {e}"));
                break;
            }
        }
    }
    lab.stop().await;
    if let Some(f) = failure {
        anyhow::bail!(f);
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let doc = serde_json::json!({ "experiments": results });
    std::fs::write(
        args.out.join("results.json"),
        serde_json::to_string_pretty(&doc)?,
    )?;
    crate::experiment_figures::write(&results, &args.out)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&doc)?)?;
    } else {
        out!("{}", table(&results))?;
        outln!("figures and results.json in {}", args.out.display())?;
    }
    let all_ok = results
        .iter()
        .all(|r| r.arrived && r.expectations.iter().all(|e| e.ok));
    Ok(if all_ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
