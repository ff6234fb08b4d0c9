//! The gateway's contract suite, through the real `rumbo-gateway` binary. Written once and
//! run against each backend: the simulator backend with a real `rumbo-simulator` (real-time
//! and lock-step clocks) and the ARCOS backend against the test ARCOS emulator — every RPC,
//! the lease rules, the watchdog, auth (both codes) and link faults. Module `service`: the
//! service with no robot behind it (health, reflection, config errors, SIGTERM, deadlines,
//! load shedding).
//!
//! Timing: no test bounds a wall-clock delay from above (that failed on busy machines).
//! A stop is proven by its cause (the stop's message names the stream's end, the
//! `end_control` or the watchdog) and by order; the watchdog by a lower bound (it does not
//! fire before its time). The `*_timing_report` tests print the measured numbers (run with
//! `--nocapture`); speed belongs to the benchmarks.

use std::time::{Duration, Instant};

use rumbo_contract_tests::arcos_emulator::{ArcosEmulator, EmulatorOptions};
use rumbo_contract_tests::*;
use rumbo_proto::common::v1 as common;
use rumbo_proto::gateway::v1 as pb;
use rumbo_proto::simulator::v1 as sim;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::transport::Channel;
use tonic::{Code, Request, Status, Streaming};

type Client = pb::robot_gateway_service_client::RobotGatewayServiceClient<Channel>;

const ROBOT: &str = "amigo-1";
const PILOT: &str = "pilot-token-alice";
const PILOT2: &str = "pilot-token-bob";
const OBSERVER: &str = "observer-token";
const WAIT: Duration = Duration::from_secs(10);

const TOKENS: &str = r#"
[[gateway.tokens]]
name = "alice"
role = "pilot"
token = "pilot-token-alice"
[[gateway.tokens]]
name = "bob"
role = "pilot"
token = "pilot-token-bob"
[[gateway.tokens]]
name = "screen"
role = "observer"
token = "observer-token"
"#;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Realtime,
    Lockstep,
    Arcos,
}

enum Peer {
    Simulator(Server),
    Restarted(#[allow(dead_code)] tokio::process::Child),
    Arcos(ArcosEmulator),
}

struct Fixture {
    kind: Kind,
    gateway: Server,
    peer: Option<Peer>,
    /// The backend's address (for restarts).
    backend_address: String,
}

fn sim_robot(address: &str, clock: &str, pose_source: &str) -> String {
    format!(
        r#"
[[gateway.robots]]
id = "{ROBOT}"
backend = "simulator"
watchdog = 0.3
[gateway.robots.simulator]
address = "{address}"
pose_source = "{pose_source}"
[gateway.robots.simulator.spawn]
clock = "{clock}"
model = "dynamic"
"#
    )
}

fn arcos_robot(address: &str) -> String {
    format!(
        r#"
[[gateway.robots]]
id = "{ROBOT}"
backend = "arcos"
watchdog = 0.3
[gateway.robots.arcos]
address = "{address}"
units = "amigo-sh"
"#
    )
}

impl Fixture {
    async fn start(kind: Kind) -> Fixture {
        Self::start_with_pose_source(kind, "mocap").await
    }

    async fn start_with_pose_source(kind: Kind, pose_source: &str) -> Fixture {
        let (peer, address, robot) = match kind {
            Kind::Realtime | Kind::Lockstep => {
                let simulator = Server::start("rumbo-simulator").await;
                let address = simulator.address().to_owned();
                let clock = if kind == Kind::Realtime {
                    "realtime"
                } else {
                    "lockstep"
                };
                let robot = sim_robot(&address, clock, pose_source);
                (Peer::Simulator(simulator), address, robot)
            }
            Kind::Arcos => return Self::start_arcos(EmulatorOptions::default()).await,
        };
        Self::launch(kind, peer, address, robot).await
    }

    /// An ARCOS fixture whose emulator behaves as `options` say.
    async fn start_arcos(options: EmulatorOptions) -> Fixture {
        let emulator = ArcosEmulator::start(options).await;
        let address = emulator.addr().to_string();
        let robot = arcos_robot(&address);
        Self::launch(Kind::Arcos, Peer::Arcos(emulator), address, robot).await
    }

    /// A gateway serving `robot` (its configuration table) of `peer` at `address`, once its
    /// link is up.
    async fn launch(kind: Kind, peer: Peer, address: String, robot: String) -> Fixture {
        let config = format!("[gateway]\n{TOKENS}\n{robot}");
        let gateway = Server::start_with(
            "rumbo-gateway",
            StartOptions {
                config_toml: Some(config),
                ..Default::default()
            },
        )
        .await;
        let fixture = Fixture {
            kind,
            gateway,
            peer: Some(peer),
            backend_address: address,
        };
        fixture.wait_link(pb::LinkStatus::Connected).await;
        fixture
    }

    fn client(&self) -> Client {
        Client::new(self.gateway.channel())
    }

    fn emulator(&self) -> &ArcosEmulator {
        match &self.peer {
            Some(Peer::Arcos(e)) => e,
            _ => panic!("not an ARCOS fixture"),
        }
    }

    async fn wait_link(&self, link: pb::LinkStatus) {
        let mut states = self.subscribe(OBSERVER).await.expect("subscribe");
        next_matching(&mut states, |m| {
            m.health.as_ref().is_some_and(|h| h.link() == link)
        })
        .await
        .unwrap_or_else(|| {
            panic!(
                "link never {link:?}; gateway stderr:\n{}",
                self.gateway.stderr()
            )
        });
    }

    async fn subscribe(&self, token: &str) -> Result<Streaming<pb::StreamStateResponse>, Status> {
        let request = authed(
            pb::StreamStateRequest {
                robot_id: ROBOT.into(),
            },
            token,
        );
        Ok(self.client().stream_state(request).await?.into_inner())
    }

    async fn acquire(&self, token: &str, holder: &str, ttl: f64) -> Result<pb::Lease, Status> {
        let request = authed(
            pb::AcquireLeaseRequest {
                robot_id: ROBOT.into(),
                holder: holder.into(),
                ttl,
            },
            token,
        );
        Ok(self
            .client()
            .acquire_lease(request)
            .await?
            .into_inner()
            .lease
            .expect("lease"))
    }

    async fn pilot(&self, token: &str) -> Result<Pilot, Status> {
        let (tx, rx) = mpsc::channel(16);
        let request = authed(ReceiverStream::new(rx), token);
        let replies = self.client().control(request).await?.into_inner();
        Ok(Pilot {
            tx: Some(tx),
            replies,
        })
    }
}

fn authed<T>(message: T, token: &str) -> Request<T> {
    let mut request = Request::new(message);
    if !token.is_empty() {
        request
            .metadata_mut()
            .insert("authorization", format!("Bearer {token}").parse().unwrap());
    }
    request
}

/// The next message that satisfies `pred`, within [`WAIT`].
async fn next_matching(
    stream: &mut Streaming<pb::StreamStateResponse>,
    pred: impl Fn(&pb::StreamStateResponse) -> bool,
) -> Option<pb::StreamStateResponse> {
    tokio::time::timeout(WAIT, async {
        while let Ok(Some(m)) = stream.message().await {
            if pred(&m) {
                return Some(m);
            }
        }
        None
    })
    .await
    .ok()
    .flatten()
}

fn twist(v: f64, omega: f64, hold: f64) -> common::MotionCommand {
    common::MotionCommand {
        command: Some(common::motion_command::Command::Twist(common::Twist {
            v,
            omega,
        })),
        hold,
    }
}

struct Pilot {
    tx: Option<mpsc::Sender<pb::ControlRequest>>,
    replies: Streaming<pb::ControlResponse>,
}

impl Pilot {
    async fn send(
        &mut self,
        lease: &str,
        command: common::MotionCommand,
    ) -> Result<pb::ControlResponse, Status> {
        let request = pb::ControlRequest {
            robot_id: ROBOT.into(),
            lease: lease.into(),
            command: Some(command),
        };
        self.tx
            .as_ref()
            .expect("open")
            .send(request)
            .await
            .expect("send");
        match tokio::time::timeout(WAIT, self.replies.message())
            .await
            .expect("a reply in time")
        {
            Ok(Some(reply)) => Ok(reply),
            Ok(None) => Err(Status::unknown("stream ended")),
            Err(status) => Err(status),
        }
    }
}

fn health(m: &pb::StreamStateResponse) -> &pb::RobotHealth {
    m.health.as_ref().expect("health")
}

/// After a pilot's stream ended: the observer sees the robot stopped by the stream's end
/// (the stop's message names `stream`, not the watchdog or a hold's end), the lease
/// still alice's, and (ARCOS) the wheels commanded to zero.
async fn stopped_by_the_streams_end(
    f: &Fixture,
    states: &mut Streaming<pb::StreamStateResponse>,
    stream: &str,
) {
    let stopped = next_matching(states, |m| {
        health(m).watchdog_stopped && health(m).message.contains(stream)
    })
    .await
    .unwrap_or_else(|| panic!("the end of the {stream} stops the robot"));
    assert_eq!(
        health(&stopped).lease_holder,
        "alice",
        "the lease outlives the stream"
    );
    if f.kind == Kind::Arcos {
        tokio::time::sleep(Duration::from_millis(100)).await;
        assert_eq!(f.emulator().commanded_wheel_speeds_mm_s(), (0.0, 0.0));
    }
}

// ---------------------------------------------------------------------------------------
// The suite.

async fn lists_the_robot(f: &Fixture) {
    let robots = f
        .client()
        .list_robots(authed(pb::ListRobotsRequest::default(), OBSERVER))
        .await
        .unwrap()
        .into_inner()
        .robots;
    assert_eq!(robots.len(), 1);
    let r = &robots[0];
    assert_eq!(r.robot_id, ROBOT);
    // Filtered by id: the robot when named, nothing for an id the gateway does not serve.
    for (ids, expected) in [(vec![ROBOT.to_owned()], 1), (vec!["nobody".to_owned()], 0)] {
        let some = f
            .client()
            .list_robots(authed(pb::ListRobotsRequest { robot_ids: ids }, OBSERVER))
            .await
            .unwrap()
            .into_inner()
            .robots;
        assert_eq!(some.len(), expected, "{some:?}");
    }
    assert_eq!(r.link(), pb::LinkStatus::Connected);
    assert!((r.watchdog - 0.3).abs() < 1e-9);
    assert!(r.params.as_ref().is_some_and(|p| p.wheel_radius > 0.0));
    let modes: Vec<_> = r.capabilities().collect();
    assert!(
        modes.contains(&common::CommandMode::Twist)
            && modes.contains(&common::CommandMode::WheelSpeeds),
        "{modes:?}"
    );
    let params = r.params.as_ref().unwrap();
    assert!((params.max_speed - 0.5).abs() < 1e-12 && (params.max_turn_rate - 0.87).abs() < 1e-12);
    let resolution = r.resolution.expect("the command resolution");
    match f.kind {
        Kind::Arcos => {
            assert_eq!(r.backend(), pb::Backend::Arcos);
            assert_eq!(r.clock(), pb::ClockMode::Realtime);
            assert!(!modes.contains(&common::CommandMode::WheelTorques));
            // VEL2 in 20 mm/s steps on 0.05 m wheels; VEL in mm/s; RVEL in °/s.
            assert!(
                (resolution.wheel_speed - 0.02 / params.wheel_radius).abs() < 1e-12,
                "{resolution:?}"
            );
            assert!((resolution.speed - 1e-3).abs() < 1e-15);
            assert!((resolution.turn_rate - 1f64.to_radians()).abs() < 1e-15);
        }
        Kind::Realtime => {
            assert_eq!(r.backend(), pb::Backend::Simulator);
            assert_eq!(r.clock(), pb::ClockMode::Realtime);
        }
        Kind::Lockstep => assert_eq!(r.clock(), pb::ClockMode::Lockstep),
    }
    if f.kind != Kind::Arcos {
        assert_eq!(resolution, pb::CommandResolution::default(), "continuous");
    }
    assert_eq!(r.lease_holder, "");
}

async fn auth_codes(f: &Fixture) {
    let mut c = f.client();
    assert_eq!(
        code(
            c.list_robots(authed(pb::ListRobotsRequest::default(), ""))
                .await
        ),
        Code::Unauthenticated
    );
    assert_eq!(
        code(
            c.list_robots(authed(pb::ListRobotsRequest::default(), "wrong-token"))
                .await
        ),
        Code::Unauthenticated
    );
    assert_eq!(code(f.subscribe("").await.map(drop)), Code::Unauthenticated);
    // An observer may watch, not command.
    assert!(f.subscribe(OBSERVER).await.is_ok());
    assert_eq!(
        code(f.acquire(OBSERVER, "screen", 5.0).await),
        Code::PermissionDenied
    );
    assert_eq!(
        code(
            c.stop(authed(
                pb::StopRequest {
                    robot_id: ROBOT.into()
                },
                OBSERVER
            ))
            .await
        ),
        Code::PermissionDenied
    );
    let release = pb::ReleaseLeaseRequest {
        robot_id: ROBOT.into(),
        token: "x".into(),
    };
    assert_eq!(
        code(c.release_lease(authed(release, OBSERVER)).await),
        Code::PermissionDenied
    );
    assert_eq!(
        code(f.pilot(OBSERVER).await.map(drop)),
        Code::PermissionDenied
    );
    assert_eq!(code(f.pilot("").await.map(drop)), Code::Unauthenticated);
}

async fn lease_rules(f: &Fixture) {
    let mut c = f.client();
    // Argument and id errors.
    let bad = f.acquire(PILOT, "alice", -1.0).await.unwrap_err();
    assert_eq!(bad.code(), Code::InvalidArgument);
    assert!(bad.message().contains("ttl"), "{bad:?}");
    assert_eq!(
        f.acquire(PILOT, "", 5.0).await.unwrap_err().code(),
        Code::InvalidArgument
    );
    let request = authed(
        pb::AcquireLeaseRequest {
            robot_id: "nobody".into(),
            holder: "alice".into(),
            ttl: 5.0,
        },
        PILOT,
    );
    assert_eq!(
        c.acquire_lease(request).await.unwrap_err().code(),
        Code::NotFound
    );

    let lease = f.acquire(PILOT, "alice", 0.0).await.unwrap();
    assert_eq!(lease.holder, "alice");
    assert!((lease.ttl - 5.0).abs() < 1e-9, "default ttl");
    assert!(!lease.token.is_empty());
    let robots = c
        .list_robots(authed(pb::ListRobotsRequest::default(), PILOT))
        .await
        .unwrap()
        .into_inner()
        .robots;
    assert_eq!(robots[0].lease_holder, "alice");

    // One pilot at a time: the refusal names the holder.
    let taken = f.acquire(PILOT2, "bob", 5.0).await.unwrap_err();
    assert_eq!(taken.code(), Code::FailedPrecondition);
    assert!(taken.message().contains("alice"), "{taken:?}");

    // A command with a token that is not the lease's.
    let mut bob = f.pilot(PILOT2).await.unwrap();
    let refused = bob
        .send("not-the-token", twist(0.1, 0.0, 0.1))
        .await
        .unwrap_err();
    assert_eq!(refused.code(), Code::FailedPrecondition);
    assert!(refused.message().contains("alice"), "{refused:?}");

    // Release needs the token; then the robot is free and stopped.
    let release = |token: &str| pb::ReleaseLeaseRequest {
        robot_id: ROBOT.into(),
        token: token.into(),
    };
    let wrong = c
        .release_lease(authed(release("nope"), PILOT))
        .await
        .unwrap_err();
    assert_eq!(wrong.code(), Code::FailedPrecondition);
    let mut states = f.subscribe(OBSERVER).await.unwrap();
    c.release_lease(authed(release(&lease.token), PILOT))
        .await
        .unwrap();
    let freed = next_matching(&mut states, |m| {
        health(m).lease_holder.is_empty() && health(m).message.contains("released")
    })
    .await
    .expect("the release shows in the state stream");
    assert!(health(&freed).message.contains("stopped"));
    let again = c
        .release_lease(authed(release(&lease.token), PILOT))
        .await
        .unwrap_err();
    assert_eq!(again.code(), Code::FailedPrecondition);

    // A lease lapses after its ttl without commands, stopping the robot; then it is free.
    let short = f.acquire(PILOT2, "bob", 0.3).await.unwrap();
    let mut bob = f.pilot(PILOT2).await.unwrap();
    bob.send(&short.token, twist(0.05, 0.0, 0.1)).await.unwrap();
    next_matching(&mut states, |m| health(m).message.contains("expired"))
        .await
        .expect("expiry is reported");
    let mut bob2 = f.pilot(PILOT2).await.unwrap();
    let lapsed = bob2
        .send(&short.token, twist(0.05, 0.0, 0.1))
        .await
        .unwrap_err();
    assert_eq!(lapsed.code(), Code::FailedPrecondition);
    let next = f.acquire(PILOT, "alice", 5.0).await.unwrap();
    c.release_lease(authed(release(&next.token), PILOT))
        .await
        .unwrap();
}

async fn commands_move_the_robot_and_renew_the_lease(f: &Fixture) {
    let lease = f.acquire(PILOT, "alice", 1.0).await.unwrap();
    let mut states = f.subscribe(OBSERVER).await.unwrap();
    let mut pilot = f.pilot(PILOT).await.unwrap();
    let mut last_t = f64::NEG_INFINITY;
    // 2 s of commands at 10 Hz: longer than the ttl, so the commands must renew it.
    for k in 0..20 {
        let reply = pilot
            .send(&lease.token, twist(0.2, 0.0, 0.1))
            .await
            .unwrap_or_else(|s| panic!("command {k}: {s:?}"));
        let state = reply.state.expect("a state");
        assert_eq!(state.robot_id, ROBOT);
        assert!(
            state.t >= last_t,
            "time goes forward: {} then {}",
            last_t,
            state.t
        );
        if f.kind == Kind::Lockstep {
            // Each reply is the state at the end of its hold.
            assert!(
                (state.t - 0.1 * (k + 1) as f64).abs() < 0.02,
                "command {k}: t = {}",
                state.t
            );
        }
        last_t = state.t;
        assert!(!reply.health.expect("health").watchdog_stopped);
        if f.kind != Kind::Lockstep {
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }
    // The robot moved forward, and the state stream saw it.
    let moved = next_matching(&mut states, |m| {
        m.state
            .as_ref()
            .is_some_and(|s| s.pose.as_ref().unwrap().x > 0.05)
    })
    .await;
    assert!(moved.is_some(), "the state stream shows the robot moving");
    if f.kind == Kind::Arcos {
        let (l, r) = f.emulator().commanded_wheel_speeds_mm_s();
        assert!(l.abs() < 1e-9 || (l - 200.0).abs() < 25.0, "{l} {r}");
        assert!(
            f.emulator().violations().is_empty(),
            "{:?}",
            f.emulator().violations()
        );
    }
    // Bad commands: named field; and the stream ends with the error.
    let mut other = f.pilot(PILOT).await.unwrap();
    let bad = other
        .send(&lease.token, twist(f64::NAN, 0.0, 0.1))
        .await
        .unwrap_err();
    assert_eq!(bad.code(), Code::InvalidArgument);
    assert!(bad.message().contains("command.twist.v"), "{bad:?}");
    let mut other = f.pilot(PILOT).await.unwrap();
    let bad = other
        .send(&lease.token, twist(0.1, 0.0, 0.0))
        .await
        .unwrap_err();
    assert!(bad.message().contains("command.hold"), "{bad:?}");
    if f.kind == Kind::Arcos {
        let mut other = f.pilot(PILOT).await.unwrap();
        let torques = common::MotionCommand {
            command: Some(common::motion_command::Command::WheelTorques(
                common::WheelPair {
                    left: 0.1,
                    right: 0.1,
                },
            )),
            hold: 0.1,
        };
        let refused = other.send(&lease.token, torques).await.unwrap_err();
        assert_eq!(refused.code(), Code::FailedPrecondition, "{refused:?}");
    }
    drop(pilot);
}

/// Issue #22, "limits at the door": a command beyond the robot's limits (AmigoBot: 0.5 m/s,
/// 0.87 rad/s, 10 rad/s per wheel) is cut down before it reaches the backend, the reply
/// says so, and the next command within them clears it. The same on every backend.
async fn commands_beyond_the_limits_are_cut_down(f: &Fixture) {
    let lease = f.acquire(PILOT, "alice", 5.0).await.unwrap();
    let mut pilot = f.pilot(PILOT).await.unwrap();
    // |v| → 0.5, |ω| → 0.87, then both wheels scaled to 10 rad/s: (0.432, 0.752).
    let (r, b, wmax) = (0.05, 0.09, 10.0);
    let (v_cut, omega_cut) = {
        let (v, w) = (0.5_f64, 0.87_f64);
        let s = wmax / ((v + b * w) / r);
        (v * s, w * s)
    };
    for k in 0..5 {
        let reply = pilot
            .send(&lease.token, twist(1.0, 3.0, 0.1))
            .await
            .unwrap_or_else(|s| panic!("command {k}: {s:?}"));
        assert!(reply.health.expect("health").command_limited, "command {k}");
        if f.kind != Kind::Lockstep {
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }
    if f.kind == Kind::Arcos {
        // What the robot was told: VEL and RVEL within the limits (1 mm/s and 1 °/s steps).
        let commands = f.emulator().commands();
        let vel: Vec<i32> = commands
            .iter()
            .filter(|c| c.id == 11)
            .filter_map(|c| c.int_arg)
            .collect();
        let rvel: Vec<i32> = commands
            .iter()
            .filter(|c| c.id == 21)
            .filter_map(|c| c.int_arg)
            .collect();
        assert!(!vel.is_empty() && !rvel.is_empty(), "{commands:?}");
        for mm_s in vel {
            assert!(
                f64::from(mm_s.abs()) <= v_cut * 1e3 + 1.0,
                "VEL {mm_s} mm/s"
            );
        }
        for deg_s in rvel {
            assert!(
                f64::from(deg_s.abs()) <= omega_cut.to_degrees() + 1.0,
                "RVEL {deg_s} °/s"
            );
        }
        assert!(
            f.emulator().violations().is_empty(),
            "{:?}",
            f.emulator().violations()
        );
    } else {
        // The simulator executes what it was sent: the measured twist stays within it.
        let reply = pilot
            .send(&lease.token, twist(1.0, 3.0, 0.5))
            .await
            .unwrap();
        let state = reply.state.expect("a state");
        if f.kind == Kind::Lockstep {
            assert!(state.v <= v_cut + 1e-3, "v = {}", state.v);
            assert!(state.omega <= omega_cut + 1e-3, "ω = {}", state.omega);
        }
    }
    let within = pilot
        .send(&lease.token, twist(0.1, 0.1, 0.1))
        .await
        .unwrap();
    assert!(!within.health.expect("health").command_limited);
}

async fn watchdog_stops_a_silent_pilot(f: &Fixture) {
    let lease = f.acquire(PILOT, "alice", 30.0).await.unwrap();
    let mut states = f.subscribe(OBSERVER).await.unwrap();
    let mut pilot = f.pilot(PILOT).await.unwrap();
    let mut last = Instant::now();
    for k in 0..3 {
        if k > 0 && f.kind != Kind::Lockstep {
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        last = Instant::now();
        pilot
            .send(&lease.token, twist(0.1, 0.0, 0.1))
            .await
            .unwrap();
    }
    if f.kind == Kind::Lockstep {
        // Lock-step: wall time between commands is no reason to stop (the robot's time
        // does not advance); the next command carries on.
        tokio::time::sleep(Duration::from_secs(1)).await;
        let reply = pilot
            .send(&lease.token, twist(0.1, 0.0, 0.1))
            .await
            .unwrap();
        assert!(!reply.health.unwrap().watchdog_stopped);
    } else {
        let stopped = next_matching(&mut states, |m| health(m).watchdog_stopped)
            .await
            .expect("the watchdog fires");
        let after = last.elapsed();
        assert!(
            after >= Duration::from_millis(250),
            "not before the watchdog time: {after:?}"
        );
        assert!(
            health(&stopped).message.contains("watchdog"),
            "{:?}",
            health(&stopped)
        );
        // The next command clears it.
        let reply = pilot
            .send(&lease.token, twist(0.1, 0.0, 0.1))
            .await
            .unwrap();
        assert!(!reply.health.unwrap().watchdog_stopped);
    }
    // Ending the stream stops the robot, in every clock mode (not the watchdog: the
    // stop's message names the stream).
    drop(pilot);
    stopped_by_the_streams_end(f, &mut states, "Control stream").await;
    let release = pb::ReleaseLeaseRequest {
        robot_id: ROBOT.into(),
        token: lease.token,
    };
    f.client()
        .release_lease(authed(release, PILOT))
        .await
        .unwrap();
}

/// The updates of a ControlFleet stream, one at a time.
struct FleetReader {
    stream: Streaming<pb::ControlFleetResponse>,
    pending: std::collections::VecDeque<pb::FleetUpdate>,
}

impl FleetReader {
    /// The next update that satisfies `pred` (those before it are skipped), within WAIT.
    async fn next(&mut self, pred: impl Fn(&pb::FleetUpdate) -> bool) -> pb::FleetUpdate {
        tokio::time::timeout(WAIT, async {
            loop {
                while let Some(u) = self.pending.pop_front() {
                    if pred(&u) {
                        return u;
                    }
                }
                let message = self
                    .stream
                    .message()
                    .await
                    .expect("no error")
                    .expect("open");
                assert!(!message.updates.is_empty(), "no empty messages");
                self.pending.extend(message.updates);
            }
        })
        .await
        .expect("the update in time")
    }
}

/// ControlFleet: many robots' states and commands on one stream. Subscribing gives the
/// current state then the frames; commands move a real-time robot and renew its lease;
/// refusals come back as per-robot errors naming the field without ending the stream;
/// `end_control` and the stream's end stop the robot; a lock-step robot is refused.
async fn fleet_stream(f: &Fixture) {
    let (tx, rx) = mpsc::channel::<pb::ControlFleetRequest>(16);
    let observer = f
        .client()
        .control_fleet(authed(ReceiverStream::new(mpsc::channel(1).1), OBSERVER))
        .await
        .unwrap_err();
    assert_eq!(observer.code(), Code::PermissionDenied, "{observer:?}");
    let mut fleet = FleetReader {
        stream: f
            .client()
            .control_fleet(authed(ReceiverStream::new(rx), PILOT))
            .await
            .unwrap()
            .into_inner(),
        pending: Default::default(),
    };
    let send = |request: pb::ControlFleetRequest| {
        let tx = tx.clone();
        async move { tx.send(request).await.expect("open") }
    };
    send(pb::ControlFleetRequest {
        subscribe: vec![ROBOT.into(), "nobody".into(), String::new()],
        ..Default::default()
    })
    .await;
    let mut errors = Vec::new();
    let mut first = None;
    while errors.len() < 2 || first.is_none() {
        let u = fleet.next(|_| true).await;
        match &u.error {
            Some(e) => errors.push((u.robot_id.clone(), e.clone())),
            None => {
                assert_eq!(u.robot_id, ROBOT);
                first.get_or_insert(u);
            }
        }
    }
    errors.sort_by(|a, b| a.0.cmp(&b.0));
    assert_eq!(errors[0].1.code, Code::InvalidArgument as i32, "{errors:?}");
    assert!(errors[0].1.message.contains("subscribe[2]"), "{errors:?}");
    assert_eq!(errors[1].0, "nobody");
    assert_eq!(errors[1].1.code, Code::NotFound as i32, "{errors:?}");
    assert!(first.unwrap().health.is_some());

    let lease = f.acquire(PILOT, "alice", 1.0).await.unwrap();
    let command = |c: common::MotionCommand| pb::ControlRequest {
        robot_id: ROBOT.into(),
        lease: lease.token.clone(),
        command: Some(c),
    };
    if f.kind == Kind::Lockstep {
        send(pb::ControlFleetRequest {
            commands: vec![command(twist(0.2, 0.0, 0.1))],
            ..Default::default()
        })
        .await;
        let refused = fleet.next(|u| u.error.is_some()).await;
        let e = refused.error.unwrap();
        assert_eq!(e.code, Code::FailedPrecondition as i32, "{e:?}");
        assert!(e.message.contains("lock-step"), "{e:?}");
        return;
    }
    // 2 s of commands at 10 Hz, longer than the ttl: the commands renew the lease.
    for _ in 0..20 {
        send(pb::ControlFleetRequest {
            commands: vec![command(twist(0.2, 0.0, 0.1))],
            ..Default::default()
        })
        .await;
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let moved = fleet
        .next(|u| {
            u.state
                .as_ref()
                .is_some_and(|s| s.pose.as_ref().unwrap().x > 0.05)
        })
        .await;
    let h = moved.health.unwrap();
    assert!(!h.watchdog_stopped, "{h:?}");
    assert_eq!(h.lease_holder, "alice", "the commands renewed the lease");
    // A bad command: an error naming the field, the robot stopped, the stream open.
    send(pb::ControlFleetRequest {
        commands: vec![command(twist(0.2, 0.0, 0.1)), command(twist(0.1, 0.0, 0.0))],
        ..Default::default()
    })
    .await;
    let refused = fleet.next(|u| u.error.is_some()).await;
    let e = refused.error.unwrap();
    assert_eq!(e.code, Code::InvalidArgument as i32, "{e:?}");
    assert!(e.message.contains("commands[1].command.hold"), "{e:?}");
    let stopped = fleet
        .next(|u| u.health.as_ref().is_some_and(|h| h.watchdog_stopped))
        .await;
    assert!(
        stopped.health.unwrap().message.contains("ControlFleet"),
        "the refusal ended the robot's control"
    );
    // A wrong lease token: FAILED_PRECONDITION.
    send(pb::ControlFleetRequest {
        commands: vec![pb::ControlRequest {
            lease: "not-the-token".into(),
            ..command(twist(0.1, 0.0, 0.1))
        }],
        ..Default::default()
    })
    .await;
    let e = fleet.next(|u| u.error.is_some()).await.error.unwrap();
    assert_eq!(e.code, Code::FailedPrecondition as i32, "{e:?}");
    // Commanded again, then end_control: stopped at once.
    send(pb::ControlFleetRequest {
        commands: vec![command(twist(0.1, 0.0, 0.1))],
        ..Default::default()
    })
    .await;
    fleet
        .next(|u| u.health.as_ref().is_some_and(|h| !h.watchdog_stopped))
        .await;
    send(pb::ControlFleetRequest {
        end_control: vec![ROBOT.into()],
        ..Default::default()
    })
    .await;
    let stopped = fleet
        .next(|u| u.health.as_ref().is_some_and(|h| h.watchdog_stopped))
        .await;
    // Stopped by the end_control (its message), not by the 0.1 s hold's end or the
    // watchdog, which say so.
    assert!(stopped.health.unwrap().message.contains("end_control"));
    // Commanded again, then the stream ends: stopped at once, seen by an observer.
    send(pb::ControlFleetRequest {
        commands: vec![command(twist(0.1, 0.0, 0.1))],
        ..Default::default()
    })
    .await;
    fleet
        .next(|u| u.health.as_ref().is_some_and(|h| !h.watchdog_stopped))
        .await;
    let mut states = f.subscribe(OBSERVER).await.unwrap();
    drop(tx);
    drop(fleet);
    stopped_by_the_streams_end(f, &mut states, "ControlFleet").await;
}

async fn stop_rpc(f: &Fixture) {
    let mut c = f.client();
    // Always allowed to a pilot, lease or not.
    c.stop(authed(
        pb::StopRequest {
            robot_id: ROBOT.into(),
        },
        PILOT2,
    ))
    .await
    .unwrap();
    let unknown = c
        .stop(authed(
            pb::StopRequest {
                robot_id: "nobody".into(),
            },
            PILOT,
        ))
        .await
        .unwrap_err();
    assert_eq!(unknown.code(), Code::NotFound);
    let empty = c
        .stop(authed(
            pb::StopRequest {
                robot_id: String::new(),
            },
            PILOT,
        ))
        .await
        .unwrap_err();
    assert_eq!(empty.code(), Code::InvalidArgument);
    let unknown = c
        .stream_state(authed(
            pb::StreamStateRequest {
                robot_id: "nobody".into(),
            },
            OBSERVER,
        ))
        .await
        .unwrap_err();
    assert_eq!(unknown.code(), Code::NotFound);
    if f.kind == Kind::Arcos {
        tokio::time::sleep(Duration::from_millis(100)).await;
        assert!(
            f.emulator().commands().iter().any(|c| c.id == 29),
            "STOP reached the robot"
        );
    }
}

fn set_pose_request(robot: &str, x: f64, y: f64, theta: f64) -> pb::SetPoseRequest {
    pb::SetPoseRequest {
        robot_id: robot.into(),
        pose: Some(common::Pose2 { x, y, theta }),
    }
}

/// Issue #22: SetPose places an ARCOS robot in the map (its next states carry the pose,
/// `pose_frame.placed`); a simulated robot's pose is its world's (FAILED_PRECONDITION).
/// Bad input names the field; an observer may not place a robot.
async fn set_pose(f: &Fixture) {
    let mut c = f.client();
    let refused = |r: Result<tonic::Response<pb::SetPoseResponse>, Status>| r.unwrap_err();
    let bad = refused(
        c.set_pose(authed(set_pose_request(ROBOT, f64::NAN, 0.0, 0.0), PILOT))
            .await,
    );
    assert_eq!(bad.code(), Code::InvalidArgument);
    assert!(bad.message().contains("pose.x"), "{bad:?}");
    let bad = refused(
        c.set_pose(authed(
            set_pose_request(ROBOT, 0.0, 0.0, f64::INFINITY),
            PILOT,
        ))
        .await,
    );
    assert!(bad.message().contains("pose.theta"), "{bad:?}");
    let unset = refused(
        c.set_pose(authed(
            pb::SetPoseRequest {
                robot_id: ROBOT.into(),
                pose: None,
            },
            PILOT,
        ))
        .await,
    );
    assert_eq!(unset.code(), Code::InvalidArgument);
    assert!(unset.message().starts_with("pose"), "{unset:?}");
    let unknown = refused(
        c.set_pose(authed(set_pose_request("nobody", 0.0, 0.0, 0.0), PILOT))
            .await,
    );
    assert_eq!(unknown.code(), Code::NotFound);
    let observer = refused(
        c.set_pose(authed(set_pose_request(ROBOT, 0.0, 0.0, 0.0), OBSERVER))
            .await,
    );
    assert_eq!(observer.code(), Code::PermissionDenied);
    let placed = c
        .set_pose(authed(set_pose_request(ROBOT, 2.0, -1.0, 0.5), PILOT))
        .await;
    if f.kind != Kind::Arcos {
        let refused = placed.unwrap_err();
        assert_eq!(refused.code(), Code::FailedPrecondition, "{refused:?}");
        return;
    }
    placed.unwrap();
    let mut states = f.subscribe(OBSERVER).await.unwrap();
    let at = next_matching(&mut states, |m| {
        m.state
            .as_ref()
            .and_then(|s| s.pose_frame)
            .is_some_and(|p| p.placed)
    })
    .await
    .expect("a state placed in the map");
    let pose = at.state.unwrap().pose.unwrap();
    assert!(
        (pose.x - 2.0).abs() < 1e-3
            && (pose.y + 1.0).abs() < 1e-3
            && (pose.theta - 0.5).abs() < 1e-3,
        "{pose:?}"
    );
}

/// The robot's map pose a test expects: placed at `placed` when the emulator's world pose
/// was `w0`, the world's motion since (`w`) composed on it (m, rad).
fn expected_map_pose(
    placed: (f64, f64, f64),
    w0: (f64, f64, f64),
    w: (f64, f64, f64),
) -> (f64, f64, f64) {
    // Motion in the robot's frame at w0 (world in mm).
    let (s0, c0) = w0.2.sin_cos();
    let (dx, dy) = ((w.0 - w0.0) / 1000.0, (w.1 - w0.1) / 1000.0);
    let local = (c0 * dx + s0 * dy, -s0 * dx + c0 * dy, w.2 - w0.2);
    let (s, c) = placed.2.sin_cos();
    (
        placed.0 + c * local.0 - s * local.1,
        placed.1 + s * local.0 + c * local.1,
        placed.2 + local.2,
    )
}

/// The robot's latest state once it has been still for a few SIPs.
async fn settled(states: &mut Streaming<pb::StreamStateResponse>) -> common::RobotState {
    let mut still = 0;
    loop {
        let m = tokio::time::timeout(WAIT, states.message())
            .await
            .expect("a state within the wait")
            .unwrap()
            .expect("the stream goes on");
        let Some(state) = m.state else { continue };
        still = if state.v == 0.0 && state.omega == 0.0 {
            still + 1
        } else {
            0
        };
        if still >= 3 {
            return state;
        }
    }
}

/// Issue #22 item 4: the AmigoBot's sonars in the robot's state, each where it sits on the
/// robot (ARIA's amigo-sh ring), its range in metres with its own time (a SIP carries
/// only some of them).
#[tokio::test]
async fn arcos_sonars_are_in_the_state() {
    let options = EmulatorOptions {
        sonars: vec![(0, 800), (2, 1500), (3, 1510), (7, 5000)],
        ..EmulatorOptions::default()
    };
    let f = Fixture::start_arcos(options).await;
    let mut states = f.subscribe(OBSERVER).await.unwrap();
    let all = next_matching(&mut states, |m| {
        m.state.as_ref().is_some_and(|s| s.ranges.len() == 4)
    })
    .await
    .unwrap_or_else(|| {
        panic!(
            "four sonars never reported; stderr:\n{}",
            f.gateway.stderr()
        )
    });
    let ranges = all.state.unwrap().ranges;
    let by = |n: u32| ranges.iter().find(|r| r.sensor == n).unwrap();
    let (left, front, back) = (by(0), by(2), by(7));
    assert_eq!(
        (left.range, front.range, by(3).range, back.range),
        (0.8, 1.5, 1.51, 5.0)
    );
    let at = |r: &common::RangeReading| r.position.map(|p| (p.x, p.y)).unwrap();
    assert_eq!(at(left), (0.070, 0.100));
    assert_eq!(at(front), (0.144, 0.030));
    assert_eq!(at(back), (-0.146, 0.058));
    assert!((left.angle - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    assert!((back.angle - 145f64.to_radians()).abs() < 1e-12);
    assert!(ranges.iter().all(|r| r.max_range == 5.0 && r.t > 0.0));
    // The SIPs carry half the sonars each: the readings have their own times.
    assert_ne!(left.t, front.t, "{ranges:?}");
}

/// Twists for 0.8 s, one every 0.1 s held 0.3 s (the robot then stops by itself).
async fn drive(pilot: &mut Pilot, lease: &str, v: f64, omega: f64) {
    for _ in 0..8 {
        pilot.send(lease, twist(v, omega, 0.3)).await.unwrap();
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Issue #22's number: after a link cut and a reconnect (the firmware's odometry restarts
/// at zero), the map-frame pose continues within 0.01 m of where the robot is.
#[tokio::test]
async fn arcos_map_pose_continues_across_a_reconnect() {
    let f = Fixture::start(Kind::Arcos).await;
    let mut c = f.client();
    let placed = (2.0, -1.0, 0.5);
    let w0 = f.emulator().world_pose();
    c.set_pose(authed(
        set_pose_request(ROBOT, placed.0, placed.1, placed.2),
        PILOT,
    ))
    .await
    .unwrap();
    let lease = f.acquire(PILOT, "alice", 60.0).await.unwrap();
    let mut states = f.subscribe(OBSERVER).await.unwrap();
    let mut pilot = f.pilot(PILOT).await.unwrap();
    drive(&mut pilot, &lease.token, 0.2, 0.4).await;
    let before = settled(&mut states).await;
    let check = |state: &common::RobotState, what: &str| {
        let want = expected_map_pose(placed, w0, f.emulator().world_pose());
        let p = state.pose.unwrap();
        let off = (p.x - want.0).hypot(p.y - want.1);
        eprintln!(
            "{what}: map pose ({:.4}, {:.4}, {:.4}), the robot at ({:.4}, {:.4}, {:.4}): {off:.4} m off",
            p.x, p.y, p.theta, want.0, want.1, want.2
        );
        assert!(off < 0.01, "{what}: {off} m from where the robot is");
        let turn = (p.theta - want.2 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        assert!(turn.abs() < 0.01, "{what}: heading {turn} rad off");
    };
    check(&before, "driven");
    assert!(before.pose_frame.unwrap().placed);
    assert_eq!(before.pose_frame.unwrap().reconnects, 0);
    drop(pilot);
    // The link drops; the next connection's odometry starts at zero.
    f.emulator().drop_connection();
    next_matching(&mut states, |m| {
        health(m).link() == pb::LinkStatus::Unavailable
    })
    .await
    .expect("the link loss is seen");
    next_matching(&mut states, |m| {
        health(m).link() == pb::LinkStatus::Connected
    })
    .await
    .expect("the gateway reconnects");
    assert_eq!(f.emulator().connections(), 2);
    let after = settled(&mut states).await;
    check(&after, "reconnected");
    assert_eq!(
        after.pose_frame.unwrap().reconnects,
        1,
        "dead-reckoned across one reconnect"
    );
    let mut pilot = f.pilot(PILOT).await.unwrap();
    drive(&mut pilot, &lease.token, 0.15, -0.5).await;
    check(&settled(&mut states).await, "driven after the reconnect");
}

/// Kills the backend: UNAVAILABLE in the state stream and on commands; a new backend at
/// the same address: the gateway reconnects and commands work again.
async fn survives_a_backend_restart(mut f: Fixture) {
    let lease = f.acquire(PILOT, "alice", 60.0).await.unwrap();
    let mut pilot = f.pilot(PILOT).await.unwrap();
    pilot
        .send(&lease.token, twist(0.1, 0.0, 0.1))
        .await
        .unwrap();
    let mut states = f.subscribe(OBSERVER).await.unwrap();
    let started = Instant::now();
    match f.peer.take().unwrap() {
        Peer::Simulator(simulator) => drop(simulator), // SIGKILL: connections reset
        Peer::Restarted(child) => drop(child),
        Peer::Arcos(emulator) => {
            emulator.set_refuse(true);
            emulator.drop_connection();
            f.peer = Some(Peer::Arcos(emulator));
        }
    }
    let down = next_matching(&mut states, |m| {
        health(m).link() == pb::LinkStatus::Unavailable
    })
    .await
    .expect("the state stream says UNAVAILABLE");
    eprintln!(
        "{:?}: link loss seen after {:?}: {}",
        f.kind,
        started.elapsed(),
        health(&down).message
    );
    let failed = pilot
        .send(&lease.token, twist(0.1, 0.0, 0.1))
        .await
        .unwrap_err();
    assert_eq!(failed.code(), Code::Unavailable, "{failed:?}");

    let restarted = Instant::now();
    match f.kind {
        Kind::Arcos => f.emulator().set_refuse(false),
        _ => {
            f.peer = Some(Peer::Restarted(
                start_simulator_at(&f.backend_address).await,
            ))
        }
    }
    next_matching(&mut states, |m| {
        health(m).link() == pb::LinkStatus::Connected
    })
    .await
    .unwrap_or_else(|| panic!("no reconnect; gateway stderr:\n{}", f.gateway.stderr()));
    eprintln!(
        "{:?}: reconnected {:?} after the backend came back",
        f.kind,
        restarted.elapsed()
    );
    let mut pilot = f.pilot(PILOT).await.unwrap();
    let reply = pilot
        .send(&lease.token, twist(0.1, 0.0, 0.1))
        .await
        .expect("commands work again");
    assert!(reply.state.is_some());
}

/// A simulator bound to a given address (the harness's always picks a free port), killed
/// on drop.
async fn start_simulator_at(address: &str) -> tokio::process::Child {
    use tokio::io::AsyncBufReadExt;
    // The old process's port may take a moment to free.
    for _ in 0..50 {
        if std::net::TcpListener::bind(address).is_ok() {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let mut child = tokio::process::Command::new(binary("rumbo-simulator"))
        .args(["--listen", address])
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .kill_on_drop(true)
        .spawn()
        .expect("spawn rumbo-simulator");
    let mut lines = tokio::io::BufReader::new(child.stdout.take().unwrap()).lines();
    let line = tokio::time::timeout(WAIT, lines.next_line())
        .await
        .expect("simulator start")
        .unwrap();
    assert!(
        line.is_some_and(|l| l.starts_with("listening on")),
        "the simulator did not start at {address}"
    );
    tokio::spawn(async move { while let Ok(Some(_)) = lines.next_line().await {} });
    child
}

// ---------------------------------------------------------------------------------------
// Measurements (printed; asserted only loosely).

async fn watchdog_timing_report(f: &Fixture) {
    let lease = f.acquire(PILOT, "alice", 60.0).await.unwrap();
    let mut after_last = Vec::new();
    let mut after_disconnect = Vec::new();
    // Holds of 1 s, so that the watchdog (0.3 s), not the end of the hold, stops the robot.
    for _ in 0..20 {
        let mut pilot = f.pilot(PILOT).await.unwrap();
        let sent = Instant::now();
        pilot
            .send(&lease.token, twist(0.05, 0.0, 1.0))
            .await
            .unwrap();
        let mut states = f.subscribe(OBSERVER).await.unwrap();
        next_matching(&mut states, |m| health(m).watchdog_stopped)
            .await
            .expect("watchdog");
        after_last.push(sent.elapsed());
        pilot
            .send(&lease.token, twist(0.05, 0.0, 1.0))
            .await
            .unwrap();
        let mut states = f.subscribe(OBSERVER).await.unwrap();
        let dropped = Instant::now();
        drop(pilot);
        next_matching(&mut states, |m| health(m).watchdog_stopped)
            .await
            .expect("disconnect stop");
        after_disconnect.push(dropped.elapsed());
    }
    report(
        f.kind,
        "last command -> stop seen by a subscriber",
        &mut after_last,
    );
    report(
        f.kind,
        "disconnect -> stop seen by a subscriber",
        &mut after_disconnect,
    );
    if f.kind == Kind::Arcos {
        // At the robot: from the last motion command to the STOP that follows it.
        let commands = f.emulator().commands();
        let (mut watchdog, mut disconnect) = (Vec::new(), Vec::new());
        let mut last_motion = None;
        for c in &commands {
            match c.id {
                11 | 21 | 32 => last_motion = Some(c.at),
                29 => {
                    if let Some(m) = last_motion.take() {
                        let d = c.at - m;
                        if d > Duration::from_millis(150) {
                            watchdog.push(d)
                        } else {
                            disconnect.push(d)
                        }
                    }
                }
                _ => {}
            }
        }
        report(
            f.kind,
            "last command -> STOP at the robot (watchdog)",
            &mut watchdog,
        );
        report(
            f.kind,
            "last command -> STOP at the robot (disconnect right after a command)",
            &mut disconnect,
        );
    }
    // Every round stopped (both `expect`s above); the watchdog never before its 0.3 s
    // (less 50 ms of tick granularity, as in `watchdog_stops_a_silent_pilot`).
    assert_eq!((after_last.len(), after_disconnect.len()), (20, 20));
    assert!(
        after_last.iter().all(|d| *d >= Duration::from_millis(250)),
        "{after_last:?}"
    );
}

fn report(kind: Kind, what: &str, samples: &mut [Duration]) {
    samples.sort();
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let n = samples.len();
    if n == 0 {
        eprintln!("{kind:?}: {what}: no samples");
        return;
    }
    let mean = samples.iter().map(|d| ms(*d)).sum::<f64>() / n as f64;
    eprintln!(
        "{kind:?}: {what} over {n}: min {:.1} ms, median {:.1} ms, mean {mean:.1} ms, max {:.1} ms",
        ms(samples[0]),
        ms(samples[n / 2]),
        ms(samples[n - 1])
    );
}

/// State-stream latency: the same observation through the simulator's own Connect stream
/// and through the gateway's StreamState, arrival-time difference.
async fn state_latency_report(f: &Fixture) {
    let Some(Peer::Simulator(simulator)) = &f.peer else {
        return;
    };
    let mut sim_client =
        sim::simulator_service_client::SimulatorServiceClient::new(simulator.channel());
    let (tx, rx) = mpsc::channel(4);
    tx.send(sim::ConnectRequest {
        robot_id: ROBOT.into(),
        command: None,
        include_truth: false,
    })
    .await
    .unwrap();
    let mut direct = sim_client
        .connect(ReceiverStream::new(rx))
        .await
        .unwrap()
        .into_inner();
    let mut through = f.subscribe(OBSERVER).await.unwrap();
    let collect_direct = tokio::spawn(async move {
        let mut seen = std::collections::HashMap::new();
        let end = Instant::now() + Duration::from_secs(2);
        while Instant::now() < end {
            match tokio::time::timeout(Duration::from_millis(500), direct.message()).await {
                Ok(Ok(Some(m))) => {
                    let o = m.observation.unwrap();
                    if o.source() == common::PoseSource::Mocap {
                        seen.insert(o.t.to_bits(), Instant::now());
                    }
                }
                _ => break,
            }
        }
        drop(tx);
        seen
    });
    let mut via = std::collections::HashMap::new();
    let end = Instant::now() + Duration::from_secs(2);
    while Instant::now() < end {
        if let Ok(Ok(Some(m))) =
            tokio::time::timeout(Duration::from_millis(500), through.message()).await
            && let Some(s) = m.state
        {
            via.insert(s.t.to_bits(), Instant::now());
        }
    }
    let direct = collect_direct.await.unwrap();
    let mut lat: Vec<Duration> = via
        .iter()
        .filter_map(|(t, at)| direct.get(t).map(|d| at.saturating_duration_since(*d)))
        .collect();
    report(
        f.kind,
        "state latency, simulator -> gateway subscriber (beyond a direct subscriber)",
        &mut lat,
    );
    assert!(lat.len() > 50, "matched {} frames", lat.len());
}

macro_rules! suite {
    ($module:ident, $kind:expr) => {
        mod $module {
            use super::*;

            #[tokio::test]
            async fn lists_the_robot() {
                super::lists_the_robot(&Fixture::start($kind).await).await;
            }
            #[tokio::test]
            async fn auth_codes() {
                super::auth_codes(&Fixture::start($kind).await).await;
            }
            #[tokio::test]
            async fn lease_rules() {
                super::lease_rules(&Fixture::start($kind).await).await;
            }
            #[tokio::test]
            async fn commands_move_the_robot_and_renew_the_lease() {
                super::commands_move_the_robot_and_renew_the_lease(&Fixture::start($kind).await)
                    .await;
            }
            #[tokio::test]
            async fn commands_beyond_the_limits_are_cut_down() {
                super::commands_beyond_the_limits_are_cut_down(&Fixture::start($kind).await).await;
            }
            #[tokio::test]
            async fn watchdog_stops_a_silent_pilot() {
                super::watchdog_stops_a_silent_pilot(&Fixture::start($kind).await).await;
            }
            #[tokio::test]
            async fn fleet_stream() {
                super::fleet_stream(&Fixture::start($kind).await).await;
            }
            #[tokio::test]
            async fn stop_rpc() {
                super::stop_rpc(&Fixture::start($kind).await).await;
            }
            #[tokio::test]
            async fn set_pose() {
                super::set_pose(&Fixture::start($kind).await).await;
            }
            #[tokio::test]
            async fn survives_a_backend_restart() {
                super::survives_a_backend_restart(Fixture::start($kind).await).await;
            }
        }
    };
}

suite!(simulator_realtime, Kind::Realtime);
suite!(simulator_lockstep, Kind::Lockstep);
suite!(arcos, Kind::Arcos);

/// Issue #18: a lock-step robot whose pose source is the simulator's truth got no pose
/// after the first command (the gateway's commands turned truth off again). Every reply,
/// and the state stream, carries a TRUTH pose.
#[tokio::test]
async fn lockstep_truth_pose_source_gives_truth_poses() {
    let f = Fixture::start_with_pose_source(Kind::Lockstep, "truth").await;
    let lease = f.acquire(PILOT, "alice", 1.0).await.unwrap();
    let mut states = f.subscribe(OBSERVER).await.unwrap();
    let mut pilot = f.pilot(PILOT).await.unwrap();
    for k in 0..10 {
        let reply = pilot
            .send(&lease.token, twist(0.2, 0.0, 0.1))
            .await
            .unwrap_or_else(|s| panic!("command {k}: {s:?}"));
        let state = reply.state.expect("a state");
        assert_eq!(
            state.source,
            common::PoseSource::Truth as i32,
            "command {k}: {state:?}"
        );
        assert!(state.pose.is_some(), "command {k}");
        assert!(
            (state.t - 0.1 * (k + 1) as f64).abs() < 0.02,
            "t = {}",
            state.t
        );
    }
    let moved = next_matching(&mut states, |m| {
        m.state.as_ref().is_some_and(|s| {
            s.source == common::PoseSource::Truth as i32
                && s.pose.as_ref().is_some_and(|p| p.x > 0.1)
        })
    })
    .await;
    assert!(
        moved.is_some(),
        "the state stream shows the truth pose moving"
    );
}

#[tokio::test]
async fn simulator_realtime_timing_report() {
    let f = Fixture::start(Kind::Realtime).await;
    watchdog_timing_report(&f).await;
    state_latency_report(&f).await;
}

#[tokio::test]
async fn arcos_timing_report() {
    watchdog_timing_report(&Fixture::start(Kind::Arcos).await).await;
}

fn code<T: std::fmt::Debug>(result: Result<T, tonic::Status>) -> tonic::Code {
    result.unwrap_err().code()
}

// ---------------------------------------------------------------------------------------
// The service itself, with no robot behind it: health and reflection, every RPC's answer
// without robots, configuration errors (exit 64), SIGTERM with a stream open, deadlines
// and load shedding (the checks every service's contract suite makes).

mod service {
    use pb::robot_gateway_service_server::SERVICE_NAME;
    use rumbo_contract_tests::*;
    use rumbo_proto::gateway::v1 as pb;
    use tonic::transport::Channel;

    const BIN: &str = "rumbo-gateway";

    fn client(
        channel: Channel,
    ) -> pb::robot_gateway_service_client::RobotGatewayServiceClient<Channel> {
        pb::robot_gateway_service_client::RobotGatewayServiceClient::new(channel)
    }

    async fn probe(channel: Channel) -> Result<(), tonic::Status> {
        client(channel)
            .list_robots(pb::ListRobotsRequest::default())
            .await
            .map(drop)
    }

    #[tokio::test]
    async fn health_and_reflection() {
        let server = Server::start(BIN).await;
        assert_serving(&server, SERVICE_NAME).await;
        assert_reflection(
            &server,
            SERVICE_NAME,
            &[
                "ListRobots",
                "AcquireLease",
                "ReleaseLease",
                "StreamState",
                "Control",
                "ControlFleet",
                "Stop",
                "SetPose",
            ],
        )
        .await;
    }

    /// With no configuration the gateway serves no robots (auth off, with a warning): every
    /// robot RPC answers NOT_FOUND or INVALID_ARGUMENT, none UNIMPLEMENTED.
    /// Issue #22: a robot that cannot be reached is told at warn with the reason, once and
    /// then at most every 30 s (not at every retry), and ListRobots shows it unavailable.
    #[tokio::test]
    async fn an_unreachable_robot_is_reported_at_warn_not_at_every_retry() {
        let closed = unreachable_address();
        let server = Server::start_with(
            BIN,
            StartOptions {
                config_toml: Some(format!(
                    "[auth]\nmode = \"off\"\n[gateway]\n{}",
                    super::arcos_robot(&closed.to_string())
                )),
                env: vec![("RUST_LOG".into(), "info".into())],
                ..Default::default()
            },
        )
        .await;
        // Retries back off from 0.1 s: several of them within 2 s.
        tokio::time::sleep(std::time::Duration::from_secs(2)).await;
        let log = server.stderr();
        let warned = log.matches("cannot connect to the robot").count();
        assert_eq!(warned, 1, "{log}");
        assert!(log.contains("refused"), "the reason is told: {log}");
        let robots = client(server.channel())
            .list_robots(pb::ListRobotsRequest::default())
            .await
            .unwrap()
            .into_inner()
            .robots;
        assert_eq!(robots[0].link(), pb::LinkStatus::Unavailable);
    }

    #[tokio::test]
    async fn without_robots_every_rpc_answers() {
        let server = Server::start(BIN).await;
        let mut c = client(server.channel());
        let robots = c
            .list_robots(pb::ListRobotsRequest::default())
            .await
            .unwrap()
            .into_inner()
            .robots;
        assert!(robots.is_empty());
        let nobody = || "nobody".to_owned();
        assert_eq!(
            code(c.stop(pb::StopRequest { robot_id: nobody() }).await),
            tonic::Code::NotFound
        );
        assert_eq!(
            code(c.stop(pb::StopRequest::default()).await),
            tonic::Code::InvalidArgument
        );
        let acquire = pb::AcquireLeaseRequest {
            robot_id: nobody(),
            holder: "me".into(),
            ttl: 1.0,
        };
        assert_eq!(code(c.acquire_lease(acquire).await), tonic::Code::NotFound);
        let release = pb::ReleaseLeaseRequest {
            robot_id: nobody(),
            token: "t".into(),
        };
        assert_eq!(code(c.release_lease(release).await), tonic::Code::NotFound);
        assert_eq!(
            code(
                c.stream_state(pb::StreamStateRequest { robot_id: nobody() })
                    .await
            ),
            tonic::Code::NotFound
        );
        let command = pb::ControlRequest {
            robot_id: nobody(),
            lease: "t".into(),
            command: None,
        };
        let mut replies = c
            .control(tokio_stream::iter([command]))
            .await
            .unwrap()
            .into_inner();
        assert_eq!(
            replies.message().await.unwrap_err().code(),
            tonic::Code::NotFound
        );
        assert!(
            server.stderr().contains("authentication is OFF"),
            "the open door is logged loudly"
        );
    }

    /// Robot settings are validated at start, naming the setting.
    #[tokio::test]
    async fn bad_robot_config_exits_64() {
        let cases = [
            (
                "[[gateway.robots]]\nid = \"a\"\nbackend = \"simulator\"\nwatchdog = -1.0\n[gateway.robots.simulator]\naddress = \"127.0.0.1:1\"\n",
                "gateway.robots[0].watchdog",
            ),
            (
                "[[gateway.robots]]\nid = \"a\"\nbackend = \"warp\"\n",
                "gateway.robots",
            ),
            ("[gateway]\nauth = \"tokens\"\n", "gateway.auth"),
            (
                "[[gateway.tokens]]\nname = \"a\"\nrole = \"pilot\"\ntoken_env = \"RUMBO_NO_SUCH_VARIABLE\"\n",
                "gateway.tokens[0].token_env",
            ),
        ];
        for (config, needle) in cases {
            let (status, stderr) = run_to_exit(BIN, &[], Some(config)).await;
            assert_eq!(status.code(), Some(64), "{config}: {stderr}");
            assert!(
                stderr.contains(needle),
                "{config}: stderr does not name {needle}: {stderr}"
            );
        }
    }

    #[tokio::test]
    async fn sigterm_exits_zero_with_a_stream_open() {
        assert_sigterm_with_open_stream(BIN).await;
    }

    #[tokio::test]
    async fn bad_config_exits_64() {
        assert_bad_config_exits_64(BIN, "gateway").await;
    }

    #[tokio::test]
    async fn deadlines_are_enforced() {
        assert_deadlines(BIN).await;
    }

    #[tokio::test]
    async fn load_is_shed() {
        assert_load_shed(BIN, probe).await;
    }

    fn code<T: std::fmt::Debug>(result: Result<T, tonic::Status>) -> tonic::Code {
        result.unwrap_err().code()
    }
}
