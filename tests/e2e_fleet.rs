//! Benchmarks of the closed loop through the processes (ignored by default; they print a
//! table and assert nothing about time): `e1_lockstep_wall_time` (E1 in lock-step,
//! `BENCH_E1_RUNS` times) and `fleet_realtime` (`FLEET_SIZES` real-time robots at 10 Hz for
//! `FLEET_SECONDS` s, per `FLEET_PRIORITIES`; sustained while every Follow arrives and the
//! worst per-robot p99 loop-period error is under 5 ms). Run with release binaries:
//! `bash scripts/bench-follow.sh`. What each reports: docs/testing.md, "e2e_fleet".

#[path = "e2e_stack.rs"]
mod stack;

use std::time::{Duration, Instant};

use rumbo_contract_tests::{cpu_seconds_of, env_or, machine_cpu_seconds, metrics};
use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as ctl;
use rumbo_proto::simulator::v1 as sim;
use stack::{Stack, StackOptions, epicycle, finish, line, robot};

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg").unwrap_or_default()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "benchmark: run with --ignored --nocapture (scripts/bench-follow.sh)"]
async fn e1_lockstep_wall_time() {
    let e = common::Epicycle {
        a1: 1.0,
        a2: 0.25,
        w1: 0.2,
        w2: 0.6,
        phi1: 0.0,
        phi2: 0.0,
        center: None,
    };
    let runs: usize = env_or("BENCH_E1_RUNS", 5);
    let robots: Vec<_> = (0..runs)
        .map(|i| sim::SpawnRobotRequest {
            noise: Some(sim::PoseNoise {
                position_stddev: 0.001,
                heading_stddev: 0.005,
                latency: 0.01,
                dropout_probability: 0.01,
                rate_hz: 120.0,
                resolution: 0.001,
            }),
            seed: 1,
            // On the curve's start (1.25, 0) heading +y.
            ..robot(
                &format!("e1-{i}"),
                sim::Clock::Lockstep,
                (1.25, 0.0, std::f64::consts::FRAC_PI_2),
            )
        })
        .collect();
    let stack = Stack::start(&robots).await;
    let mut walls = Vec::new();
    let mut steps = 0;
    for i in 0..runs {
        let request = ctl::FollowRequest {
            robot_id: format!("e1-{i}"),
            trajectory: Some(epicycle(e, 60.0)),
            controller: Some(ctl::ControllerSpec {
                law: Some(ctl::controller_spec::Law::DeLuca(ctl::DeLucaLaw::default())),
                output: common::CommandMode::WheelSpeeds as i32,
                robot: None,
            }),
            rate_hz: 10.0,
            metrics_from: 10.0,
            ..Default::default()
        };
        let started = Instant::now();
        let mut s = stack
            .controller()
            .follow(request)
            .await
            .unwrap()
            .into_inner();
        let (_, result) = finish(&mut s).await;
        walls.push(started.elapsed().as_secs_f64());
        steps = result.metrics.unwrap().steps;
        assert_eq!(result.status(), ctl::FollowStatus::Arrived, "{result:?}");
    }
    walls.sort_by(f64::total_cmp);
    println!(
        "\nE1 in lock-step through simulator + gateway + controller (60 s of robot time, {steps} steps)"
    );
    println!(
        "| runs | min wall (s) | median wall (s) | max wall (s) | robot-time speed-up (median) |"
    );
    println!("|---|---|---|---|---|");
    let median = walls[walls.len() / 2];
    println!(
        "| {runs} | {:.3} | {median:.3} | {:.3} | {:.0}x |",
        walls[0],
        walls[walls.len() - 1],
        60.0 / median
    );
    println!("load average: {}", load_average());
}

struct SizeResult {
    n: usize,
    arrived: usize,
    other: Vec<String>,
    worst_p99: f64,
    mean_p99: f64,
    max_error: f64,
    /// Largest position error of any robot (m), a check that the loop tracked.
    max_position_error: f64,
    /// CPU cores used by simulator, gateway, controller and this test process (the
    /// Follow clients) over the run.
    cores: [f64; 4],
    /// Cores the whole machine was busy, and cores stolen by the hypervisor.
    machine_busy: f64,
    steal: f64,
    /// p99 lateness of a bare 100 ms sleep loop in the test process over the run (s).
    machine_p99: f64,
    /// Share of that loop's wake-ups late by more than 5 ms.
    machine_late_share: f64,
    /// Share of all the controller's loop periods off by more than 5 ms, and a bound on
    /// the 99th percentile of one beat's work (s), from its metrics.
    loop_off_share: f64,
    beat_p99: f64,
    wall: f64,
}

async fn run_fleet(n: usize, seconds: f64, priority: u8) -> SizeResult {
    let robots: Vec<_> = (0..n)
        .map(|i| sim::SpawnRobotRequest {
            // Light motion capture (30 Hz) keeps the simulator's stream rate at
            // 40 observations per robot per second.
            noise: Some(sim::PoseNoise {
                position_stddev: 0.001,
                heading_stddev: 0.005,
                latency: 0.01,
                dropout_probability: 0.0,
                rate_hz: 30.0,
                resolution: 0.001,
            }),
            seed: i as u64,
            ..robot(&format!("f{i}"), sim::Clock::Realtime, (0.0, 0.0, 0.0))
        })
        .collect();
    let options = StackOptions {
        server_toml: "max_concurrent_requests = 100000".into(),
        controller_server_toml: format!(
            "realtime_priority = {priority}\nmetrics_address = \"127.0.0.1:0\""
        ),
        controller_toml: "max_follows = 100000".into(),
        ..Default::default()
    };
    let stack = Stack::start_with(&robots, options).await;
    let servers = || {
        [
            &stack.simulator,
            stack.gateway.as_ref().expect("the gateway runs"),
            &stack.controller,
        ]
    };
    let me = std::process::id();
    let cpu = || {
        let [a, b, c] = servers().map(|s| s.cpu_seconds().unwrap_or(0.0));
        [a, b, c, cpu_seconds_of(me).unwrap_or(0.0)]
    };
    let cpu_before = cpu();
    let machine_before = machine_cpu_seconds().unwrap_or_default();
    // The machine's own jitter over the same time: a bare thread of this process waking
    // every 100 ms, its lateness (s) recorded, the control group of the loop's numbers.
    let stop_probe = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let probe = {
        let stop = stop_probe.clone();
        std::thread::spawn(move || {
            let mut late = Vec::new();
            let mut next = Instant::now();
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                next += Duration::from_millis(100);
                std::thread::sleep(next.saturating_duration_since(Instant::now()));
                late.push(Instant::now().saturating_duration_since(next).as_secs_f64());
            }
            late
        })
    };
    let started = Instant::now();
    let mut tasks = Vec::new();
    for i in 0..n {
        let mut c = stack.controller();
        tasks.push(tokio::spawn(async move {
            let request = ctl::FollowRequest {
                robot_id: format!("f{i}"),
                trajectory: Some(line(0.2, seconds)),
                rate_hz: 10.0,
                goal_tolerance: 0.1,
                settle_time: 3.0,
                ..Default::default()
            };
            match c.follow(request).await {
                Ok(s) => {
                    let mut s = s.into_inner();
                    let deadline = Duration::from_secs_f64(seconds + 30.0);
                    match tokio::time::timeout(deadline, finish(&mut s)).await {
                        Ok((_, r)) => Ok(r),
                        Err(_) => Err("no result in time".to_owned()),
                    }
                }
                Err(status) => Err(format!("{:?}: {}", status.code(), status.message())),
            }
        }));
    }
    let mut result = SizeResult {
        n,
        arrived: 0,
        other: Vec::new(),
        worst_p99: 0.0,
        mean_p99: 0.0,
        max_error: 0.0,
        max_position_error: 0.0,
        cores: [0.0; 4],
        machine_busy: 0.0,
        steal: 0.0,
        machine_p99: 0.0,
        machine_late_share: 0.0,
        loop_off_share: 0.0,
        beat_p99: 0.0,
        wall: 0.0,
    };
    let mut sum_p99 = 0.0;
    for t in tasks {
        match t.await.unwrap() {
            Ok(r) => {
                let m = r.metrics.unwrap_or_default();
                result.worst_p99 = result.worst_p99.max(m.p99_period_error);
                result.max_error = result.max_error.max(m.max_period_error);
                result.max_position_error = result.max_position_error.max(m.max_position_error);
                sum_p99 += m.p99_period_error;
                if r.status() == ctl::FollowStatus::Arrived {
                    result.arrived += 1;
                } else {
                    result.other.push(r.reason);
                }
            }
            Err(e) => result.other.push(e),
        }
    }
    result.mean_p99 = sum_p99 / n as f64;
    result.wall = started.elapsed().as_secs_f64();
    let cpu_after = cpu();
    let machine_after = machine_cpu_seconds().unwrap_or_default();
    stop_probe.store(true, std::sync::atomic::Ordering::Relaxed);
    let mut late = probe.join().expect("the probe thread");
    late.sort_by(f64::total_cmp);
    result.machine_p99 =
        late[((0.99 * late.len() as f64).ceil() as usize).clamp(1, late.len()) - 1];
    result.machine_late_share =
        late.iter().filter(|&&l| l > 0.005).count() as f64 / late.len() as f64;
    let text = metrics::scrape(
        &metrics::address(stack.controller.name(), || stack.controller.stderr()).await,
    )
    .await;
    let periods = metrics::buckets(&text, "rumbo_control_loop_period_error_seconds");
    result.loop_off_share = metrics::share_above(&periods, 0.005).unwrap_or(f64::NAN);
    let beats = metrics::buckets(&text, "rumbo_control_beat_duration_seconds");
    result.beat_p99 = metrics::quantile_bound(&beats, 0.99).unwrap_or(f64::NAN);
    // FLEET_LOG_LINES=N: the last N lines each server logged (at RUST_LOG's level).
    let lines: usize = env_or("FLEET_LOG_LINES", 0);
    if lines > 0 {
        for server in servers() {
            let log = server.stderr();
            let all: Vec<&str> = log.lines().collect();
            println!(
                "--- {} logged {} lines; the last {lines}:",
                server.name(),
                all.len()
            );
            for l in &all[all.len().saturating_sub(lines)..] {
                println!("    {l}");
            }
        }
    }
    for k in 0..4 {
        result.cores[k] = (cpu_after[k] - cpu_before[k]) / result.wall;
    }
    result.machine_busy = (machine_after.0 - machine_before.0) / result.wall;
    result.steal = (machine_after.1 - machine_before.1) / result.wall;
    drop(stack);
    result
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "benchmark: run with --ignored --nocapture (scripts/bench-follow.sh)"]
async fn fleet_realtime() {
    let list = |name: &str, default: &str| -> Vec<u64> {
        std::env::var(name)
            .unwrap_or_else(|_| default.into())
            .split(',')
            .filter_map(|s| s.trim().parse().ok())
            .collect()
    };
    let sizes = list("FLEET_SIZES", "100,250,500,750");
    // 0: the controller under the normal time-sharing policy; N: SCHED_FIFO priority N
    // (server.realtime_priority, needs root or CAP_SYS_NICE).
    let priorities = list("FLEET_PRIORITIES", "0,50");
    let seconds: f64 = env_or("FLEET_SECONDS", 20.0);
    println!(
        "\nFleet in real time: N robots, one Follow each at 10 Hz, {seconds} s line each; simulator + gateway + controller on this machine"
    );
    println!(
        "| controller scheduling | robots | arrived | other endings | worst per-robot p99 period error (ms) | mean p99 (ms) | max (ms) | max position error (m) | CPU cores sim / gw / ctl / clients | machine: busy cores, stolen cores | machine: p99 lateness of a bare 100 ms sleep (ms) | loop periods off by > 5 ms: controller / bare sleeps late by > 5 ms | one beat's work, p99 bound (ms) | sustained (p99 < 5 ms, all arrived) | wall (s) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for &priority in &priorities {
        let scheduling = match priority {
            0 => "time-sharing".to_owned(),
            p => format!("SCHED_FIFO {p}"),
        };
        for &n in &sizes {
            let r = run_fleet(n as usize, seconds, priority as u8).await;
            let sustained = r.arrived == r.n && r.worst_p99 < 0.005;
            let mut reasons = r.other.clone();
            reasons.sort();
            reasons.dedup();
            println!(
                "| {scheduling} | {} | {} | {} {} | {:.2} | {:.2} | {:.2} | {:.3} | {:.2} / {:.2} / {:.2} / {:.2} | {:.2}, {:.3} | {:.2} | {:.2} % / {:.2} % | {:.2} | {} | {:.1} |",
                r.n,
                r.arrived,
                r.other.len(),
                reasons
                    .iter()
                    .take(2)
                    .map(|s| format!("({})", s.chars().take(80).collect::<String>()))
                    .collect::<Vec<_>>()
                    .join(" "),
                r.worst_p99 * 1e3,
                r.mean_p99 * 1e3,
                r.max_error * 1e3,
                r.max_position_error,
                r.cores[0],
                r.cores[1],
                r.cores[2],
                r.cores[3],
                r.machine_busy,
                r.steal,
                r.machine_p99 * 1e3,
                r.loop_off_share * 100.0,
                r.machine_late_share * 100.0,
                r.beat_p99 * 1e3,
                if sustained { "yes" } else { "no" },
                r.wall
            );
            println!("load average: {}", load_average().trim());
            if !sustained {
                break;
            }
        }
    }
}
