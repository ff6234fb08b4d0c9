//! Hosts as Linux network namespaces, for multi-host tests (root only).
//!
//! A [`Net`] is a private lab network: one namespace per host on a bridge, addresses
//! `10.231.0.N/24`, no route out; [`Net::cable`] adds a dedicated link that [`Cable::cut`]
//! pulls and [`Cable::restore`] plugs back. [`Net::command`] runs a service in a host,
//! [`Net::block_on`] a test client. Dropping the `Net` deletes its namespaces (stale ones are
//! deleted by the next [`Net::new`]). More: docs/testing.md, "Network namespaces".

use std::fs::File;
use std::os::fd::{AsRawFd, RawFd};
use std::process::Command as StdCommand;
use std::sync::atomic::{AtomicU32, Ordering};

/// The first two octets of every address made here (a private range).
pub const SUBNET: &str = "10.231";

/// Prefix of the namespaces' names: `rumbo-net-<pid>-<n>-<host>`.
const PREFIX: &str = "rumbo-net-";

/// Whether network namespaces can be made here: root, and `ip netns` works. `Err` says
/// why not.
#[allow(unsafe_code)]
pub fn available() -> Result<(), String> {
    // SAFETY: geteuid(2) has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        return Err("not root (network namespaces need CAP_SYS_ADMIN and CAP_NET_ADMIN)".into());
    }
    let probe = format!("{PREFIX}{}-probe", std::process::id());
    ip(&["netns", "add", &probe]).map_err(|e| format!("`ip netns add` does not work: {e}"))?;
    ip(&["netns", "del", &probe]).map_err(|e| format!("`ip netns del` does not work: {e}"))
}

/// For a test that needs namespaces: true when they are available. Otherwise panics with
/// the reason when `CI` is set (the test must run there), and else prints that `test` is
/// skipped and why, and returns false.
pub fn required_by(test: &str) -> bool {
    match available() {
        Ok(()) => true,
        Err(why) if std::env::var_os("CI").is_some() => {
            panic!("{test} needs network namespaces (CI is set): {why}")
        }
        Err(why) => {
            eprintln!("SKIPPED {test}: {why} (run as root with iproute2; CI runs it)");
            false
        }
    }
}

/// Runs `ip ARGS`; `Err` holds its stderr.
pub fn ip(args: &[&str]) -> Result<(), String> {
    let out = StdCommand::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("ip {}: {e}", args.join(" ")))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

fn must(args: &[&str]) {
    if let Err(e) = ip(args) {
        panic!("{e}");
    }
}

/// Enters the network namespace open at `fd` (the calling thread only).
#[allow(unsafe_code)]
fn enter(fd: RawFd) -> std::io::Result<()> {
    // SAFETY: setns(2) on a namespace file descriptor we hold open.
    if unsafe { libc::setns(fd, libc::CLONE_NEWNET) } == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// One host: a namespace with `lan0` on the lab's switch.
struct Host {
    name: String,
    ns: String,
    ip: String,
    fd: File,
}

/// A lab network of namespaces (see the module documentation).
pub struct Net {
    tag: String,
    switch: String,
    hosts: Vec<Host>,
    cables: u32,
}

/// A dedicated link between two hosts of a [`Net`].
pub struct Cable {
    switch: String,
    bridge: String,
    /// The addresses of its two ends.
    pub ends: [String; 2],
}

impl Cable {
    /// Pulls the cable: frames between the two hosts are dropped from now on, silently.
    pub fn cut(&self) {
        must(&["-n", &self.switch, "link", "set", &self.bridge, "down"]);
    }

    /// Plugs it back.
    pub fn restore(&self) {
        must(&["-n", &self.switch, "link", "set", &self.bridge, "up"]);
    }
}

impl Net {
    /// Makes the namespaces of `hosts` (short names, at most 8 characters) and the switch
    /// joining them; host `i` gets the address `10.231.0.(i + 1)`.
    pub fn new(hosts: &[&str]) -> Net {
        static SERIAL: AtomicU32 = AtomicU32::new(0);
        remove_orphans();
        let tag = format!(
            "{PREFIX}{}-{}",
            std::process::id(),
            SERIAL.fetch_add(1, Ordering::Relaxed)
        );
        let mut net = Net {
            switch: format!("{tag}-switch"),
            tag,
            hosts: Vec::new(),
            cables: 0,
        };
        // From here on, Drop cleans up whatever was made.
        add_namespace(&net.switch);
        let sw = net.switch.clone();
        must(&["-n", &sw, "link", "add", "lan", "type", "bridge"]);
        must(&["-n", &sw, "link", "set", "lan", "up"]);
        for (i, name) in hosts.iter().enumerate() {
            assert!(name.len() <= 8, "host name {name:?} longer than 8");
            let ns = format!("{}-{name}", net.tag);
            add_namespace(&ns);
            let fd = File::open(format!("/run/netns/{ns}"))
                .unwrap_or_else(|e| panic!("open /run/netns/{ns}: {e}"));
            let ip = format!("{SUBNET}.0.{}", i + 1);
            net.hosts.push(Host {
                name: (*name).to_owned(),
                ns: ns.clone(),
                ip: ip.clone(),
                fd,
            });
            let port = format!("{name}-l");
            must(&[
                "link", "add", "lan0", "netns", &ns, "type", "veth", "peer", "name", &port,
                "netns", &sw,
            ]);
            must(&["-n", &sw, "link", "set", &port, "master", "lan", "up"]);
            must(&["-n", &ns, "addr", "add", &format!("{ip}/24"), "dev", "lan0"]);
            must(&["-n", &ns, "link", "set", "lan0", "up"]);
        }
        net
    }

    fn host(&self, name: &str) -> &Host {
        self.hosts
            .iter()
            .find(|h| h.name == name)
            .unwrap_or_else(|| panic!("no host {name:?}"))
    }

    /// The LAN address of `host`.
    pub fn ip(&self, host: &str) -> &str {
        &self.host(host).ip
    }

    /// The namespace name of `host` (for `ip -n`).
    pub fn namespace(&self, host: &str) -> &str {
        &self.host(host).ns
    }

    /// A dedicated link between hosts `a` and `b` (through a bridge of its own, subnet
    /// `10.231.K.0/24`), which from now on carries all traffic between their LAN addresses
    /// (host routes on both sides), so that cutting it separates them and no one else.
    pub fn cable(&mut self, a: &str, b: &str) -> Cable {
        self.cables += 1;
        let k = self.cables;
        let bridge = format!("cable{k}");
        let sw = self.switch.clone();
        must(&["-n", &sw, "link", "add", &bridge, "type", "bridge"]);
        must(&["-n", &sw, "link", "set", &bridge, "up"]);
        let ends = [format!("{SUBNET}.{k}.1"), format!("{SUBNET}.{k}.2")];
        let dev = format!("cable{k}");
        for (host, end) in [a, b].iter().zip(&ends) {
            let ns = self.namespace(host).to_owned();
            let port = format!("{host}-c{k}");
            must(&[
                "link", "add", &dev, "netns", &ns, "type", "veth", "peer", "name", &port, "netns",
                &sw,
            ]);
            must(&["-n", &sw, "link", "set", &port, "master", &bridge, "up"]);
            must(&["-n", &ns, "addr", "add", &format!("{end}/24"), "dev", &dev]);
            must(&["-n", &ns, "link", "set", &dev, "up"]);
        }
        for (from, to, via) in [(a, b, &ends[1]), (b, a, &ends[0])] {
            let target = format!("{}/32", self.ip(to));
            let ns = self.namespace(from).to_owned();
            must(&["-n", &ns, "route", "add", &target, "via", via, "dev", &dev]);
        }
        Cable {
            switch: sw,
            bridge,
            ends,
        }
    }

    /// `program` as a child that runs in `host` (it enters the host's namespace between
    /// fork and exec).
    #[allow(unsafe_code)]
    pub fn command(
        &self,
        host: &str,
        program: impl AsRef<std::ffi::OsStr>,
    ) -> tokio::process::Command {
        let fd = self.host(host).fd.as_raw_fd();
        let mut command = tokio::process::Command::new(program);
        // SAFETY: the closure only calls setns(2), which is async-signal-safe; the
        // namespace file stays open (held by `self`) while children are spawned.
        unsafe {
            command.pre_exec(move || enter(fd));
        }
        command
    }

    /// Runs the future made by `make` in `host`: on a thread that enters the host's
    /// namespace, on a current-thread Tokio runtime whose blocking threads enter it too, so
    /// that every socket the future opens is the host's. Panics propagate.
    pub fn block_on<F, Fut, T>(&self, host: &str, make: F) -> T
    where
        F: FnOnce() -> Fut + Send,
        Fut: std::future::Future<Output = T>,
        T: Send,
    {
        let fd = self.host(host).fd.as_raw_fd();
        std::thread::scope(|scope| {
            let thread = std::thread::Builder::new()
                .name(format!("in-{host}"))
                .spawn_scoped(scope, move || {
                    enter(fd).expect("setns into the client's namespace");
                    let runtime = tokio::runtime::Builder::new_current_thread()
                        .enable_all()
                        .on_thread_start(move || {
                            enter(fd).expect("setns (runtime thread)");
                        })
                        .build()
                        .expect("tokio runtime");
                    runtime.block_on(make())
                })
                .expect("spawn the client thread");
            match thread.join() {
                Ok(value) => value,
                Err(panic) => std::panic::resume_unwind(panic),
            }
        })
    }
}

impl Drop for Net {
    fn drop(&mut self) {
        for host in &self.hosts {
            if let Err(e) = ip(&["netns", "del", &host.ns]) {
                eprintln!("cleanup: {e}");
            }
        }
        if let Err(e) = ip(&["netns", "del", &self.switch]) {
            eprintln!("cleanup: {e}");
        }
    }
}

fn add_namespace(ns: &str) {
    must(&["netns", "add", ns]);
    must(&["-n", ns, "link", "set", "lo", "up"]);
}

/// Deletes the namespaces of test processes that are gone (killed before their Drop).
#[allow(unsafe_code)]
fn remove_orphans() {
    let Ok(entries) = std::fs::read_dir("/run/netns") else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(rest) = name.strip_prefix(PREFIX) else {
            continue;
        };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<i32>().ok()) else {
            continue;
        };
        // SAFETY: kill(2) with signal 0 only checks that the process exists.
        let gone = unsafe { libc::kill(pid, 0) } != 0
            && std::io::Error::last_os_error().raw_os_error() == Some(libc::ESRCH);
        if gone {
            let _ = ip(&["netns", "del", &name]);
        }
    }
}
