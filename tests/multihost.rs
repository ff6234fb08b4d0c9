//! The stack across hosts, with faults (issue #9): one network namespace per service plus one
//! for the clients, a cable between controller and gateway, mutual TLS and tokens. E3 across
//! the hosts; 20 cable cuts (the watchdog stops the robot); 5 simulator kills (UNAVAILABLE,
//! then a reconnect); the planner killed mid-Navigate (an error, the robot stops); E3 twice
//! on one local lab. How soon each happens is printed, not asserted. Needs root and
//! iproute2 (fails under `CI`, skipped otherwise).
//!
//! `cargo test -p rumbo-contract-tests --test multihost -- --nocapture`
//! (after `cargo build --workspace --bins`); prints a table of every timing. The scenarios in
//! full: docs/testing.md, "multihost".

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use futures::StreamExt;
use rcgen::{
    BasicConstraints, CertificateParams, CertifiedIssuer, DnType, ExtendedKeyUsagePurpose, IsCa,
    KeyPair, KeyUsagePurpose,
};
use rumbo_contract_tests::netns::{self, Cable, Net};
use rumbo_kit::client::{ClientTls, ConnectOptions};
use rumbo_lab::experiment::{self, Settings};
use rumbo_lab::scenario::{self, MissionScenario};
use rumbo_lab::stack::{Lab, PILOT_TOKEN, Process, bin_dir, start_command};
use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as ctl;
use rumbo_proto::gateway::v1 as gw;
use rumbo_proto::planner::v1 as plan;
use rumbo_proto::simulator::v1 as sim;
use tokio::sync::watch;
use tonic::transport::Channel;

const HOSTS: [&str; 6] = ["sim", "gw", "ctl", "traj", "plan", "cli"];
const OBSERVER_TOKEN: &str = "multihost-observer-token";
/// The gateway's watchdog (s), as in the lab.
const WATCHDOG: f64 = 0.3;
/// The lock-step E3 robot and the real-time robot of the fault runs.
const E3: &str = "e3";
const RT: &str = "rt";
const CUTS: usize = 20;
const RESTARTS: usize = 5;
/// Bound of every wait for a condition.
const WAIT: Duration = Duration::from_secs(20);
/// Ground truth at rest: speeds below these.
const REST_V: f64 = 0.005;
const REST_OMEGA: f64 = 0.02;

fn scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

// ---------------------------------------------------------------------------------------
// Certificates: a CA and one certificate per host (server and client use).

struct Pki {
    dir: tempfile::TempDir,
}

impl Pki {
    fn new(net: &Net, extra: &[(&str, &str)]) -> Pki {
        let dir = tempfile::tempdir().expect("pki dir");
        let mut params = CertificateParams::new(Vec::<String>::new()).expect("ca params");
        params.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
        params
            .distinguished_name
            .push(DnType::CommonName, "rumbo multihost CA");
        params.key_usages = vec![
            KeyUsagePurpose::KeyCertSign,
            KeyUsagePurpose::CrlSign,
            KeyUsagePurpose::DigitalSignature,
        ];
        let ca =
            CertifiedIssuer::self_signed(params, KeyPair::generate().expect("ca key")).expect("ca");
        std::fs::write(dir.path().join("ca.pem"), ca.pem()).unwrap();
        for host in HOSTS {
            let mut names = vec![net.ip(host).to_owned()];
            names.extend(
                extra
                    .iter()
                    .filter(|(h, _)| *h == host)
                    .map(|(_, ip)| ip.to_string()),
            );
            let mut params = CertificateParams::new(names).expect("leaf params");
            params
                .distinguished_name
                .push(DnType::CommonName, format!("rumbo-{host}"));
            params.extended_key_usages = vec![
                ExtendedKeyUsagePurpose::ServerAuth,
                ExtendedKeyUsagePurpose::ClientAuth,
            ];
            let key = KeyPair::generate().expect("leaf key");
            let cert = params.signed_by(&key, &*ca).expect("sign");
            std::fs::write(dir.path().join(format!("{host}.pem")), cert.pem()).unwrap();
            std::fs::write(dir.path().join(format!("{host}.key")), key.serialize_pem()).unwrap();
        }
        Pki { dir }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    fn toml_path(&self, name: &str) -> String {
        format!("{:?}", self.path(name).display().to_string())
    }

    /// The `[server]` table of `host`: TLS with its certificate, clients need one by the CA.
    fn server(&self, host: &str) -> String {
        format!(
            "[server]\ntls_cert = {}\ntls_key = {}\ntls_client_ca = {}\n",
            self.toml_path(&format!("{host}.pem")),
            self.toml_path(&format!("{host}.key")),
            self.toml_path("ca.pem")
        )
    }

    /// A client TOML table `{ ca, cert, key }` for connections made by `host`.
    fn client_toml(&self, host: &str) -> String {
        format!(
            "{{ ca = {}, cert = {}, key = {} }}",
            self.toml_path("ca.pem"),
            self.toml_path(&format!("{host}.pem")),
            self.toml_path(&format!("{host}.key"))
        )
    }

    fn client(&self, host: &str) -> ClientTls {
        ClientTls {
            ca: Some(self.path("ca.pem")),
            domain: None,
            cert: Some(self.path(&format!("{host}.pem"))),
            key: Some(self.path(&format!("{host}.key"))),
        }
    }
}

// ---------------------------------------------------------------------------------------
// The hosts' services.

struct Hosts<'a> {
    net: &'a Net,
    pki: &'a Pki,
    scenario: &'a MissionScenario,
    dir: tempfile::TempDir,
}

impl Hosts<'_> {
    /// Starts `rumbo-<name>` in `host`, listening on `listen`, with `config` (plus the
    /// host's `[server]` TLS table); waits for SERVING over mutual TLS from the client host.
    async fn start(&self, host: &str, name: &'static str, listen: &str, config: &str) -> Process {
        let path = self.dir.path().join(format!("{name}.toml"));
        std::fs::write(&path, format!("{}\n{config}", self.pki.server(host))).unwrap();
        let state = self.dir.path().join(format!("{name}-state"));
        let mut command = self
            .net
            .command(host, bin_dir().join(format!("rumbo-{name}")));
        command
            .args(["--listen", listen, "--config"])
            .arg(&path)
            .env("XDG_STATE_HOME", &state)
            .env(
                "RUST_LOG",
                std::env::var("RUST_LOG").unwrap_or_else(|_| "info".into()),
            );
        let options = ConnectOptions {
            deadline: WAIT,
            tls: self.pki.client("cli"),
            ..Default::default()
        };
        start_command(command, name, &options)
            .await
            .unwrap_or_else(|e| panic!("{name} in {host}: {e}"))
    }

    async fn simulator(&self, listen: &str) -> Process {
        let p = self
            .start(
                "sim",
                "simulator",
                listen,
                // Ground truth every 10 ms, for the stop times.
                "[simulator]\ntick_hz = 200.0\nodometry_hz = 100.0\n",
            )
            .await;
        // The lock-step E3 robot, with the scenario's noise (the real-time robot is spawned
        // by the gateway on every connect).
        let r = experiment::robot(
            E3,
            &self.scenario.robot,
            &self.scenario.noise,
            experiment::mission_start(self.scenario),
        )
        .unwrap();
        sim_client(&p)
            .spawn_robot(r.spawn)
            .await
            .expect("spawn the E3 robot");
        p
    }

    fn gateway_config(&self, simulator: &str) -> String {
        let r = &self.scenario.robot;
        let s = &self.scenario.start;
        format!(
            r#"[gateway]
auth = "tokens"
[[gateway.tokens]]
name = "pilots"
role = "pilot"
token = "{PILOT_TOKEN}"
[[gateway.tokens]]
name = "watcher"
role = "observer"
token = "{OBSERVER_TOKEN}"

[[gateway.robots]]
id = "{E3}"
backend = "simulator"
watchdog = {WATCHDOG}
[gateway.robots.simulator]
address = "{simulator}"
pose_source = "mocap"
tls = {tls}

[[gateway.robots]]
id = "{RT}"
backend = "simulator"
watchdog = {WATCHDOG}
[gateway.robots.params]
mass = {mass}
inertia = {inertia}
com_offset = {com}
wheel_radius = {wr}
half_track = {ht}
[gateway.robots.simulator]
address = "{simulator}"
pose_source = "mocap"
tls = {tls}
[gateway.robots.simulator.spawn]
clock = "realtime"
model = "dynamic"
x = {x}
y = {y}
theta = {theta}
"#,
            mass = r.mass,
            inertia = r.inertia,
            com = r.com_offset,
            wr = r.wheel_radius,
            ht = r.half_track,
            x = s.x,
            y = s.y,
            theta = s.theta,
            tls = self.pki.client_toml("gw"),
        )
    }

    async fn planner(
        &self,
        listen: &str,
        trajectory: &str,
        controller: &str,
        gateway: &str,
    ) -> Process {
        let maps = self.dir.path().join("maps");
        let tls = self.pki.client_toml("plan");
        let config = format!(
            "[auth]\nmode = \"off\"\n[planner]\ndata_dir = {:?}\ntrajectory_address = \"{}\"\ntrajectory_tls = {tls}\ncontroller_address = \"{}\"\ncontroller_tls = {tls}\ngateway_address = \"{}\"\ngateway_tls = {tls}\ngateway_token = \"{PILOT_TOKEN}\"\n",
            maps.display().to_string(),
            trajectory,
            controller,
            gateway,
        );
        self.start("plan", "planner", listen, &config).await
    }
}

fn sim_client(p: &Process) -> sim::simulator_service_client::SimulatorServiceClient<Channel> {
    sim::simulator_service_client::SimulatorServiceClient::new(p.channel.clone())
}

fn gw_client(p: &Process) -> gw::robot_gateway_service_client::RobotGatewayServiceClient<Channel> {
    gw::robot_gateway_service_client::RobotGatewayServiceClient::new(p.channel.clone())
}

/// The controller's `[auth]` table: the gateway's two tokens (a caller's token is checked
/// by the controller and again by the gateway, which the controller forwards it to).
fn auth_table() -> String {
    format!(
        "[auth]\n[[auth.tokens]]\nname = \"pilots\"\nrole = \"pilot\"\ntoken = \"{PILOT_TOKEN}\"\n\
         [[auth.tokens]]\nname = \"watcher\"\nrole = \"observer\"\ntoken = \"{OBSERVER_TOKEN}\"\n"
    )
}

fn with_token<T>(message: T, token: &str) -> tonic::Request<T> {
    let mut request = tonic::Request::new(message);
    request.metadata_mut().insert(
        "authorization",
        format!("Bearer {token}").parse().expect("ascii"),
    );
    request
}

/// `host:port` → `host:0` (a fresh port on the same host).
fn any_port(address: &str) -> String {
    format!("{}:0", address.rsplit_once(':').expect("host:port").0)
}

// ---------------------------------------------------------------------------------------
// Watching the robot: ground truth from the simulator, health from the gateway.

/// The latest ground-truth sample of a robot: (arrival, t, v, omega).
type TruthSample = Option<(Instant, f64, f64, f64)>;

/// Subscribes to `robot`'s TRUTH observations (a Connect stream without commands); the
/// task ends when the simulator goes away.
async fn watch_truth(simulator: &Process, robot: &str) -> watch::Receiver<TruthSample> {
    let (tx, rx) = watch::channel(None);
    let (out, requests) = tokio::sync::mpsc::channel(1);
    out.send(sim::ConnectRequest {
        robot_id: robot.into(),
        command: None,
        include_truth: true,
    })
    .await
    .unwrap();
    let mut stream = sim_client(simulator)
        .connect(tokio_stream::wrappers::ReceiverStream::new(requests))
        .await
        .expect("simulator Connect (observe)")
        .into_inner();
    tokio::spawn(async move {
        let _keep_open = out;
        while let Some(Ok(m)) = stream.next().await {
            if let Some(o) = m.observation
                && o.source() == common::PoseSource::Truth
            {
                tx.send_replace(Some((Instant::now(), o.t, o.v, o.omega)));
            }
        }
    });
    rx
}

/// Waits (at most `limit`) for a truth sample arriving after `after` that satisfies
/// `test(v, omega)`; returns its arrival.
async fn truth_when(
    truth: &mut watch::Receiver<TruthSample>,
    after: Instant,
    limit: Duration,
    test: impl Fn(f64, f64) -> bool,
) -> Option<Instant> {
    tokio::time::timeout(limit, async {
        loop {
            if let Some((at, _, v, omega)) = *truth.borrow_and_update()
                && at > after
                && test(v, omega)
            {
                return Some(at);
            }
            if truth.changed().await.is_err() {
                return None;
            }
        }
    })
    .await
    .ok()
    .flatten()
}

fn at_rest(v: f64, omega: f64) -> bool {
    v.abs() < REST_V && omega.abs() < REST_OMEGA
}

/// The gateway's health of `robot`, with the arrival of each change.
async fn watch_health(
    gateway: &Process,
    robot: &str,
) -> watch::Receiver<Option<(Instant, gw::RobotHealth)>> {
    let (tx, rx) = watch::channel(None);
    let mut stream = gw_client(gateway)
        .stream_state(with_token(
            gw::StreamStateRequest {
                robot_id: robot.into(),
            },
            OBSERVER_TOKEN,
        ))
        .await
        .expect("gateway StreamState")
        .into_inner();
    tokio::spawn(async move {
        let mut last: Option<gw::RobotHealth> = None;
        while let Some(Ok(m)) = stream.next().await {
            if let Some(h) = m.health
                && last.as_ref() != Some(&h)
            {
                last = Some(h.clone());
                tx.send_replace(Some((Instant::now(), h)));
            }
        }
    });
    rx
}

async fn health_when(
    health: &mut watch::Receiver<Option<(Instant, gw::RobotHealth)>>,
    after: Instant,
    limit: Duration,
    test: impl Fn(&gw::RobotHealth) -> bool,
) -> Option<(Instant, gw::RobotHealth)> {
    tokio::time::timeout(limit, async {
        loop {
            if let Some((at, h)) = &*health.borrow_and_update()
                && *at > after
                && test(h)
            {
                return Some((*at, h.clone()));
            }
            if health.changed().await.is_err() {
                return None;
            }
        }
    })
    .await
    .ok()
    .flatten()
}

// ---------------------------------------------------------------------------------------
// Missions.

async fn e3(lab: &Lab, s: &MissionScenario, what: &str, table: &mut Table) {
    let r = tokio::time::timeout(
        Duration::from_secs(120),
        experiment::run_mission(lab, E3, s, &scenarios(), Settings::Rumbo),
    )
    .await
    .unwrap_or_else(|_| panic!("{what}: E3 did not end within 120 s"))
    .unwrap_or_else(|e| panic!("{what}: E3: {e}"));
    println!(
        "{what}: E3 {} in {:.2} s wall ({:.2} s robot time), mean distance {:.4} m, max wheel torque {:.3} N·m",
        r.status, r.wall_time, r.duration, r.metrics.mean_distance, r.metrics.max_wheel_torque
    );
    assert!(r.arrived, "{what}: E3 {}: {}", r.status, r.reason);
    for e in &r.expectations {
        assert!(
            e.ok,
            "{what}: E3 {}: {} (bound {})",
            e.name, e.value, e.bound
        );
    }
    table.one(&format!("{what}: E3 wall time"), r.wall_time);
}

/// A straight line from the rest pose at the origin, 0.25 m/s for `duration` s.
fn line_follow(duration: f64) -> ctl::FollowRequest {
    let s = scenario::mission(&scenarios()).unwrap();
    let c = s.controllers.get("rumbo").expect("[controllers.rumbo]");
    ctl::FollowRequest {
        robot_id: RT.into(),
        trajectory: Some(common::Trajectory {
            summary: Some(common::TrajectorySummary {
                duration,
                ..Default::default()
            }),
            curve: Some(common::ReferenceCurve {
                curve: Some(common::reference_curve::Curve::Line(common::Line {
                    start: Some(common::Vec2 { x: 0.0, y: 0.0 }),
                    heading: 0.0,
                    speed: 0.25,
                })),
            }),
            ..Default::default()
        }),
        controller: Some(experiment::controller_spec(c).unwrap()),
        rate_hz: 10.0,
        goal_tolerance: 0.05,
        ..Default::default()
    }
}

/// Puts the real-time robot back at `pose` and waits until the gateway's states show it
/// there (a teleport is seen by the gateway one motion-capture frame later; a pilot
/// starting before that would start from where the robot was).
async fn reset_rt(lab: &Lab, pose: common::Pose2) {
    sim_client(&lab.simulator)
        .reset(sim::ResetRequest {
            robot_id: RT.into(),
            pose: Some(pose),
        })
        .await
        .expect("reset the real-time robot");
    let mut states = gw_client(&lab.gateway)
        .stream_state(with_token(
            gw::StreamStateRequest {
                robot_id: RT.into(),
            },
            OBSERVER_TOKEN,
        ))
        .await
        .expect("gateway StreamState")
        .into_inner();
    let there = tokio::time::timeout(WAIT, async {
        while let Some(Ok(m)) = states.next().await {
            if let Some(p) = m.state.and_then(|s| s.pose)
                && (p.x - pose.x).hypot(p.y - pose.y) < 0.02
            {
                return true;
            }
        }
        false
    })
    .await
    .unwrap_or(false);
    assert!(
        there,
        "the gateway does not show the reset robot at {pose:?}"
    );
}

/// Opens a Follow, retrying while the previous pilot's lease is still held (a cut
/// controller cannot release it; it lapses after its ttl).
async fn open_follow(
    lab: &Lab,
    request: ctl::FollowRequest,
) -> tonic::Streaming<ctl::FollowResponse> {
    let mut client = ctl::controller_service_client::ControllerServiceClient::new(
        lab.controller.channel.clone(),
    );
    let give_up = Instant::now() + WAIT;
    loop {
        match client
            .follow(with_token(request.clone(), PILOT_TOKEN))
            .await
        {
            Ok(stream) => return stream.into_inner(),
            Err(s)
                if Instant::now() < give_up
                    && matches!(
                        s.code(),
                        tonic::Code::FailedPrecondition | tonic::Code::Unavailable
                    ) =>
            {
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
            Err(s) => panic!("Follow: {s}"),
        }
    }
}

/// Drains a Follow to its end (bounded); the result, if one came.
async fn follow_end(
    stream: &mut tonic::Streaming<ctl::FollowResponse>,
) -> Result<ctl::FollowResult, String> {
    tokio::time::timeout(WAIT, async {
        let mut result = None;
        loop {
            match stream.next().await {
                Some(Ok(m)) => {
                    if m.result.is_some() {
                        result = m.result;
                    }
                }
                Some(Err(s)) => return Err(format!("stream error: {s}")),
                None => return result.ok_or_else(|| "ended without a result".to_owned()),
            }
        }
    })
    .await
    .map_err(|_| "no end within 20 s".to_owned())?
}

// ---------------------------------------------------------------------------------------
// Timings.

#[derive(Default)]
struct Table {
    rows: Vec<(String, Vec<f64>)>,
}

impl Table {
    fn add(&mut self, what: &str, samples: Vec<f64>) {
        let max = samples.iter().copied().fold(f64::NAN, f64::max);
        println!(
            "timing: {what}: {} samples, max {:.1} ms",
            samples.len(),
            max * 1e3
        );
        self.rows.push((what.to_owned(), samples));
    }

    fn one(&mut self, what: &str, value: f64) {
        self.add(what, vec![value]);
    }

    fn print(&self) {
        println!("\nmultihost timings (ms; n, min / median / max):");
        println!(
            "{:<66} {:>3} {:>9} {:>9} {:>9}",
            "what", "n", "min", "median", "max"
        );
        for (what, samples) in &self.rows {
            let mut s = samples.clone();
            s.sort_by(f64::total_cmp);
            if s.is_empty() {
                println!("{what:<66}   0");
                continue;
            }
            let ms = |x: f64| x * 1e3;
            println!(
                "{what:<66} {:>3} {:>9.1} {:>9.1} {:>9.1}",
                s.len(),
                ms(s[0]),
                ms(s[s.len() / 2]),
                ms(s[s.len() - 1])
            );
        }
    }
}

// ---------------------------------------------------------------------------------------

#[test]
fn stack_across_hosts_survives_cable_cuts_and_process_kills() {
    if !netns::required_by("multihost") {
        return;
    }
    let mut net = Net::new(&HOSTS);
    let cable = net.cable("ctl", "gw");
    let pki = Pki::new(&net, &[("ctl", &cable.ends[0]), ("gw", &cable.ends[1])]);
    let scenario = scenario::mission(&scenarios()).expect("scenarios/e3.toml");
    let hosts = Hosts {
        net: &net,
        pki: &pki,
        scenario: &scenario,
        dir: tempfile::tempdir().unwrap(),
    };
    let started = Instant::now();
    let table = net.block_on("cli", || run(&hosts, &cable));
    table.print();
    println!(
        "multihost: wall time {:.1} s",
        started.elapsed().as_secs_f64()
    );
}

async fn run(h: &Hosts<'_>, cable: &Cable) -> Table {
    let net = h.net;
    let s = h.scenario;
    let mut table = Table::default();

    // The five hosts, each service on its host's LAN address.
    let simulator = h.simulator(&format!("{}:0", net.ip("sim"))).await;
    let gateway = h
        .start(
            "gw",
            "gateway",
            &format!("{}:0", net.ip("gw")),
            &h.gateway_config(&simulator.address),
        )
        .await;
    let controller = h
        .start(
            "ctl",
            "controller",
            &format!("{}:0", net.ip("ctl")),
            &format!(
                "{}[controller]\ngateway_address = \"{}\"\ngateway_token = \"{PILOT_TOKEN}\"\ngateway_tls = {}\nlease_ttl = 1.0\n",
                auth_table(),
                gateway.address,
                h.pki.client_toml("ctl")
            ),
        )
        .await;
    let trajectory = h
        .start("traj", "trajectory", &format!("{}:0", net.ip("traj")), "")
        .await;
    let planner = h
        .planner(
            &format!("{}:0", net.ip("plan")),
            &trajectory.address,
            &controller.address,
            &gateway.address,
        )
        .await;
    let mut lab = Lab::from_processes(simulator, gateway, controller, trajectory, planner);
    lab.wait_connected(2).await.expect("both robots CONNECTED");
    for p in [
        &lab.simulator,
        &lab.gateway,
        &lab.controller,
        &lab.trajectory,
        &lab.planner,
    ] {
        println!("{:<10} {} (mutual TLS)", p.name, p.address);
    }
    check_security(h, &lab).await;

    // 1. E3 across the hosts.
    e3(&lab, s, "across hosts", &mut table).await;

    // 2. Cable cuts during real-time Follows.
    cuts(&lab, cable, &mut table).await;
    e3(&lab, s, "after the cuts", &mut table).await;

    // 3. Simulator kills and restarts.
    restarts(h, &mut lab, &mut table).await;
    e3(&lab, s, "after the simulator restarts", &mut table).await;

    // 4. The planner killed during a Navigate.
    planner_kill(h, &mut lab, &mut table).await;
    e3(&lab, s, "with a restarted planner", &mut table).await;

    lab.stop().await;
    table
}

/// TLS and tokens are on: plaintext is refused, and the gateway wants a token.
async fn check_security(h: &Hosts<'_>, lab: &Lab) {
    for p in [
        &lab.simulator,
        &lab.gateway,
        &lab.controller,
        &lab.trajectory,
        &lab.planner,
    ] {
        let plaintext = rumbo_kit::client::wait_serving(
            &p.address,
            "",
            &ConnectOptions {
                deadline: Duration::from_millis(800),
                connect_timeout: Duration::from_millis(400),
                ..Default::default()
            },
        )
        .await;
        assert!(plaintext.is_err(), "{} answered a plaintext client", p.name);
        let no_cert = ClientTls {
            ca: Some(h.pki.path("ca.pem")),
            ..Default::default()
        };
        let anonymous = rumbo_kit::client::wait_serving(
            &p.address,
            "",
            &ConnectOptions {
                deadline: Duration::from_millis(800),
                connect_timeout: Duration::from_millis(400),
                tls: no_cert,
                ..Default::default()
            },
        )
        .await;
        assert!(
            anonymous.is_err(),
            "{} answered a client without a certificate",
            p.name
        );
    }
    let status = gw_client(&lab.gateway)
        .list_robots(gw::ListRobotsRequest::default())
        .await
        .expect_err("ListRobots without a token");
    assert_eq!(status.code(), tonic::Code::Unauthenticated, "{status}");
    let status = gw_client(&lab.gateway)
        .stop(with_token(
            gw::StopRequest {
                robot_id: RT.into(),
            },
            OBSERVER_TOKEN,
        ))
        .await
        .expect_err("Stop with an observer token");
    assert_eq!(status.code(), tonic::Code::PermissionDenied, "{status}");
}

async fn cuts(lab: &Lab, cable: &Cable, table: &mut Table) {
    let mut truth = watch_truth(&lab.simulator, RT).await;
    let mut health = watch_health(&lab.gateway, RT).await;
    let (mut slowing_after, mut braking, mut at_rest_after, mut watchdog) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut reasons = std::collections::BTreeSet::new();
    for k in 0..CUTS {
        reset_rt(lab, common::Pose2::default()).await;
        let mut follow = open_follow(lab, line_follow(8.0)).await;
        // Moving at speed (in the simulator's ground truth).
        if truth_when(&mut truth, Instant::now(), WAIT, |v, _| v > 0.15)
            .await
            .is_none()
        {
            let last = *truth.borrow();
            panic!(
                "cut {k}: the robot did not reach 0.15 m/s (last truth {last:?}); the Follow: {:?}",
                follow_end(&mut follow).await
            );
        }
        let cut = Instant::now();
        cable.cut();
        // The robot slows (its last command's hold ends, or the watchdog's stop arrives),
        // then stands still.
        let slowing = truth_when(&mut truth, cut, WAIT, |v, _| v < 0.15)
            .await
            .unwrap_or_else(|| panic!("cut {k}: the robot kept its speed"));
        let rest = truth_when(&mut truth, cut, WAIT, at_rest)
            .await
            .unwrap_or_else(|| panic!("cut {k}: the robot did not stop"));
        let (fired, h) = health_when(&mut health, cut, WAIT, |h| h.watchdog_stopped)
            .await
            .unwrap_or_else(|| panic!("cut {k}: the gateway did not report a watchdog stop"));
        let secs = |t: Instant| t.duration_since(cut).as_secs_f64();
        slowing_after.push(secs(slowing));
        braking.push(rest.duration_since(slowing).as_secs_f64());
        at_rest_after.push(secs(rest));
        watchdog.push(secs(fired));
        // The stop is the watchdog's (its message), and the robot came to rest while no
        // command could reach it. How soon is in the table, not asserted: wall-clock
        // bounds failed on busy CI machines.
        assert!(
            h.message.contains("watchdog"),
            "cut {k}: stop after {:.3} s not by the watchdog ({})",
            secs(fired),
            h.message
        );
        // The robot stays at rest while the cable is out (1 s).
        let out_until = cut + Duration::from_secs(1);
        while let Ok(Ok(())) = tokio::time::timeout_at(out_until.into(), truth.changed()).await {
            if let Some((_, _, v, omega)) = *truth.borrow_and_update() {
                assert!(
                    at_rest(v, omega),
                    "cut {k}: moving again while cut: v {v}, omega {omega}"
                );
            }
        }
        cable.restore();
        // The controller has given the run up.
        let end = follow_end(&mut follow).await;
        match &end {
            Ok(r) => {
                assert_eq!(r.status(), ctl::FollowStatus::Aborted, "cut {k}: {r:?}");
                reasons.insert(r.reason.clone());
            }
            Err(e) => panic!("cut {k}: the Follow ended without a result: {e}"),
        }
    }
    println!("cuts: the Follows ended {reasons:?}");
    table.add("cable cut -> robot slowing (ground truth)", slowing_after);
    table.add("robot slowing -> at rest (braking, ground truth)", braking);
    table.add("cable cut -> robot at rest (ground truth)", at_rest_after);
    table.add("cable cut -> gateway reports watchdog stop", watchdog);

    // Restored: the next Follow arrives.
    reset_rt(lab, common::Pose2::default()).await;
    let mut follow = open_follow(lab, line_follow(2.0)).await;
    let r = follow_end(&mut follow)
        .await
        .expect("a Follow after the restore");
    assert_eq!(
        r.status(),
        ctl::FollowStatus::Arrived,
        "a Follow after the restore: {}",
        r.reason
    );
}

async fn restarts(h: &Hosts<'_>, lab: &mut Lab, table: &mut Table) {
    let address = lab.simulator.address.clone();
    let mut health = watch_health(&lab.gateway, RT).await;
    let (mut seen_down, mut reconnect, mut listening) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..RESTARTS {
        let killed = Instant::now();
        assert!(
            lab.simulator.kill(WAIT).await,
            "restart {k}: the simulator did not die"
        );
        let (down, hl) = health_when(&mut health, killed, WAIT, |h| {
            h.link() == gw::LinkStatus::Unavailable
        })
        .await
        .unwrap_or_else(|| panic!("restart {k}: the gateway did not report UNAVAILABLE"));
        seen_down.push(down.duration_since(killed).as_secs_f64());
        // While it is down: commands fail with UNAVAILABLE, the robot is listed UNAVAILABLE.
        let status = gw_client(&lab.gateway)
            .stop(with_token(
                gw::StopRequest {
                    robot_id: RT.into(),
                },
                PILOT_TOKEN,
            ))
            .await
            .expect_err("Stop while the simulator is down");
        assert_eq!(
            status.code(),
            tonic::Code::Unavailable,
            "restart {k}: {status}"
        );
        let robots = gw_client(&lab.gateway)
            .list_robots(with_token(gw::ListRobotsRequest::default(), OBSERVER_TOKEN))
            .await
            .unwrap()
            .into_inner()
            .robots;
        for r in &robots {
            assert_eq!(r.link(), gw::LinkStatus::Unavailable, "restart {k}: {r:?}");
        }
        if k == 0 {
            println!(
                "simulator down: gateway says {:?}: {}",
                hl.link(),
                hl.message
            );
            println!(
                "simulator down: Stop -> {:?}: {}",
                status.code(),
                status.message()
            );
        }
        // Down for a while (the gateway's backoff grows), then back on the same address.
        tokio::time::sleep(Duration::from_millis(500 + 250 * k as u64)).await;
        let restarted = Instant::now();
        lab.simulator = h.simulator(&address).await;
        let up = Instant::now();
        listening.push(up.duration_since(restarted).as_secs_f64());
        let (back, _) = health_when(&mut health, restarted, WAIT, |h| {
            h.link() == gw::LinkStatus::Connected
        })
        .await
        .unwrap_or_else(|| {
            panic!(
                "restart {k}: no reconnect; gateway log:\n{}",
                lab.gateway.stderr()
            )
        });
        // Reconnected (within WAIT); how soon is in the table.
        let after = back.saturating_duration_since(up).as_secs_f64();
        reconnect.push(after);
    }
    lab.wait_connected(2).await.expect("both robots back");
    table.add(
        "simulator SIGKILL -> gateway reports UNAVAILABLE",
        seen_down,
    );
    table.add(
        "simulator restart -> SERVING over mTLS (process start)",
        listening,
    );
    table.add(
        "simulator SERVING -> gateway link CONNECTED (reconnect)",
        reconnect,
    );
}

async fn planner_kill(h: &Hosts<'_>, lab: &mut Lab, table: &mut Table) {
    let s = h.scenario;
    reset_rt(lab, experiment::mission_start(s)).await;
    let mut truth = watch_truth(&lab.simulator, RT).await;
    let request = experiment::mission_request(s, RT, Settings::Rumbo).unwrap();
    let mut planner =
        plan::planner_service_client::PlannerServiceClient::new(lab.planner.channel.clone());
    let mut events = planner
        .navigate(with_token(request, PILOT_TOKEN))
        .await
        .expect("Navigate")
        .into_inner();
    // Under way: following, and moving in the ground truth.
    let following = tokio::time::timeout(WAIT, async {
        while let Some(Ok(e)) = events.next().await {
            if let Some(plan::mission_event::Event::Following(_)) = e.event.and_then(|e| e.event) {
                return true;
            }
        }
        false
    })
    .await
    .unwrap_or(false);
    assert!(following, "the real-time mission did not start following");
    truth_when(&mut truth, Instant::now(), WAIT, |v, _| v > 0.1)
        .await
        .expect("the robot moves under Navigate");

    let killed = Instant::now();
    assert!(lab.planner.kill(WAIT).await, "the planner did not die");
    let error = tokio::time::timeout(WAIT, async {
        loop {
            match events.next().await {
                Some(Ok(_)) => continue,
                Some(Err(status)) => return Ok(status),
                None => return Err("the stream ended without an error"),
            }
        }
    })
    .await
    .expect("the Navigate client hears of the kill")
    .unwrap_or_else(|e| panic!("{e}"));
    let error = rumbo_kit::client::connection_lost(error);
    let heard = killed.elapsed().as_secs_f64();
    println!(
        "planner killed: the Navigate client got {:?}: {}",
        error.code(),
        error.message()
    );
    // A server that dies mid-stream: UNAVAILABLE naming the connection (tonic's client
    // says UNKNOWN "h2 protocol error: error reading a body from connection", which
    // `connection_lost` reads as gRPC's own clients do), not a silent end or a hang.
    assert!(
        error.code() == tonic::Code::Unavailable && error.message().contains("connection"),
        "{error}"
    );
    let rest = truth_when(&mut truth, killed, WAIT, at_rest)
        .await
        .expect("the robot stops after the planner's death");
    // How soon is in the table (a wall-clock bound failed on busy CI machines).
    let stopped = rest.duration_since(killed).as_secs_f64();
    table.one("planner SIGKILL -> Navigate client gets the error", heard);
    table.one("planner SIGKILL -> robot at rest (ground truth)", stopped);

    // A new planner on its host.
    let listen = any_port(&lab.planner.address);
    lab.planner = h
        .planner(
            &listen,
            &lab.trajectory.address,
            &lab.controller.address,
            &lab.gateway.address,
        )
        .await;
}

/// Regression (found by the multi-host run, needs no root): a second mission after a Reset
/// of a lock-step robot planned from the robot's stale pose at the gateway (where the first
/// mission had left it), and aborted at once with a 2.2 m tracking error.
#[tokio::test]
async fn e3_runs_twice_on_one_lab() {
    let s = scenario::mission(&scenarios()).unwrap();
    let lab = experiment::lab_for(&bin_dir(), &scenarios(), &[E3], "warn")
        .await
        .unwrap();
    let mut table = Table::default();
    for run in ["first run", "second run"] {
        e3(&lab, &s, run, &mut table).await;
    }
    lab.stop().await;
}
