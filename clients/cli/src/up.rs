//! `rumbo up`: the whole stack on this machine, one child process per service.

use std::path::PathBuf;
use std::process::{ExitCode, Stdio};
use std::time::Duration;

use anyhow::Context;
use clap::Args;
use rumbo_kit::client::{ConnectOptions, wait_serving};
use tokio::io::{AsyncBufReadExt, AsyncRead, BufReader};
use tokio::process::{Child, Command};
use tokio::sync::mpsc;

use crate::lab::{DEFAULT_BASE_PORT, SERVICES, ServiceInfo, address};
use crate::map_file::{GridArgs, MapFile, Xy, parse_point};
use crate::output::outln;

/// The simulated robot every `rumbo up` lab has.
pub(crate) const ROBOT: &str = "amigo-1";

#[derive(Debug, Args)]
pub(crate) struct UpArgs {
    /// Port of the planner; trajectory, controller, gateway and simulator take the next
    /// four (defaults 50051-50055).
    #[arg(long, default_value_t = DEFAULT_BASE_PORT)]
    base_port: u16,
    /// Interface to listen on (127.0.0.1 keeps the lab private to this machine; 0.0.0.0
    /// opens it to the network).
    #[arg(long, default_value = "127.0.0.1")]
    host: String,
    /// Directory of the service binaries (default: the directory of this `rumbo`).
    #[arg(long, value_name = "DIR")]
    bin_dir: Option<PathBuf>,
    /// How long each service gets to report SERVING (s).
    #[arg(long, default_value_t = 20.0)]
    start_timeout: f64,
    /// Log format of the services.
    #[arg(long, default_value = "human", value_parser = ["human", "json"])]
    log_format: String,
    /// The lab's map (benchmark or rumbo JSON, or a ROS map_server .yaml): amigo-1 is
    /// spawned with it, so touching an obstacle stops it, and the planner stores it as map
    /// `lab`. Default: the thesis's E3 map. The robot starts at `--start`, else the file's
    /// "start", else (1.2, 0), facing −x.
    #[arg(long, value_name = "FILE")]
    map: Option<PathBuf>,
    /// Where amigo-1 starts, X,Y (m, map frame); a map_server map has no start of its own.
    #[arg(long, value_name = "X,Y", value_parser = parse_point, allow_hyphen_values = true)]
    start: Option<Xy>,
    /// Let the controller and the planner record on request: a Follow's or a Navigate's
    /// `recording_path` is then a plain file name inside DIR (created if missing). Without
    /// it the services record nothing; `rumbo navigate --record FILE` records on this side
    /// either way.
    #[arg(long, value_name = "DIR")]
    recording_dir: Option<PathBuf>,
    #[command(flatten)]
    grid: GridArgs,
}

/// `--recording-dir`, absolute (against the working directory), as a TOML line of the
/// controller's and the planner's tables; empty without it.
fn recording_line(args: &UpArgs) -> anyhow::Result<String> {
    let Some(dir) = &args.recording_dir else {
        return Ok(String::new());
    };
    let dir =
        std::path::absolute(dir).with_context(|| format!("--recording-dir {}", dir.display()))?;
    let text = dir
        .to_str()
        .ok_or_else(|| anyhow::anyhow!("--recording-dir {}: not UTF-8", dir.display()))?;
    // A JSON string is a TOML basic string (the same escapes).
    Ok(format!(
        "recording_dir = {}\n",
        serde_json::Value::from(text)
    ))
}

/// The thesis's E3 map (scenarios/maps/thesis.json), the lab's default.
const THESIS_MAP: &str = include_str!("../../../scenarios/maps/thesis.json");

/// The lab's map: `--map`, else the thesis's.
fn lab_map(args: &UpArgs) -> anyhow::Result<MapFile> {
    match &args.map {
        Some(path) => MapFile::load(path, &args.grid),
        None => MapFile::parse(THESIS_MAP).context("the built-in thesis map"),
    }
    .map(|mut map| {
        if args.start.is_some() {
            map.start = args.start;
        }
        map
    })
}

/// Spawns amigo-1 in the simulator with the lab's map (the AmigoBot's default collision
/// footprint, a disc of 0.18 m) and stores the map in the planner as `lab`.
async fn spawn_robot(
    map: &MapFile,
    simulator: &str,
    planner: &str,
    options: &ConnectOptions,
) -> anyhow::Result<()> {
    use rumbo_proto::common::v1 as common;
    use rumbo_proto::simulator::v1 as sim;
    let map_pb = map.to_proto("lab");
    let (x, y) = map.start.unwrap_or((1.2, 0.0));
    let channel = rumbo_kit::client::connect(simulator, options).await?;
    sim::simulator_service_client::SimulatorServiceClient::new(channel)
        .spawn_robot(sim::SpawnRobotRequest {
            robot_id: ROBOT.into(),
            initial_pose: Some(common::Pose2 {
                x,
                y,
                theta: std::f64::consts::PI,
            }),
            model: sim::Model::Dynamic as i32,
            input_mode: sim::InputMode::WheelSpeed as i32,
            clock: sim::Clock::Realtime as i32,
            map: Some(map_pb.clone()),
            ..Default::default()
        })
        .await
        .map_err(|s| {
            anyhow::anyhow!(
                "cannot spawn {ROBOT} at ({x}, {y}) on the lab's map: {}",
                s.message()
            )
        })?;
    let channel = rumbo_kit::client::connect(planner, options).await?;
    rumbo_proto::planner::v1::planner_service_client::PlannerServiceClient::new(channel)
        .put_map(rumbo_proto::planner::v1::PutMapRequest { map: Some(map_pb) })
        .await
        .map_err(|s| {
            anyhow::anyhow!("cannot store the lab's map in the planner: {}", s.message())
        })?;
    Ok(())
}

struct Running {
    info: ServiceInfo,
    child: Child,
    address: String,
}

/// The service binaries: `--bin-dir`, else where every rumbo tool looks
/// ([`rumbo_lab::stack::bin_dir`]: `$RUMBO_BIN_DIR` or next to this `rumbo`).
fn bin_dir(args: &UpArgs) -> PathBuf {
    args.bin_dir
        .clone()
        .unwrap_or_else(rumbo_lab::stack::bin_dir)
}

/// Forwards a child's output lines to `lines`, prefixed with the service's name.
fn forward(
    name: &'static str,
    stream: impl AsyncRead + Unpin + Send + 'static,
    lines: mpsc::UnboundedSender<String>,
) {
    tokio::spawn(async move {
        let mut reader = BufReader::new(stream).lines();
        while let Ok(Some(line)) = reader.next_line().await {
            if lines.send(format!("[{name:<10}] {line}")).is_err() {
                break;
            }
        }
    });
}

#[allow(unsafe_code)]
fn terminate(child: &Child) {
    if let Some(pid) = child.id() {
        // SAFETY: kill(2) on our own child with a valid signal number.
        unsafe { libc::kill(pid as i32, libc::SIGTERM) };
    }
}

/// Stops every child: SIGTERM, then SIGKILL after 3 s.
async fn stop_all(running: &mut [Running]) {
    for r in running.iter() {
        terminate(&r.child);
    }
    for r in running.iter_mut() {
        match tokio::time::timeout(Duration::from_secs(3), r.child.wait()).await {
            Ok(Ok(status)) if status.success() => {}
            Ok(Ok(status)) => eprintln!("rumbo: {} exited with {status}", r.info.name),
            _ => {
                eprintln!("rumbo: {} did not stop within 3 s; killing it", r.info.name);
                let _ = r.child.kill().await;
            }
        }
    }
}

pub(crate) async fn run(args: UpArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.start_timeout.is_finite() && args.start_timeout > 0.0,
        "--start-timeout {}: must be > 0",
        args.start_timeout
    );
    let dir = bin_dir(&args);
    // Watch for Ctrl-C/SIGTERM from the start, so that none is lost during start-up.
    let mut signal =
        rumbo_kit::shutdown::TerminationSignal::install().context("cannot watch SIGTERM/SIGINT")?;
    let (log_tx, mut log_rx) = mpsc::unbounded_channel::<String>();
    // The printer ends early if our output fails or is closed (`rumbo up | head`): the lab
    // then stops as on Ctrl-C.
    let (closed_tx, mut output_closed) = tokio::sync::oneshot::channel::<()>();
    let printer = tokio::spawn(async move {
        while let Some(line) = log_rx.recv().await {
            if let Err(err) = outln!("{line}") {
                if !crate::output::is_closed(&err) {
                    eprintln!("rumbo: {err:#}");
                }
                let _ = closed_tx.send(());
                return;
            }
        }
    });

    // Each service's configuration, wired to the others' addresses: the gateway serves a
    // simulated AmigoBot `amigo-1` (spawned in the simulator, in real time), so that
    // `rumbo up` alone is a working lab.
    // Read before anything starts, so a bad --map fails at once.
    let map = lab_map(&args)?;
    let recording = recording_line(&args)?;
    let configs = tempfile::tempdir().context("cannot create a temporary directory")?;
    let at = |name: &str| -> anyhow::Result<String> {
        let info = SERVICES
            .iter()
            .find(|s| s.name == name)
            .expect("a known service");
        address(&args.host, args.base_port, info)
    };
    let config_text = |name: &str| -> anyhow::Result<String> {
        Ok(match name {
            "gateway" => format!(
                "[gateway]\n# A lab on this machine: no tokens (set [[gateway.tokens]] to require them).\nauth = \"off\"\n\n\
                 [[gateway.robots]]\nid = \"{ROBOT}\"\nbackend = \"simulator\"\nwatchdog = 0.3\n\
                 # Spawned by `rumbo up` with the lab's map (so that it collides); the gateway connects to it.\n\
                 [gateway.robots.simulator]\naddress = \"{}\"\nrobot_id = \"{ROBOT}\"\npose_source = \"mocap\"\n",
                at("simulator")?
            ),
            "controller" => format!(
                "[controller]\ngateway_address = \"{}\"\n{recording}",
                at("gateway")?
            ),
            "planner" => format!(
                "[planner]\ntrajectory_address = \"{}\"\ncontroller_address = \"{}\"\ngateway_address = \"{}\"\n{recording}",
                at("trajectory")?,
                at("controller")?,
                at("gateway")?
            ),
            _ => String::new(),
        })
    };
    let mut running: Vec<Running> = Vec::new();
    let options = ConnectOptions {
        deadline: Duration::from_secs_f64(args.start_timeout),
        ..Default::default()
    };
    let started = async {
        for info in SERVICES {
            let addr = address(&args.host, args.base_port, &info)?;
            let path = dir.join(info.binary);
            anyhow::ensure!(
                path.is_file(),
                "{} not found in {} (build with `cargo build --workspace --bins`, or pass --bin-dir)",
                info.binary,
                dir.display()
            );
            let config = configs.path().join(format!("{}.toml", info.name));
            std::fs::write(&config, config_text(info.name)?)
                .with_context(|| format!("cannot write {}", config.display()))?;
            let mut child = Command::new(&path)
                .arg("--listen")
                .arg(&addr)
                .arg("--config")
                .arg(&config)
                .arg("--log-format")
                .arg(&args.log_format)
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .kill_on_drop(true)
                .spawn()
                .with_context(|| format!("cannot start {}", path.display()))?;
            forward(
                info.name,
                child.stdout.take().expect("piped"),
                log_tx.clone(),
            );
            forward(
                info.name,
                child.stderr.take().expect("piped"),
                log_tx.clone(),
            );
            running.push(Running {
                info,
                child,
                address: addr,
            });
        }
        for r in running.iter_mut() {
            tokio::select! {
                ready = wait_serving(&r.address, r.info.grpc, &options) => {
                    ready.with_context(|| format!("{} did not come up", r.info.name))?;
                }
                exited = r.child.wait() => {
                    anyhow::bail!("{} exited during start-up ({}); is {} already in use? (see its log above, or try --base-port)",
                        r.info.name, exited.map(|s| s.to_string()).unwrap_or_default(), r.address);
                }
            }
        }
        anyhow::Ok(())
    };
    let started = tokio::select! {
        result = started => result,
        _ = signal.wait() => Err(anyhow::anyhow!("interrupted during start-up")),
    };
    if let Err(err) = started {
        stop_all(&mut running).await;
        return Err(err);
    }

    // amigo-1 is spawned with the lab's map; the gateway connects to it: wait until its
    // link is up.
    let robot_ready = async {
        spawn_robot(&map, &at("simulator")?, &at("planner")?, &options).await?;
        let gateway = rumbo_kit::client::connect(&at("gateway")?, &options).await?;
        let mut client =
            rumbo_proto::gateway::v1::robot_gateway_service_client::RobotGatewayServiceClient::new(
                gateway,
            );
        let give_up = tokio::time::Instant::now() + Duration::from_secs_f64(args.start_timeout);
        loop {
            let robots = client
                .list_robots(rumbo_proto::gateway::v1::ListRobotsRequest::default())
                .await?
                .into_inner()
                .robots;
            if robots.iter().any(|r| {
                r.robot_id == ROBOT && r.link() == rumbo_proto::gateway::v1::LinkStatus::Connected
            }) {
                return anyhow::Ok(());
            }
            anyhow::ensure!(
                tokio::time::Instant::now() < give_up,
                "robot {ROBOT} did not connect to the gateway"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    };
    if let Err(err) = robot_ready.await {
        stop_all(&mut running).await;
        return Err(err);
    }

    let _ = log_tx.send(String::new());
    let _ = log_tx.send("rumbo is up:".into());
    for r in &running {
        let _ = log_tx.send(format!(
            "  {:<11} {:<22} {}",
            r.info.name, r.address, r.info.grpc
        ));
    }
    let _ = log_tx.send(format!(
        "  robot {ROBOT}: a simulated AmigoBot (dynamic model, real time) at ({}, {}) facing -x on the lab's map (map `lab` in the planner; touching an obstacle stops it), served by the gateway",
        map.start.unwrap_or((1.2, 0.0)).0,
        map.start.unwrap_or((1.2, 0.0)).1
    ));
    if let Some(dir) = &args.recording_dir {
        let _ = log_tx.send(format!(
            "  recordings: a Follow's or Navigate's recording_path is a file name in {}",
            std::path::absolute(dir)
                .unwrap_or_else(|_| dir.clone())
                .display()
        ));
    }
    let _ = log_tx.send(format!("Try: rumbo robots --gateway {}   or   rumbo navigate --robot {ROBOT} --map-id lab --to -1,0", at("gateway")?));
    let _ = log_tx.send("Ctrl-C stops all of them.".into());
    let _ = log_tx.send(String::new());

    // Run until a signal, or until a service dies on its own.
    let failed = {
        let waits = running.iter_mut().map(|r| {
            let name = r.info.name;
            Box::pin(async move { (name, r.child.wait().await) })
        });
        tokio::select! {
            _ = signal.wait() => None,
            Ok(()) = &mut output_closed => None,
            ((name, status), _, _) = futures::future::select_all(waits) => Some((name, status)),
        }
    };
    if let Some((name, status)) = &failed {
        let _ = log_tx.send(format!(
            "rumbo: {name} stopped unexpectedly ({status:?}); stopping the others"
        ));
    } else {
        let _ = log_tx.send("rumbo: stopping".into());
    }
    stop_all(&mut running).await;
    drop(log_tx);
    let _ = tokio::time::timeout(Duration::from_secs(1), printer).await;
    Ok(if failed.is_some() {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}
