//! The soak of issue #9 (ignored by default; run by hand, about an hour, see
//! `scripts/soak.sh`): the five services of a lab run the thesis's experiments E1, E2 and
//! E3 over and over (lock-step, so every mission goes through planner → trajectory →
//! controller → gateway → simulator), one round every `SOAK_PERIOD` (default 5) s for
//! `SOAK_SECONDS` (default 3600) s, while the resident memory (VmRSS) of every process is
//! sampled each `SOAK_SAMPLE` (default 60) s. It prints the samples and, per process, the
//! growth from the end of the warm-up (the first sixth of the run) to the end; it fails
//! if a mission fails or a process grows by more than `SOAK_MAX_GROWTH_MB` (default 8) MB.

use std::path::Path;
use std::time::{Duration, Instant};

use rumbo_contract_tests::env_or;
use rumbo_lab::experiment::{self, Settings};
use rumbo_lab::scenario;

/// VmRSS of `pid` (MB).
fn rss_mb(pid: u32) -> f64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "soak: about an hour; run by hand (scripts/soak.sh)"]
async fn soak_memory_stays_flat() {
    let seconds: f64 = env_or("SOAK_SECONDS", 3600.0);
    let period: f64 = env_or("SOAK_PERIOD", 5.0);
    let sample: f64 = env_or("SOAK_SAMPLE", 60.0);
    let max_growth: f64 = env_or("SOAK_MAX_GROWTH_MB", 8.0);
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let bin = rumbo_lab::stack::bin_dir();
    let lab = experiment::lab_for(&bin, &dir, &["e1", "e2", "e3"], "warn")
        .await
        .expect("the lab starts");
    let e1 = scenario::tracking(&dir, "e1").unwrap();
    let e2 = scenario::tracking(&dir, "e2").unwrap();
    let e3 = scenario::mission(&dir).unwrap();
    let processes = [
        &lab.planner,
        &lab.trajectory,
        &lab.controller,
        &lab.gateway,
        &lab.simulator,
    ];
    let pids: Vec<u32> = processes.iter().map(|p| p.id().expect("running")).collect();
    println!("\nSoak: E1 + E2 + E3 every {period} s for {seconds} s; VmRSS (MB) every {sample} s");
    println!(
        "| t (s) | rounds | {} |",
        processes
            .iter()
            .map(|p| p.name)
            .collect::<Vec<_>>()
            .join(" | ")
    );
    println!("|---:|---:|{}", "---:|".repeat(processes.len()));
    let started = Instant::now();
    let mut samples: Vec<(f64, Vec<f64>)> = Vec::new();
    let mut next_sample = 0.0;
    let mut rounds = 0u64;
    let mut walls = Vec::new();
    loop {
        let t = started.elapsed().as_secs_f64();
        if t >= next_sample {
            let rss: Vec<f64> = pids.iter().map(|&p| rss_mb(p)).collect();
            println!(
                "| {t:.0} | {rounds} | {} |",
                rss.iter()
                    .map(|m| format!("{m:.1}"))
                    .collect::<Vec<_>>()
                    .join(" | ")
            );
            samples.push((t, rss));
            next_sample += sample;
        }
        if t >= seconds {
            break;
        }
        let round = Instant::now();
        for r in [
            experiment::run_tracking(&lab, "e1", &e1, Settings::Rumbo).await,
            experiment::run_tracking(&lab, "e2", &e2, Settings::Rumbo).await,
            experiment::run_mission(&lab, "e3", &e3, &dir, Settings::Rumbo).await,
        ] {
            let r = r.unwrap_or_else(|e| panic!("round {rounds}: {e}"));
            assert!(
                r.arrived,
                "round {rounds}: {} {}: {}",
                r.id, r.status, r.reason
            );
        }
        walls.push(round.elapsed().as_secs_f64());
        rounds += 1;
        let rest = period - round.elapsed().as_secs_f64();
        if rest > 0.0 {
            tokio::time::sleep(Duration::from_secs_f64(rest)).await;
        }
    }
    walls.sort_by(f64::total_cmp);
    let warm = samples
        .iter()
        .find(|(t, _)| *t >= seconds / 6.0)
        .unwrap_or(&samples[0])
        .clone();
    let last = samples.last().unwrap().clone();
    println!(
        "\n{rounds} rounds (3 missions each); round wall median {:.3} s, max {:.3} s",
        walls[walls.len() / 2],
        walls[walls.len() - 1]
    );
    println!(
        "| process | VmRSS at {:.0} s (MB) | at {:.0} s (MB) | growth (MB) |",
        warm.0, last.0
    );
    println!("|---|---:|---:|---:|");
    let mut worst = 0.0f64;
    for (k, p) in processes.iter().enumerate() {
        let growth = last.1[k] - warm.1[k];
        worst = worst.max(growth);
        println!(
            "| {} | {:.1} | {:.1} | {growth:+.1} |",
            p.name, warm.1[k], last.1[k]
        );
    }
    lab.stop().await;
    assert!(
        worst <= max_growth,
        "a process grew by {worst:.1} MB after the warm-up (at most {max_growth} MB)"
    );
}
