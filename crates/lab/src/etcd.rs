//! A real etcd (Debian's `etcd-server`; `$RUMBO_ETCD` or `etcd` on the PATH) for the map
//! store's tests and benchmark: one member on loopback ports with a temporary data
//! directory, killed and restarted on the same directory and ports (its maps survive),
//! stopped on drop.

use std::path::PathBuf;
use std::process::Stdio;
use std::time::{Duration, Instant};

use tokio::process::{Child, Command};

/// How long etcd gets to answer after a start.
const READY: Duration = Duration::from_secs(20);

/// A running etcd member.
pub struct Etcd {
    child: Option<Child>,
    dir: tempfile::TempDir,
    client_port: u16,
    peer_port: u16,
}

/// Why etcd could not be started.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct EtcdError(String);

fn free_port() -> Result<u16, EtcdError> {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .map_err(|e| EtcdError(format!("no free loopback port: {e}")))
}

fn binary() -> PathBuf {
    std::env::var_os("RUMBO_ETCD")
        .map(PathBuf::from)
        .unwrap_or_else(|| "etcd".into())
}

impl Etcd {
    /// Starts a fresh member and waits until it answers.
    pub async fn start() -> Result<Etcd, EtcdError> {
        let mut etcd = Etcd {
            child: None,
            dir: tempfile::tempdir().map_err(|e| EtcdError(format!("no data directory: {e}")))?,
            client_port: free_port()?,
            peer_port: free_port()?,
        };
        etcd.restart().await?;
        Ok(etcd)
    }

    /// `http://127.0.0.1:PORT`, the client URL.
    pub fn endpoint(&self) -> String {
        format!("http://127.0.0.1:{}", self.client_port)
    }

    /// Kills the member (SIGKILL) and waits for it to be gone.
    pub async fn kill(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill().await;
        }
    }

    /// Starts it again on the same data directory and ports (after [`Etcd::kill`]), and
    /// waits until it answers.
    pub async fn restart(&mut self) -> Result<(), EtcdError> {
        self.kill().await;
        let peer = format!("http://127.0.0.1:{}", self.peer_port);
        let client = self.endpoint();
        let child = Command::new(binary())
            .args(["--name", "rumbo-test"])
            .arg("--data-dir")
            .arg(self.dir.path().join("data"))
            .args(["--listen-client-urls", &client])
            .args(["--advertise-client-urls", &client])
            .args(["--listen-peer-urls", &peer])
            .args(["--initial-advertise-peer-urls", &peer])
            .args(["--initial-cluster", &format!("rumbo-test={peer}")])
            .args(["--log-level", "error"])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .kill_on_drop(true)
            .spawn()
            .map_err(|e| {
                EtcdError(format!(
                    "cannot start {} ({e}): install Debian's etcd-server package (the README's test command does) or set RUMBO_ETCD",
                    binary().display()
                ))
            })?;
        self.child = Some(child);
        let started = Instant::now();
        let mut kv = self.kv();
        loop {
            let probe = rumbo_etcd::etcdserverpb::RangeRequest {
                key: b"/".to_vec(),
                ..Default::default()
            };
            match tokio::time::timeout(Duration::from_secs(1), kv.range(probe)).await {
                Ok(Ok(_)) => return Ok(()),
                _ if started.elapsed() > READY => {
                    return Err(EtcdError(format!(
                        "etcd at {client} did not answer within {READY:?}"
                    )));
                }
                _ => tokio::time::sleep(Duration::from_millis(50)).await,
            }
        }
    }

    /// A client of its KV API (to write keys no planner would).
    pub fn kv(&self) -> rumbo_etcd::KvClient<tonic::transport::Channel> {
        rumbo_etcd::KvClient::new(
            tonic::transport::Endpoint::from_shared(self.endpoint())
                .expect("a loopback URL is a valid endpoint")
                .connect_lazy(),
        )
    }
}
