//! The contract-test harness: starts a real service binary on `127.0.0.1:0`, reads the
//! address it prints, waits for SERVING through the health service (no fixed sleeps),
//! hands out a channel for generated clients, and kills the process on drop.
//!
//! Binaries are found in `$RUMBO_BIN_DIR`, or else in the cargo target directory that
//! holds the running test (`target/debug`); build them first
//! (`cargo build --workspace --bins`, which the README's test command does).

pub mod arcos_emulator;
pub mod common;
pub mod maps;
pub mod metrics;
pub mod netns;

use std::path::PathBuf;
use std::process::{ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use rumbo_kit::client::{ConnectOptions, wait_serving};
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::process::{Child, Command};
use tonic::transport::Channel;

pub use common::*;
pub use rumbo_lab::etcd;

/// How long a binary gets to print its address and report SERVING.
pub const START_DEADLINE: Duration = Duration::from_secs(20);

/// The path of a workspace binary.
pub fn binary(name: &str) -> PathBuf {
    let dir = match std::env::var_os("RUMBO_BIN_DIR") {
        Some(dir) => PathBuf::from(dir),
        None => {
            let exe = std::env::current_exe().expect("current_exe");
            // target/debug/deps/<test> → target/debug
            exe.parent()
                .and_then(|p| p.parent())
                .expect("target dir")
                .to_path_buf()
        }
    };
    let path = dir.join(name);
    assert!(
        path.is_file(),
        "{} not found: build the binaries first (cargo build --workspace --bins) or set RUMBO_BIN_DIR",
        path.display()
    );
    path
}

/// Options of a server start.
#[derive(Debug, Default, Clone)]
pub struct StartOptions {
    /// Extra command-line arguments.
    pub args: Vec<String>,
    /// Extra environment variables.
    pub env: Vec<(String, String)>,
    /// A TOML configuration written to a temporary file and passed as `--config`.
    pub config_toml: Option<String>,
    /// TLS settings of the harness's own client (the SERVING check and
    /// [`Server::channel`]); empty (the default) is plaintext.
    pub client_tls: rumbo_kit::client::ClientTls,
}

/// A running service binary.
pub struct Server {
    name: String,
    child: Child,
    address: String,
    channel: Channel,
    stderr: Arc<Mutex<String>>,
    _config: Option<tempfile::NamedTempFile>,
    _state: tempfile::TempDir,
}

impl Server {
    /// Starts `name` (e.g. `rumbo-planner`) on an ephemeral port and waits for SERVING.
    pub async fn start(name: &str) -> Server {
        Self::start_with(name, StartOptions::default()).await
    }

    /// Starts `name` with options and waits for SERVING.
    pub async fn start_with(name: &str, options: StartOptions) -> Server {
        let mut command = Command::new(binary(name));
        command
            .arg("--listen")
            .arg("127.0.0.1:0")
            .args(&options.args);
        let config = options.config_toml.as_ref().map(|text| {
            let file = tempfile::Builder::new()
                .suffix(".toml")
                .tempfile()
                .expect("temp config");
            std::fs::write(file.path(), text).expect("write config");
            command.arg("--config").arg(file.path());
            file
        });
        // Per-server state directory (e.g. the planner's default map store), so that tests
        // never share or touch the user's state.
        let state = tempfile::tempdir().expect("state dir");
        command.env("XDG_STATE_HOME", state.path());
        command.envs(options.env.iter().map(|(k, v)| (k.as_str(), v.as_str())));
        command.env(
            "RUST_LOG",
            std::env::var("RUST_LOG").unwrap_or_else(|_| "info".into()),
        );
        command
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .kill_on_drop(true);
        let mut child = command
            .spawn()
            .unwrap_or_else(|e| panic!("spawn {name}: {e}"));

        let stderr = Arc::new(Mutex::new(String::new()));
        {
            let sink = stderr.clone();
            let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
            tokio::spawn(async move {
                while let Ok(Some(line)) = lines.next_line().await {
                    let mut s = sink.lock().unwrap();
                    s.push_str(&line);
                    s.push('\n');
                }
            });
        }
        let mut stdout = BufReader::new(child.stdout.take().unwrap()).lines();
        let address = tokio::time::timeout(START_DEADLINE, async {
            while let Ok(Some(line)) = stdout.next_line().await {
                if let Some(addr) = line.strip_prefix("listening on ") {
                    return Some(addr.trim().to_owned());
                }
            }
            None
        })
        .await
        .ok()
        .flatten()
        .unwrap_or_else(|| {
            panic!(
                "{name} did not print its address; stderr:\n{}",
                stderr.lock().unwrap()
            )
        });
        // Keep draining stdout so the child never blocks on a full pipe.
        tokio::spawn(async move { while let Ok(Some(_)) = stdout.next_line().await {} });

        let options = ConnectOptions {
            deadline: START_DEADLINE,
            tls: options.client_tls.clone(),
            ..Default::default()
        };
        let channel = wait_serving(&address, "", &options)
            .await
            .unwrap_or_else(|e| {
                panic!(
                    "{name} at {address}: {e}; stderr:\n{}",
                    stderr.lock().unwrap()
                )
            });
        Server {
            name: name.to_owned(),
            child,
            address,
            channel,
            stderr,
            _config: config,
            _state: state,
        }
    }

    /// `host:port` the server listens on.
    pub fn address(&self) -> &str {
        &self.address
    }

    /// A channel to it.
    pub fn channel(&self) -> Channel {
        self.channel.clone()
    }

    /// What the server has written to stderr so far.
    pub fn stderr(&self) -> String {
        self.stderr.lock().unwrap().clone()
    }

    /// Process id (while it runs).
    pub fn pid(&self) -> Option<u32> {
        self.child.id()
    }

    /// CPU time (user + system, s) the process has used so far, from `/proc/PID/stat`.
    pub fn cpu_seconds(&self) -> Option<f64> {
        cpu_seconds_of(self.child.id()?)
    }

    /// Sends SIGTERM.
    #[allow(unsafe_code)]
    pub fn terminate(&self) {
        let pid = self.child.id().expect("running child") as i32;
        // SAFETY: kill(2) on our own child with a valid signal number.
        let rc = unsafe { libc::kill(pid, libc::SIGTERM) };
        assert_eq!(rc, 0, "kill({pid}, SIGTERM) failed");
    }

    /// Waits for the process to exit, at most `timeout`.
    pub async fn wait_exit(&mut self, timeout: Duration) -> Option<ExitStatus> {
        tokio::time::timeout(timeout, self.child.wait())
            .await
            .ok()
            .and_then(Result::ok)
    }

    /// Binary name.
    pub fn name(&self) -> &str {
        &self.name
    }
}

/// Runs a binary with arguments to completion (for start-up failures) and returns its exit
/// status and stderr.
pub async fn run_to_exit(
    name: &str,
    args: &[&str],
    config_toml: Option<&str>,
) -> (ExitStatus, String) {
    let mut command = Command::new(binary(name));
    command.args(args);
    let _file = config_toml.map(|text| {
        let file = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
        std::fs::write(file.path(), text).unwrap();
        command.arg("--config").arg(file.path());
        file
    });
    command
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .kill_on_drop(true);
    let output = tokio::time::timeout(Duration::from_secs(20), command.output())
        .await
        .expect("binary did not exit")
        .expect("run binary");
    (
        output.status,
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

/// A client transport without tonic's own client-side deadline timer, so that a test sees
/// what the *server* answers when a `grpc-timeout` passes.
pub type RawChannel = hyper_util::client::legacy::Client<
    hyper_util::client::legacy::connect::HttpConnector,
    tonic::body::Body,
>;

/// A [`RawChannel`] and the origin to give a generated client's `with_origin`.
pub fn raw_channel(address: &str) -> (RawChannel, http::Uri) {
    let client = hyper_util::client::legacy::Client::builder(hyper_util::rt::TokioExecutor::new())
        .http2_only(true)
        .build_http();
    (
        client,
        format!("http://{address}").parse().expect("address"),
    )
}

/// A request carrying `grpc-timeout` (set by hand: with a [`RawChannel`] only the server
/// enforces it).
pub fn with_grpc_timeout<T>(message: T, timeout: &str) -> tonic::Request<T> {
    let mut request = tonic::Request::new(message);
    request
        .metadata_mut()
        .insert("grpc-timeout", timeout.parse().expect("timeout"));
    request
}

/// The environment variable `name` parsed as `T` (benchmark and soak knobs), else `default`.
pub fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// CPU time (user + system, s) a process has used so far, from /proc.
#[allow(unsafe_code)]
pub fn cpu_seconds_of(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the parenthesised command name; utime and stime are the 14th and
    // 15th fields of the whole line.
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    Some(ticks / hz)
}

/// The machine's CPU time so far (s, all cores): (busy, steal). Steal is the time the
/// hypervisor ran something else while this VM's CPUs wanted to run.
#[allow(unsafe_code)]
pub fn machine_cpu_seconds() -> Option<(f64, f64)> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    let line = stat.lines().find(|l| l.starts_with("cpu "))?;
    let v: Vec<f64> = line
        .split_whitespace()
        .skip(1)
        .filter_map(|f| f.parse().ok())
        .collect();
    // user nice system idle iowait irq softirq steal
    let busy = v.first()? + v.get(1)? + v.get(2)? + v.get(5)? + v.get(6)?;
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    Some((busy / hz, v.get(7)? / hz))
}
