//! Simulator benchmarks, printed as a table (a documented command, not timed assertions):
//! the real-time factor of a lock-step robot in process and over gRPC `Connect` (ping-pong and
//! pipelined), and the real-time ticker's cost per robot. See docs/simulator.md, "simbench".
//!
//! ```text
//! cargo build --release -p rumbo-simulator --bins --examples
//! target/release/examples/simbench            # all sections
//! target/release/examples/simbench --quick    # fewer repetitions
//! ```

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant as StdInstant};

use rumbo_proto::common::v1 as common;
use rumbo_proto::simulator::v1 as pb;
use rumbo_robot::{Actuation, MocapConfig, OdometryConfig, SimConfig};
use rumbo_simulator::world::{ClockMode, RobotSpec, World, WorldConfig};
use tokio::sync::mpsc;
use tokio_stream::StreamExt;
use tokio_stream::wrappers::ReceiverStream;

const HOLD: f64 = 0.1;

fn spec(clock: ClockMode, rate_hz: f64, noisy: bool) -> RobotSpec {
    RobotSpec {
        sim: SimConfig::default(),
        mocap: if noisy {
            MocapConfig {
                rate_hz,
                seed: 1,
                ..MocapConfig::default()
            }
        } else {
            MocapConfig::exact(rate_hz)
        },
        odometry: if noisy {
            OdometryConfig::default()
        } else {
            OdometryConfig::exact()
        },
        clock,
        space: None,
        ranging: None,
        footprint: rumbo_geometry::Footprint::disc(0.18),
    }
}

fn command(k: usize) -> Actuation {
    Actuation::Twist {
        v: 0.3,
        omega: 0.8 * (k as f64 * 0.05).sin(),
    }
}

/// Real-time factor of `holds` lock-step actuations in process.
fn domain_rtf(rate_hz: f64, noisy: bool, holds: usize) -> (f64, f64) {
    let world = World::new(WorldConfig::default());
    let id = world
        .spawn("", spec(ClockMode::Lockstep, rate_hz, noisy))
        .unwrap();
    let (sub, _rx) = world.subscribe(&id).unwrap();
    let start = StdInstant::now();
    let mut n = 0;
    for k in 0..holds {
        n += world.actuate(&sub, command(k), HOLD).unwrap().len();
    }
    let wall = start.elapsed().as_secs_f64();
    (holds as f64 * HOLD / wall, n as f64 / holds as f64)
}

struct Binary(std::process::Child, String);

impl Drop for Binary {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn start_binary() -> Option<Binary> {
    let exe = std::env::current_exe().ok()?;
    let bin = exe.parent()?.parent()?.join("rumbo-simulator");
    if !bin.exists() {
        eprintln!(
            "{} not found: build it with `cargo build --release -p rumbo-simulator --bins`",
            bin.display()
        );
        return None;
    }
    let mut child = Command::new(&bin)
        .args(["--listen", "127.0.0.1:0", "--log-level", "warn"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .ok()?;
    let mut line = String::new();
    BufReader::new(child.stdout.take()?)
        .read_line(&mut line)
        .ok()?;
    let addr = line.trim().strip_prefix("listening on ")?.to_owned();
    Some(Binary(child, format!("http://{addr}")))
}

fn pb_command(k: usize) -> common::MotionCommand {
    let Actuation::Twist { v, omega } = command(k) else {
        unreachable!()
    };
    common::MotionCommand {
        command: Some(common::motion_command::Command::Twist(common::Twist {
            v,
            omega,
        })),
        hold: HOLD,
    }
}

/// Real-time factor over gRPC: (ping-pong, pipelined).
async fn grpc_rtf(addr: &str, rate_hz: f64, holds: usize) -> (f64, f64) {
    // (The generated `connect` is the RPC; build the channel first.)
    let channel = tonic::transport::Channel::from_shared(addr.to_owned())
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut client = pb::simulator_service_client::SimulatorServiceClient::new(channel);
    let mut run = async |pipelined: bool| {
        let robot_id = client
            .spawn_robot(pb::SpawnRobotRequest {
                noise: Some(pb::PoseNoise {
                    rate_hz,
                    position_stddev: 1e-3,
                    ..Default::default()
                }),
                ..Default::default()
            })
            .await
            .unwrap()
            .into_inner()
            .robot_id;
        let (tx, rx) = mpsc::channel(holds + 1);
        let mut stream = client
            .connect(ReceiverStream::new(rx))
            .await
            .unwrap()
            .into_inner();
        let req = |k| pb::ConnectRequest {
            robot_id: robot_id.clone(),
            command: Some(pb_command(k)),
            include_truth: false,
        };
        let start = StdInstant::now();
        if pipelined {
            for k in 0..holds {
                tx.send(req(k)).await.unwrap();
            }
            drop(tx);
            while let Some(item) = stream.next().await {
                item.unwrap();
            }
        } else {
            for k in 0..holds {
                tx.send(req(k)).await.unwrap();
                // The answer ends with the odometry at the end of the hold.
                loop {
                    let o = stream.next().await.unwrap().unwrap();
                    if o.observation.unwrap().source() == common::PoseSource::Odometry {
                        break;
                    }
                }
            }
        }
        holds as f64 * HOLD / start.elapsed().as_secs_f64()
    };
    let ping = run(false).await;
    let pipe = run(true).await;
    (ping, pipe)
}

/// Time per tick (s) for `n` moving real-time robots, with or without a drained
/// subscriber per robot.
fn ticker(n: usize, ticks: usize, subscribed: bool) -> f64 {
    let world = Arc::new(World::new(WorldConfig {
        subscriber_buffer: 4,
        ..WorldConfig::default()
    }));
    let mut subs = Vec::new();
    let start = tokio::time::Instant::now();
    for k in 0..n {
        let id = world
            .spawn("", spec(ClockMode::Realtime, 120.0, true))
            .unwrap();
        let (sub, rx) = world.subscribe(&id).unwrap();
        world.actuate(&sub, command(k), 10.0).unwrap();
        subs.push((sub, subscribed.then_some(rx)));
    }
    let period = Duration::from_millis(10);
    // Synthetic tick instants: the ticker's work without waiting for the wall clock.
    let wall = StdInstant::now();
    for i in 1..=ticks {
        world.tick(start + period * i as u32);
        for (_, rx) in subs.iter_mut() {
            if let Some(rx) = rx {
                while rx.try_recv().is_ok() {}
            }
        }
    }
    wall.elapsed().as_secs_f64() / ticks as f64
}

#[tokio::main(flavor = "current_thread")]
async fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let holds = if quick { 2_000 } else { 20_000 };

    println!("## Lock-step real-time factor, one robot, {HOLD} s holds ({holds} holds)\n");
    println!("| path | observations | obs/actuation | real-time factor |");
    println!("|---|---|---|---|");
    for (rate, noisy, label) in [
        (120.0, false, "exact, 120 Hz"),
        (120.0, true, "noisy, 120 Hz"),
        (10.0, true, "noisy, 10 Hz"),
    ] {
        let (rtf, per) = domain_rtf(rate, noisy, holds);
        println!("| in process (World) | {label} | {per:.1} | {rtf:.3e} |");
    }
    match start_binary() {
        Some(bin) => {
            let grpc_holds = holds / 4;
            for (rate, label) in [(120.0, "noisy, 120 Hz"), (10.0, "noisy, 10 Hz")] {
                let (ping, pipe) = grpc_rtf(&bin.1, rate, grpc_holds).await;
                println!("| gRPC Connect, ping-pong | {label} | | {ping:.3e} |");
                println!("| gRPC Connect, pipelined | {label} | | {pipe:.3e} |");
            }
        }
        None => println!("| gRPC Connect | (release binary missing) | | |"),
    }

    let ticks = if quick { 50 } else { 300 };
    println!(
        "\n## Real-time ticker, 100 Hz, moving robots, noisy 120 Hz mocap, one thread ({ticks} ticks)\n"
    );
    println!(
        "| robots | subscriber | time per tick | core load at 100 Hz | robots per core at 100 Hz |"
    );
    println!("|---|---|---|---|---|");
    for n in [100usize, 1000, 5000] {
        for subscribed in [false, true] {
            let per_tick = ticker(n, ticks, subscribed);
            let load = per_tick / 0.01;
            println!(
                "| {n} | {} | {:.3} ms | {:.0} % | {:.0} |",
                if subscribed { "1, drained" } else { "none" },
                per_tick * 1e3,
                load * 100.0,
                n as f64 / load
            );
        }
    }
}
