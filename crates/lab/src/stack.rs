//! The five services as child processes, wired to each other.

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use rumbo_kit::client::{ConnectOptions, wait_serving};
use rumbo_proto::gateway::v1 as gw;
use rumbo_proto::simulator::v1 as sim;
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::process::{Child, Command};
use tonic::transport::Channel;

/// The pilots' bearer token of a lab with auth on (`tests/multihost.rs`). A lab started
/// by [`Lab::start`] (`rumbo up`, the experiments) is one person's, on loopback, with auth
/// off: its services warn so at start (docs/security.md).
pub const PILOT_TOKEN: &str = "rumbo-lab-pilot";

/// Errors of starting a lab.
#[derive(Debug, thiserror::Error)]
pub enum LabError {
    #[error("{binary} not found in {dir} (build with `cargo build --workspace --bins`)")]
    /// A service binary is not where the lab looks for it.
    MissingBinary {
        /// The binary's name.
        binary: String,
        /// The folder searched.
        dir: String,
    },
    #[error("cannot start {binary}: {reason}")]
    /// A service process could not be spawned.
    Start {
        /// The binary's name.
        binary: String,
        /// Why.
        reason: String,
    },
    /// A service process started but did not serve in time.
    #[error("{binary} did not come up: {reason}\n{stderr}")]
    NotUp {
        /// The binary's name.
        binary: String,
        /// Why it is not considered up.
        reason: String,
        /// What it wrote on stderr.
        stderr: String,
    },
    #[error("{what}: {status}")]
    /// An RPC to a service failed.
    Rpc {
        /// Which call.
        what: String,
        /// The status it returned.
        status: tonic::Status,
    },
    /// The robots' links did not come up; which robots, and their state.
    #[error("robots not connected to the gateway within 20 s: {0}")]
    Links(String),
    /// Reading or writing the lab's files failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

/// One running service process.
pub struct Process {
    /// The service's name, e.g. `planner`.
    pub name: &'static str,
    /// The address it listens on, `host:port`.
    pub address: String,
    /// A channel to it.
    pub channel: Channel,
    child: Child,
    stderr: Arc<Mutex<String>>,
}

impl Process {
    /// What the process has written to stderr.
    pub fn stderr(&self) -> String {
        self.stderr.lock().expect("stderr lock").clone()
    }

    /// The process id, while it runs.
    pub fn id(&self) -> Option<u32> {
        self.child.id()
    }

    /// Kills the process with SIGKILL (no shutdown, connections reset) and reaps it, at
    /// most `timeout`; false if it had not exited by then.
    pub async fn kill(&mut self, timeout: Duration) -> bool {
        let _ = self.child.start_kill();
        tokio::time::timeout(timeout, self.child.wait())
            .await
            .is_ok()
    }
}

/// The directory holding the service binaries: `$RUMBO_BIN_DIR`, else the directory of
/// the running executable, or its parent (a test binary in `target/debug/deps`).
pub fn bin_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("RUMBO_BIN_DIR") {
        return PathBuf::from(dir);
    }
    let exe = std::env::current_exe().unwrap_or_default();
    let dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    if dir.join("rumbo-planner").is_file() {
        dir
    } else {
        dir.parent().map(Path::to_path_buf).unwrap_or(dir)
    }
}

async fn start(
    bin: &Path,
    name: &'static str,
    config: &Path,
    log_level: &str,
    env: &[(String, String)],
) -> Result<Process, LabError> {
    let binary = format!("rumbo-{name}");
    let path = bin.join(&binary);
    if !path.is_file() {
        return Err(LabError::MissingBinary {
            binary,
            dir: bin.display().to_string(),
        });
    }
    let mut command = Command::new(&path);
    command
        .args(["--listen", "127.0.0.1:0", "--config"])
        .arg(config)
        .env("RUST_LOG", log_level)
        .envs(env.iter().map(|(k, v)| (k, v)));
    let options = ConnectOptions {
        deadline: Duration::from_secs(20),
        ..Default::default()
    };
    start_command(command, name, &options).await
}

/// Spawns a prepared service `command` (program, arguments and environment set by the
/// caller, e.g. run in another network namespace), reads the `listening on ADDR` line it
/// prints (within 20 s) and waits, with `connect` (deadline, TLS), until it reports
/// SERVING. Its stdin is null, stdout and stderr are read here, and it is killed on drop.
pub async fn start_command(
    mut command: Command,
    name: &'static str,
    connect: &ConnectOptions,
) -> Result<Process, LabError> {
    let binary = format!("rumbo-{name}");
    let mut child = command
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .map_err(|e| LabError::Start {
            binary: binary.clone(),
            reason: e.to_string(),
        })?;
    let stderr = Arc::new(Mutex::new(String::new()));
    {
        let sink = stderr.clone();
        let mut lines = BufReader::new(child.stderr.take().expect("piped")).lines();
        tokio::spawn(async move {
            while let Ok(Some(line)) = lines.next_line().await {
                let mut s = sink.lock().expect("stderr lock");
                if s.len() < 1 << 20 {
                    s.push_str(&line);
                    s.push('\n');
                }
            }
        });
    }
    let mut stdout = BufReader::new(child.stdout.take().expect("piped")).lines();
    let address = tokio::time::timeout(Duration::from_secs(20), async {
        while let Ok(Some(line)) = stdout.next_line().await {
            if let Some(a) = line.strip_prefix("listening on ") {
                return Some(a.trim().to_owned());
            }
        }
        None
    })
    .await
    .ok()
    .flatten();
    let Some(address) = address else {
        return Err(LabError::NotUp {
            binary,
            reason: "no `listening on` line".into(),
            stderr: stderr.lock().expect("lock").clone(),
        });
    };
    tokio::spawn(async move { while let Ok(Some(_)) = stdout.next_line().await {} });
    let channel = wait_serving(&address, "", connect)
        .await
        .map_err(|e| LabError::NotUp {
            binary: binary.clone(),
            reason: e.to_string(),
            stderr: stderr.lock().expect("lock").clone(),
        })?;
    Ok(Process {
        name,
        address,
        channel,
        child,
        stderr,
    })
}

/// A robot of the lab: spawned in its simulator and served by its gateway under the same id.
#[derive(Debug, Clone)]
pub struct LabRobot {
    /// The robot to spawn in the simulator (its id, parameters and start pose).
    pub spawn: sim::SpawnRobotRequest,
    /// Where the gateway takes the pose from (`mocap`, `odometry` or `truth`).
    pub pose_source: &'static str,
}

/// A running lab: simulator, gateway, controller, trajectory and planner, in that order
/// of start (each is configured with the addresses of those before it).
pub struct Lab {
    /// The simulator.
    pub simulator: Process,
    /// The robot gateway.
    pub gateway: Process,
    /// The controller (the pilot).
    pub controller: Process,
    /// The trajectory service (the navigator).
    pub trajectory: Process,
    /// The planner (the mission planner).
    pub planner: Process,
    /// The controller's and the planner's recording directory (their `recording_dir`),
    /// where a request's `recording_path` names a file; `None` for a lab of processes
    /// started elsewhere.
    recordings: Option<PathBuf>,
    _dir: Option<tempfile::TempDir>,
}

/// The robot's parameters as the gateway lists them (those the spawn sets; unset ones are
/// the AmigoBot's on both sides), so that the pilot's model and limits are the simulated
/// robot's.
fn gateway_params(p: Option<&rumbo_proto::common::v1::RobotParams>) -> String {
    let Some(p) = p else {
        return String::new();
    };
    let fields = [
        ("mass", p.mass),
        ("inertia", p.inertia),
        ("com_offset", p.com_offset),
        ("wheel_radius", p.wheel_radius),
        ("half_track", p.half_track),
        ("max_wheel_speed", p.max_wheel_speed),
        ("max_wheel_torque", p.max_wheel_torque),
        ("max_speed", p.max_speed),
        ("max_turn_rate", p.max_turn_rate),
        ("max_acceleration", p.max_acceleration),
    ];
    let mut out = String::from("[gateway.robots.params]\n");
    for (name, value) in fields {
        // 0 is the contract's "default" for every field but com_offset (whose 0 is exact).
        if value != 0.0 || name == "com_offset" {
            out.push_str(&format!("{name} = {value:?}\n"));
        }
    }
    out
}

impl Lab {
    /// A lab of processes started elsewhere (e.g. by [`start_command`] on other hosts or
    /// network namespaces), so that the experiments run through them. Stopped and killed
    /// like a started lab.
    pub fn from_processes(
        simulator: Process,
        gateway: Process,
        controller: Process,
        trajectory: Process,
        planner: Process,
    ) -> Lab {
        Lab {
            simulator,
            gateway,
            controller,
            trajectory,
            planner,
            recordings: None,
            _dir: None,
        }
    }

    /// The directory both the controller and the planner write requests' recordings into
    /// (a `recording_path` is a plain name inside it); `None` for a lab of processes
    /// started elsewhere ([`Lab::from_processes`]).
    pub fn recording_dir(&self) -> Option<&Path> {
        self.recordings.as_deref()
    }

    /// Starts the five services from `bin` with `robots`, and waits until the gateway
    /// reports every robot's link CONNECTED.
    pub async fn start(bin: &Path, robots: &[LabRobot], log_level: &str) -> Result<Lab, LabError> {
        Self::start_with_env(bin, robots, log_level, &[]).await
    }

    /// [`Lab::start`], with `env` added to every service's environment (e.g.
    /// `RUMBO_PLANNER_SERVER__METRICS_ADDRESS`: each service reads only its own prefix).
    pub async fn start_with_env(
        bin: &Path,
        robots: &[LabRobot],
        log_level: &str,
        env: &[(String, String)],
    ) -> Result<Lab, LabError> {
        let dir = tempfile::tempdir()?;
        let write = |name: &str, text: String| -> Result<PathBuf, LabError> {
            let path = dir.path().join(format!("{name}.toml"));
            std::fs::write(&path, text)?;
            Ok(path)
        };

        let simulator = start(
            bin,
            "simulator",
            &write("simulator", String::new())?,
            log_level,
            env,
        )
        .await?;
        let mut s =
            sim::simulator_service_client::SimulatorServiceClient::new(simulator.channel.clone());
        for r in robots {
            s.spawn_robot(r.spawn.clone())
                .await
                .map_err(|status| LabError::Rpc {
                    what: format!("spawn robot {:?}", r.spawn.robot_id),
                    status,
                })?;
        }

        let mut gateway = "[auth]\nmode = \"off\"\n[gateway]\n".to_string();
        for r in robots {
            gateway.push_str(&format!(
                "[[gateway.robots]]\nid = \"{id}\"\nbackend = \"simulator\"\nwatchdog = 0.3\n\
                 [gateway.robots.simulator]\naddress = \"{addr}\"\npose_source = \"{src}\"\n",
                id = r.spawn.robot_id,
                addr = simulator.address,
                src = r.pose_source,
            ));
            gateway.push_str(&gateway_params(r.spawn.params.as_ref()));
        }
        let gateway = start(bin, "gateway", &write("gateway", gateway)?, log_level, env).await?;
        // One recording directory for the controller's Follows and the planner's missions.
        let recordings = dir.path().join("recordings");
        std::fs::create_dir(&recordings)?;
        let recording_dir = recordings.display().to_string();
        let controller = start(
            bin,
            "controller",
            &write(
                "controller",
                format!(
                    "[auth]\nmode = \"off\"\n[controller]\ngateway_address = \"{}\"\nrecording_dir = {recording_dir:?}\n",
                    gateway.address
                ),
            )?,
            log_level,
            env,
        )
        .await?;
        let trajectory = start(
            bin,
            "trajectory",
            &write("trajectory", "[auth]\nmode = \"off\"\n".to_string())?,
            log_level,
            env,
        )
        .await?;
        let maps = dir.path().join("maps");
        let planner = start(
            bin,
            "planner",
            &write(
                "planner",
                format!(
                    "[auth]\nmode = \"off\"\n[planner]\ndata_dir = {:?}\ntrajectory_address = \"{}\"\ncontroller_address = \"{}\"\ngateway_address = \"{}\"\nrecording_dir = {recording_dir:?}\n",
                    maps.display().to_string(),
                    trajectory.address,
                    controller.address,
                    gateway.address
                ),
            )?,
            log_level,
            env,
        )
        .await?;
        let lab = Lab {
            simulator,
            gateway,
            controller,
            trajectory,
            planner,
            recordings: Some(recordings),
            _dir: Some(dir),
        };
        lab.wait_connected(robots.len()).await?;
        Ok(lab)
    }

    /// A request with the lab's pilot token.
    pub fn authed<T>(message: T) -> tonic::Request<T> {
        let mut request = tonic::Request::new(message);
        request.metadata_mut().insert(
            "authorization",
            format!("Bearer {PILOT_TOKEN}").parse().expect("ascii"),
        );
        request
    }

    /// Waits (at most 20 s) until the gateway reports at least `n` robots' links
    /// CONNECTED (asking with the lab's pilot token).
    pub async fn wait_connected(&self, n: usize) -> Result<(), LabError> {
        let mut g = gw::robot_gateway_service_client::RobotGatewayServiceClient::new(
            self.gateway.channel.clone(),
        );
        let deadline = tokio::time::Instant::now() + Duration::from_secs(20);
        loop {
            let robots = g
                .list_robots(Self::authed(gw::ListRobotsRequest::default()))
                .await
                .map_err(|status| LabError::Rpc {
                    what: "gateway ListRobots".into(),
                    status,
                })?
                .into_inner()
                .robots;
            let up = robots
                .iter()
                .filter(|r| r.link() == gw::LinkStatus::Connected)
                .count();
            if up >= n {
                return Ok(());
            }
            if tokio::time::Instant::now() > deadline {
                return Err(LabError::Links(format!(
                    "{up} of {n} connected; gateway log:\n{}",
                    self.gateway.stderr()
                )));
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Stops every process with SIGTERM (then SIGKILL after 3 s).
    #[allow(unsafe_code)]
    pub async fn stop(mut self) {
        let all = [
            &mut self.planner,
            &mut self.trajectory,
            &mut self.controller,
            &mut self.gateway,
            &mut self.simulator,
        ];
        for p in &all {
            if let Some(pid) = p.child.id() {
                // SAFETY: kill(2) on our own child with a valid signal number.
                unsafe { libc::kill(pid as i32, libc::SIGTERM) };
            }
        }
        for p in all {
            if tokio::time::timeout(Duration::from_secs(3), p.child.wait())
                .await
                .is_err()
            {
                let _ = p.child.kill().await;
            }
        }
    }
}
