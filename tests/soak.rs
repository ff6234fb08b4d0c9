//! The soak of issue #9 (ignored by default; run by hand, about an hour, see
//! `scripts/soak.sh`): the five services of a lab run the thesis's experiments E1, E2 and
//! E3 over and over (lock-step, so every mission goes through planner → trajectory →
//! controller → gateway → simulator), one round every `SOAK_PERIOD` (default 5) s for
//! `SOAK_SECONDS` (default 3600) s, while the resident memory (VmRSS) of every process is
//! sampled each `SOAK_SAMPLE` (default 60) s. Beside each round's experiments,
//! `SOAK_REALTIME` (default 10) real-time robots each follow one lap of a small circle at
//! 10 Hz at the same time (the controller's shared ControlFleet stream and its beat, the
//! gateway's fleet link), and must arrive back where they started (a failed lap is
//! printed at once and fails the soak at its end). It prints the samples
//! and, per process, the growth from the end of the warm-up (the first sixth of the run)
//! to the end; it fails if a mission or a lap fails or a process grows by more than
//! `SOAK_MAX_GROWTH_MB` (default 8) MB.

use std::path::Path;
use std::time::{Duration, Instant};

use rumbo_contract_tests::env_or;
use rumbo_lab::experiment::{self, Settings};
use rumbo_lab::scenario;
use rumbo_lab::stack::{Lab, LabRobot};
use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as ctl;
use rumbo_proto::simulator::v1 as sim;
use tonic::transport::Channel;

/// Radius (m) and angular rate (rad/s) of the real-time robots' lap: 0.15 m/s, 6.3 s.
const LAP_RADIUS: f64 = 0.15;
const LAP_RATE: f64 = 1.0;

/// One counter-clockwise lap of a circle through the origin, heading +x there.
fn lap() -> common::Trajectory {
    common::Trajectory {
        summary: Some(common::TrajectorySummary {
            duration: std::f64::consts::TAU / LAP_RATE,
            ..Default::default()
        }),
        curve: Some(common::ReferenceCurve {
            curve: Some(common::reference_curve::Curve::Circle(common::Circle {
                center: Some(common::Vec2 {
                    x: 0.0,
                    y: LAP_RADIUS,
                }),
                radius: LAP_RADIUS,
                angular_rate: LAP_RATE,
                phase: -std::f64::consts::FRAC_PI_2,
            })),
        }),
        ..Default::default()
    }
}

/// Every real-time robot follows one lap at once; the reason of each that did not arrive.
async fn laps(controller: Channel, ids: Vec<String>) -> Vec<String> {
    let follows = ids.into_iter().map(|robot_id| {
        let mut client =
            ctl::controller_service_client::ControllerServiceClient::new(controller.clone());
        async move {
            let request = ctl::FollowRequest {
                robot_id: robot_id.clone(),
                trajectory: Some(lap()),
                rate_hz: 10.0,
                goal_tolerance: 0.05,
                settle_time: 3.0,
                ..Default::default()
            };
            let mut stream = match client.follow(request).await {
                Ok(r) => r.into_inner(),
                Err(s) => return Some(format!("{robot_id}: {:?} {}", s.code(), s.message())),
            };
            loop {
                match tokio::time::timeout(Duration::from_secs(30), stream.message()).await {
                    Ok(Ok(Some(m))) => {
                        if let Some(r) = m.result {
                            return (r.status() != ctl::FollowStatus::Arrived)
                                .then(|| format!("{robot_id}: {:?} {}", r.status(), r.reason));
                        }
                    }
                    Ok(Ok(None)) => return Some(format!("{robot_id}: no result")),
                    Ok(Err(s)) => return Some(format!("{robot_id}: {s}")),
                    Err(_) => return Some(format!("{robot_id}: the stream stalled")),
                }
            }
        }
    });
    futures::future::join_all(follows)
        .await
        .into_iter()
        .flatten()
        .collect()
}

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
    let realtime: usize = env_or("SOAK_REALTIME", 10);
    let e1 = scenario::tracking(&dir, "e1").unwrap();
    let e2 = scenario::tracking(&dir, "e2").unwrap();
    let e3 = scenario::mission(&dir).unwrap();
    let mut robots = vec![
        experiment::robot("e1", &e1.robot, &e1.noise, experiment::tracking_start(&e1)).unwrap(),
        experiment::robot("e2", &e2.robot, &e2.noise, experiment::tracking_start(&e2)).unwrap(),
        experiment::robot("e3", &e3.robot, &e3.noise, experiment::mission_start(&e3)).unwrap(),
    ];
    let rt_ids: Vec<String> = (0..realtime).map(|i| format!("rt{i}")).collect();
    for id in &rt_ids {
        let mut spawn = robots[0].spawn.clone();
        spawn.robot_id = id.clone();
        spawn.clock = sim::Clock::Realtime as i32;
        spawn.initial_pose = Some(common::Pose2::default());
        robots.push(LabRobot {
            spawn,
            ..robots[0].clone()
        });
    }
    let lab = Lab::start(&bin, &robots, "warn")
        .await
        .expect("the lab starts");
    let processes = [
        &lab.planner,
        &lab.trajectory,
        &lab.controller,
        &lab.gateway,
        &lab.simulator,
    ];
    let pids: Vec<u32> = processes.iter().map(|p| p.id().expect("running")).collect();
    println!(
        "\nSoak: E1 + E2 + E3 and {realtime} real-time laps every {period} s for {seconds} s; VmRSS (MB) every {sample} s"
    );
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
    let mut failed_laps: Vec<String> = Vec::new();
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
        let laps = tokio::spawn(laps(lab.controller.channel.clone(), rt_ids.clone()));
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
        // A lap that fails is reported (and fails the soak at its end), so that one bad
        // moment does not cost the hour's memory samples.
        for reason in laps.await.expect("the laps task") {
            println!("round {rounds}: a lap failed: {reason}");
            failed_laps.push(format!("round {rounds}: {reason}"));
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
        "\n{rounds} rounds (3 missions and {realtime} laps each); round wall median {:.3} s, max {:.3} s",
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
    println!(
        "{} of {} laps failed",
        failed_laps.len(),
        rounds * realtime as u64
    );
    assert!(failed_laps.is_empty(), "laps failed: {failed_laps:?}");
    assert!(
        worst <= max_growth,
        "a process grew by {worst:.1} MB after the warm-up (at most {max_growth} MB)"
    );
}
