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
                 [gateway.robots.simulator]\naddress = \"{}\"\nrobot_id = \"{ROBOT}\"\npose_source = \"mocap\"\n\
                 [gateway.robots.simulator.spawn]\nclock = \"realtime\"\nmodel = \"dynamic\"\ninput_mode = \"wheel_speed\"\n\
                 # The thesis's start (section 4.4), facing its goal.\nx = 1.2\ny = 0.0\ntheta = 3.141592653589793\n",
                at("simulator")?
            ),
            "controller" => format!("[controller]\ngateway_address = \"{}\"\n", at("gateway")?),
            "planner" => format!(
                "[planner]\ntrajectory_address = \"{}\"\ncontroller_address = \"{}\"\ngateway_address = \"{}\"\n",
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

    // The gateway spawns and connects amigo-1; wait until its link is up.
    let robot_ready = async {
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
        "  robot {ROBOT}: a simulated AmigoBot (dynamic model, real time) at (1.2, 0) facing -x, served by the gateway"
    ));
    let _ = log_tx.send(format!("Try: rumbo robots --gateway {}   or   rumbo navigate --robot {ROBOT} --map scenarios/maps/thesis.json --to -1,0", at("gateway")?));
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
