//! Contract tests of `rumbo-controller`, through the real binary.

use pb::controller_service_server::SERVICE_NAME;
use rumbo_contract_tests::*;
use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as pb;
use tonic::transport::Channel;

const BIN: &str = "rumbo-controller";

fn client(channel: Channel) -> pb::controller_service_client::ControllerServiceClient<Channel> {
    pb::controller_service_client::ControllerServiceClient::new(channel)
}

async fn probe(channel: Channel) -> Result<(), tonic::Status> {
    client(channel)
        .step(pb::StepRequest::default())
        .await
        .map(drop)
}

#[tokio::test]
async fn health_and_reflection() {
    let server = Server::start(BIN).await;
    assert_serving(&server, SERVICE_NAME).await;
    assert_reflection(&server, SERVICE_NAME, &["Follow", "Step"]).await;
}

/// `server.realtime_priority`: where the process may use real-time priorities (root, as in
/// CI) every thread of the service runs under SCHED_FIFO at that priority (read from
/// /proc, policy field 41 and rt_priority field 40 of each thread's stat); elsewhere the
/// service refuses to start, exit 64 naming the setting.
#[tokio::test]
#[allow(unsafe_code)]
async fn realtime_priority_puts_every_thread_under_fifo() {
    let toml = "[server]\nrealtime_priority = 11\n";
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        let (status, stderr) = run_to_exit(BIN, &[], Some(toml)).await;
        assert_eq!(status.code(), Some(64), "{stderr}");
        assert!(stderr.contains("server.realtime_priority"), "{stderr}");
        return;
    }
    let server = Server::start_with(
        BIN,
        StartOptions {
            config_toml: Some(toml.into()),
            ..Default::default()
        },
    )
    .await;
    let pid = server.pid().expect("running");
    let mut threads = 0;
    for task in std::fs::read_dir(format!("/proc/{pid}/task")).unwrap() {
        let stat = std::fs::read_to_string(task.unwrap().path().join("stat")).unwrap();
        let fields: Vec<&str> = stat[stat.rfind(')').unwrap() + 2..]
            .split_whitespace()
            .collect();
        // Fields 40 and 41 of the line are the 38th and 39th after the command name.
        let (rt_priority, policy) = (fields[37], fields[38]);
        assert_eq!(
            (policy, rt_priority),
            ("1", "11"),
            "SCHED_FIFO 11 on {stat}"
        );
        threads += 1;
    }
    assert!(
        threads >= 2,
        "the runtime's workers are there too ({threads})"
    );
}

#[path = "e2e_stack.rs"]
mod stack;

use rumbo_proto::gateway::v1 as gw;
use rumbo_proto::simulator::v1 as sim;
use stack::{Stack, authed, finish, line, robot};
use std::time::Duration;

/// Follow without a gateway: checked at the edge first (INVALID_ARGUMENT naming the
/// field), then UNAVAILABLE (the gateway is unreachable), never UNIMPLEMENTED.
#[tokio::test]
async fn follow_validates_then_needs_the_gateway() {
    let server = Server::start_with(
        BIN,
        StartOptions {
            // Nothing listens on port 1.
            config_toml: Some("[controller]\ngateway_address = \"127.0.0.1:1\"\n".into()),
            ..Default::default()
        },
    )
    .await;
    let mut c = client(server.channel());
    let status = c.follow(pb::FollowRequest::default()).await.unwrap_err();
    assert_eq!(status.code(), tonic::Code::InvalidArgument, "{status:?}");
    assert!(status.message().starts_with("robot_id"), "{status:?}");
    let ok = pb::FollowRequest {
        robot_id: "amigo".into(),
        trajectory: Some(line(0.2, 2.0)),
        ..Default::default()
    };
    let status = c.follow(ok).await.unwrap_err();
    assert_eq!(status.code(), tonic::Code::Unavailable, "{status:?}");
}

/// Reads a Follow stream to its result: every feedback message (the last one's with the
/// result too) and the result.
async fn collect(
    stream: &mut tonic::Streaming<pb::FollowResponse>,
) -> (Vec<pb::FollowFeedback>, pb::FollowResult) {
    let mut steps = Vec::new();
    loop {
        let message = tokio::time::timeout(Duration::from_secs(120), stream.message())
            .await
            .expect("the Follow stream stalled")
            .expect("the Follow stream failed")
            .expect("the Follow stream ended without a result");
        steps.extend(message.feedback);
        if let Some(result) = message.result {
            return (steps, result);
        }
    }
}

fn follow_request(robot_id: &str, trajectory: common::Trajectory) -> pb::FollowRequest {
    pb::FollowRequest {
        robot_id: robot_id.into(),
        trajectory: Some(trajectory),
        controller: None,
        rate_hz: 10.0,
        ..Default::default()
    }
}

/// A short lock-step line, tracked by rumbo's default pilot to arrival: the feedback
/// streams every step, the result carries the metrics, and the robot is left at rest at
/// the line's end (simulator ground truth) with its lease free.
#[tokio::test]
async fn follow_arrives_on_a_short_lockstep_trajectory() {
    let stack = Stack::start(&[robot("amigo", sim::Clock::Lockstep, (0.0, 0.0, 0.0))]).await;
    let mut stream = stack
        .controller()
        .follow(follow_request("amigo", line(0.2, 4.0)))
        .await
        .expect("Follow")
        .into_inner();
    let (steps, result) = collect(&mut stream).await;
    let feedback = steps.len();
    assert_eq!(result.status(), pb::FollowStatus::Arrived, "{result:?}");
    let m = result.metrics.expect("metrics");
    assert!(
        feedback >= 40,
        "{feedback} feedback messages for 4 s at 10 Hz"
    );
    assert!(m.steps >= 40 && m.steps as usize <= feedback, "{m:?}");
    assert!(m.duration >= 4.0, "{m:?}");
    assert!(m.max_position_error < 0.05, "{m:?}");
    // The metrics are those of the feedback: every step's position error from the first
    // observation's time t0 to the trajectory's end (metrics_from 0, duration 4 s), the
    // window of rumbo_pilot::follow::Tracker::cycle.
    let t0 = steps[0].t;
    let window: Vec<f64> = steps
        .iter()
        .filter(|f| f.t - t0 >= -1e-9 && f.t - t0 <= 4.0 + 1e-9)
        .map(|f| {
            f.error
                .as_ref()
                .expect("feedback carries its error")
                .position
        })
        .collect();
    assert!(window.len() >= 40, "{} steps in the window", window.len());
    let n = window.len() as f64;
    let max = window.iter().copied().fold(0.0, f64::max);
    let rms = (window.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
    let mean = window.iter().sum::<f64>() / n;
    let close =
        |reported: f64, computed: f64| (reported - computed).abs() <= 1e-12 * computed.max(1e-3);
    assert!(
        close(m.max_position_error, max),
        "max {max} from the feedback: {m:?}"
    );
    assert!(
        close(m.rms_position_error, rms),
        "rms {rms} from the feedback: {m:?}"
    );
    assert!(
        close(m.mean_distance, mean),
        "mean {mean} from the feedback: {m:?}"
    );
    assert!(rms > 0.0 && rms < max, "rms {rms}, max {max}");
    let truth = stack.truth("amigo").await;
    let pose = truth.pose.unwrap();
    assert!(
        (pose.x - 0.8).abs() < 0.06 && pose.y.abs() < 0.06,
        "{pose:?}"
    );
    assert!(truth.v.abs() < 0.02, "the robot was left moving: {truth:?}");
    // The lease is free again.
    let robots = stack
        .gateway()
        .list_robots(authed(gw::ListRobotsRequest::default()))
        .await
        .unwrap()
        .into_inner()
        .robots;
    assert_eq!(robots[0].lease_holder, "", "{:?}", robots[0]);
}

/// Dropping the Follow stream cancels it: the pilot stops the robot (ground truth at
/// rest shortly after) and releases the lease.
#[tokio::test]
async fn cancelling_follow_stops_the_robot() {
    let stack = Stack::start(&[robot("amigo", sim::Clock::Lockstep, (0.0, 0.0, 0.0))]).await;
    let mut stream = stack
        .controller()
        .follow(follow_request("amigo", line(0.3, 30.0)))
        .await
        .expect("Follow")
        .into_inner();
    for _ in 0..40 {
        let m = stream.message().await.unwrap().unwrap();
        assert!(m.result.is_none(), "{m:?}");
    }
    let moving = stack.truth("amigo").await;
    assert!(moving.v > 0.2, "not moving before the cancel: {moving:?}");
    drop(stream);
    let deadline = tokio::time::Instant::now() + Duration::from_secs(3);
    loop {
        let truth = stack.truth("amigo").await;
        let free = stack
            .gateway()
            .list_robots(authed(gw::ListRobotsRequest::default()))
            .await
            .unwrap()
            .into_inner()
            .robots[0]
            .lease_holder
            .is_empty();
        if truth.v.abs() < 0.01 && free {
            break;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "still moving or leased after the cancel: {truth:?}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// Real-time Follows share the controller's one ControlFleet stream (and the gateway's one
/// ConnectFleet stream per simulator): twelve robots at once, each on a line at its own
/// speed (so that a state or a command routed to the wrong robot shows), all arrive where
/// their own line ends; cancelling one of them mid-run stops that robot only.
#[tokio::test]
async fn realtime_follows_share_one_fleet_stream() {
    let n = 12;
    let speed = |i: usize| 0.1 + 0.01 * i as f64;
    let robots: Vec<_> = (0..n)
        .map(|i| robot(&format!("rt{i}"), sim::Clock::Realtime, (0.0, 0.0, 0.0)))
        .collect();
    let stack = Stack::start(&robots).await;
    let mut streams = Vec::new();
    for i in 0..n {
        let stream = stack
            .controller()
            .follow(follow_request(&format!("rt{i}"), line(speed(i), 2.0)))
            .await
            .expect("Follow")
            .into_inner();
        streams.push(stream);
    }
    // The last one is cancelled after a few steps.
    let mut cancelled = streams.pop().unwrap();
    for _ in 0..5 {
        let m = cancelled.message().await.unwrap().expect("running");
        assert!(m.result.is_none(), "rt{}: {m:?}", n - 1);
    }
    drop(cancelled);
    let results = futures::future::join_all(streams.iter_mut().map(finish)).await;
    for (i, (feedback, result)) in results.iter().enumerate() {
        assert_eq!(
            result.status(),
            pb::FollowStatus::Arrived,
            "rt{i}: {result:?}"
        );
        assert!(
            *feedback >= 15,
            "rt{i}: {feedback} feedback messages for 2 s at 10 Hz"
        );
    }
    for i in 0..n - 1 {
        let pose = stack.truth(&format!("rt{i}")).await.pose.unwrap();
        let end = 2.0 * speed(i);
        assert!(
            (pose.x - end).abs() < 0.05 && pose.y.abs() < 0.05,
            "rt{i} ended at {pose:?}, not at the end of its own line (x = {end})"
        );
    }
    let stopped = stack.truth(&format!("rt{}", n - 1)).await;
    assert!(
        stopped.v.abs() < 0.01,
        "the cancelled robot is at rest: {stopped:?}"
    );
    assert!(
        stopped.pose.unwrap().x < 0.15,
        "the cancelled robot stopped early: {stopped:?}"
    );
}

/// Real-time Follows at different rates run at once, each at its own rate: a 10 Hz and a
/// 4 Hz Follow both arrive, and each sent as many commands as its rate times the robot
/// time it ran (the controller steps each rate on a beat of its own).
#[tokio::test]
async fn realtime_follows_at_different_rates_keep_their_own_rates() {
    let rates = [10.0, 4.0];
    let robots: Vec<_> = (0..rates.len())
        .map(|i| robot(&format!("rate{i}"), sim::Clock::Realtime, (0.0, 0.0, 0.0)))
        .collect();
    let stack = Stack::start(&robots).await;
    let mut streams = Vec::new();
    for (i, rate) in rates.iter().enumerate() {
        let request = pb::FollowRequest {
            rate_hz: *rate,
            ..follow_request(&format!("rate{i}"), line(0.15, 2.0))
        };
        streams.push(
            stack
                .controller()
                .follow(request)
                .await
                .expect("Follow")
                .into_inner(),
        );
    }
    let results = futures::future::join_all(streams.iter_mut().map(finish)).await;
    for ((_, result), rate) in results.iter().zip(rates) {
        assert_eq!(
            result.status(),
            pb::FollowStatus::Arrived,
            "{rate} Hz: {result:?}"
        );
        let m = result.metrics.unwrap_or_default();
        let expected = rate * m.duration;
        assert!(
            (f64::from(m.steps) - expected).abs() <= 0.15 * expected + 2.0,
            "{rate} Hz: {} steps over {:.2} s of robot time (expected about {expected:.1})",
            m.steps,
            m.duration
        );
        assert!(
            m.p99_period_error > 0.0 && m.p99_period_error <= m.max_period_error,
            "{rate} Hz: the loop period error was measured: {m:?}"
        );
    }
}

/// Killing the gateway mid-Follow ends it ABORTED with a reason starting "gateway lost".
#[tokio::test]
async fn losing_the_gateway_aborts_follow() {
    let mut stack = Stack::start(&[robot("amigo", sim::Clock::Lockstep, (0.0, 0.0, 0.0))]).await;
    let mut stream = stack
        .controller()
        .follow(follow_request("amigo", line(0.3, 30.0)))
        .await
        .expect("Follow")
        .into_inner();
    for _ in 0..20 {
        stream.message().await.unwrap().unwrap();
    }
    // Dropping the Server kills the process (SIGKILL).
    drop(stack.gateway.take());
    let (_, result) = finish(&mut stream).await;
    assert_eq!(result.status(), pb::FollowStatus::Aborted, "{result:?}");
    assert!(result.reason.starts_with("gateway lost"), "{result:?}");
}

/// Killing the gateway under real-time Follows on the shared fleet stream aborts every one
/// of them with a reason starting "gateway lost".
#[tokio::test]
async fn losing_the_gateway_aborts_every_realtime_follow() {
    let robots: Vec<_> = (0..3)
        .map(|i| robot(&format!("rt{i}"), sim::Clock::Realtime, (0.0, 0.0, 0.0)))
        .collect();
    let mut stack = Stack::start(&robots).await;
    let mut streams = Vec::new();
    for i in 0..3 {
        let mut stream = stack
            .controller()
            .follow(follow_request(&format!("rt{i}"), line(0.2, 30.0)))
            .await
            .expect("Follow")
            .into_inner();
        stream.message().await.unwrap().expect("running");
        streams.push(stream);
    }
    drop(stack.gateway.take());
    for (i, (_, result)) in futures::future::join_all(streams.iter_mut().map(finish))
        .await
        .into_iter()
        .enumerate()
    {
        assert_eq!(
            result.status(),
            pb::FollowStatus::Aborted,
            "rt{i}: {result:?}"
        );
        assert!(
            result.reason.starts_with("gateway lost"),
            "rt{i}: {result:?}"
        );
    }
}

/// A robot whose lease another pilot holds: FAILED_PRECONDITION naming the holder; an
/// unknown robot: NOT_FOUND.
#[tokio::test]
async fn follow_refuses_a_leased_or_unknown_robot() {
    let stack = Stack::start(&[robot("amigo", sim::Clock::Lockstep, (0.0, 0.0, 0.0))]).await;
    let lease = stack
        .gateway()
        .acquire_lease(authed(gw::AcquireLeaseRequest {
            robot_id: "amigo".into(),
            holder: "someone-else".into(),
            ttl: 30.0,
        }))
        .await
        .expect("lease");
    assert!(lease.into_inner().lease.is_some());
    let status = stack
        .controller()
        .follow(follow_request("amigo", line(0.2, 2.0)))
        .await
        .unwrap_err();
    assert_eq!(status.code(), tonic::Code::FailedPrecondition, "{status:?}");
    assert!(status.message().contains("someone-else"), "{status:?}");
    let status = stack
        .controller()
        .follow(follow_request("nobody", line(0.2, 2.0)))
        .await
        .unwrap_err();
    assert_eq!(status.code(), tonic::Code::NotFound, "{status:?}");
    assert!(status.message().contains("nobody"), "{status:?}");
}

/// Malformed Follow requests: INVALID_ARGUMENT naming the field, the robot untouched.
#[tokio::test]
async fn malformed_follow_requests_name_the_field() {
    use pb::controller_spec::Law as L;
    let stack = Stack::start(&[robot("amigo", sim::Clock::Lockstep, (0.0, 0.0, 0.0))]).await;
    let good = follow_request("amigo", line(0.2, 2.0));
    let spec = |law: L, output: common::CommandMode| {
        Some(pb::ControllerSpec {
            law: Some(law),
            output: output as i32,
            robot: None,
        })
    };
    let cases = [
        (
            pb::FollowRequest {
                trajectory: Some(common::Trajectory::default()),
                ..good.clone()
            },
            "trajectory",
        ),
        (
            pb::FollowRequest {
                trajectory: None,
                ..good.clone()
            },
            "trajectory",
        ),
        (
            pb::FollowRequest {
                rate_hz: -5.0,
                ..good.clone()
            },
            "rate_hz",
        ),
        (
            pb::FollowRequest {
                rate_hz: 5000.0,
                ..good.clone()
            },
            "rate_hz",
        ),
        (
            pb::FollowRequest {
                goal_tolerance: -0.1,
                ..good.clone()
            },
            "goal_tolerance",
        ),
        (
            pb::FollowRequest {
                max_position_error: f64::INFINITY,
                ..good.clone()
            },
            "max_position_error",
        ),
        (
            pb::FollowRequest {
                controller: spec(
                    L::Potential(pb::PotentialLaw {
                        k1p: Some(-1.0),
                        ..Default::default()
                    }),
                    common::CommandMode::Unspecified,
                ),
                ..good.clone()
            },
            "controller.potential.k1p",
        ),
        (
            pb::FollowRequest {
                controller: spec(
                    L::DeLuca(pb::DeLucaLaw::default()),
                    common::CommandMode::WheelTorques,
                ),
                ..good.clone()
            },
            "controller.output",
        ),
        (
            // The robot takes wheel speeds: torques are refused after ListRobots.
            pb::FollowRequest {
                controller: spec(
                    L::Potential(pb::PotentialLaw::default()),
                    common::CommandMode::WheelTorques,
                ),
                ..good.clone()
            },
            "controller.output",
        ),
    ];
    for (request, field) in cases {
        let status = stack.controller().follow(request).await.unwrap_err();
        assert_eq!(
            status.code(),
            tonic::Code::InvalidArgument,
            "{field}: {status:?}"
        );
        assert!(status.message().starts_with(field), "{field}: {status:?}");
    }
    // Nothing was leased.
    let robots = stack
        .gateway()
        .list_robots(authed(gw::ListRobotsRequest::default()))
        .await
        .unwrap()
        .into_inner()
        .robots;
    assert_eq!(robots[0].lease_holder, "");
}

/// More Follows than `max_follows`: RESOURCE_EXHAUSTED; each robot its own task.
#[tokio::test]
async fn follows_beyond_max_follows_are_shed() {
    let robots: Vec<_> = (0..3)
        .map(|i| robot(&format!("r{i}"), sim::Clock::Lockstep, (0.0, 0.0, 0.0)))
        .collect();
    let stack = Stack::start_with(
        &robots,
        stack::StackOptions {
            controller_toml: "max_follows = 2".into(),
            ..Default::default()
        },
    )
    .await;
    let mut streams = Vec::new();
    for i in 0..2 {
        let mut s = stack
            .controller()
            .follow(follow_request(&format!("r{i}"), line(0.2, 30.0)))
            .await
            .expect("Follow")
            .into_inner();
        s.message().await.unwrap().unwrap();
        streams.push(s);
    }
    let status = stack
        .controller()
        .follow(follow_request("r2", line(0.2, 2.0)))
        .await
        .unwrap_err();
    assert_eq!(status.code(), tonic::Code::ResourceExhausted, "{status:?}");
    drop(streams);
    // The permits come back once the cancelled Follows have stopped their robots.
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    loop {
        match stack
            .controller()
            .follow(follow_request("r2", line(0.2, 1.0)))
            .await
        {
            Ok(s) => {
                let (_, result) = finish(&mut s.into_inner()).await;
                assert_eq!(result.status(), pb::FollowStatus::Arrived, "{result:?}");
                break;
            }
            Err(status) => {
                assert_eq!(status.code(), tonic::Code::ResourceExhausted, "{status:?}");
                assert!(tokio::time::Instant::now() < deadline);
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
        }
    }
}

/// A robot 5 cm to the right of a reference at the origin moving along +x at 0.3 m/s.
fn step_request(controller: Option<pb::ControllerSpec>) -> pb::StepRequest {
    pb::StepRequest {
        controller,
        state: None,
        robot: Some(common::RobotState {
            t: 1.0,
            pose: Some(common::Pose2 {
                x: 0.0,
                y: -0.05,
                theta: 0.1,
            }),
            v: 0.25,
            omega: 0.0,
            ..Default::default()
        }),
        reference: Some(common::TrajectorySample {
            t: 1.0,
            v: 0.3,
            dx: 0.3,
            ..Default::default()
        }),
        lookahead_reference: None,
        dt: 0.1,
    }
}

fn law(law: pb::controller_spec::Law, output: common::CommandMode) -> Option<pb::ControllerSpec> {
    Some(pb::ControllerSpec {
        law: Some(law),
        output: output as i32,
        robot: None,
    })
}

fn command_numbers(cmd: &common::MotionCommand) -> [f64; 2] {
    use common::motion_command::Command;
    match cmd.command.as_ref().expect("a command") {
        Command::WheelTorques(w) | Command::WheelSpeeds(w) => [w.left, w.right],
        Command::Twist(t) => [t.v, t.omega],
    }
}

#[tokio::test]
async fn one_step_of_each_law_gives_a_finite_command() {
    use common::CommandMode as M;
    use pb::controller_spec::Law as L;
    let server = Server::start(BIN).await;
    let mut c = client(server.channel());
    let cases = [
        (None, "wheel_torques"),
        (
            law(L::Potential(pb::PotentialLaw::default()), M::WheelTorques),
            "wheel_torques",
        ),
        (
            law(L::Potential(pb::PotentialLaw::default()), M::WheelSpeeds),
            "wheel_speeds",
        ),
        (
            law(
                L::Potential(pb::PotentialLaw {
                    preset: pb::PotentialPreset::Thesis as i32,
                    ..Default::default()
                }),
                M::Twist,
            ),
            "twist",
        ),
        (
            law(L::DeLuca(pb::DeLucaLaw::default()), M::Unspecified),
            "wheel_speeds",
        ),
        (law(L::DeLuca(pb::DeLucaLaw::default()), M::Twist), "twist"),
        (
            law(L::OpenLoop(pb::OpenLoopLaw {}), M::WheelTorques),
            "wheel_torques",
        ),
        (law(L::OpenLoop(pb::OpenLoopLaw {}), M::Twist), "twist"),
        (
            law(L::Kanayama(pb::KanayamaLaw::default()), M::WheelSpeeds),
            "wheel_speeds",
        ),
    ];
    for (spec, kind) in cases {
        let res = c
            .step(step_request(spec))
            .await
            .unwrap_or_else(|s| panic!("{spec:?}: {s}"))
            .into_inner();
        let cmd = res.command.expect("a command");
        let got = match cmd.command.as_ref().unwrap() {
            common::motion_command::Command::WheelTorques(_) => "wheel_torques",
            common::motion_command::Command::WheelSpeeds(_) => "wheel_speeds",
            common::motion_command::Command::Twist(_) => "twist",
        };
        assert_eq!(got, kind, "{spec:?}");
        assert!((cmd.hold - 0.1).abs() < 1e-12);
        assert!(
            command_numbers(&cmd).iter().all(|x| x.is_finite()),
            "{spec:?}: {cmd:?}"
        );
        let err = res.error.expect("an error");
        assert!((err.position - 0.05).abs() < 1e-12);
        // The robot is to the right of the reference: cross-track error positive.
        assert!((err.cross_track - 0.05).abs() < 1e-12);
        assert!((err.heading + 0.1).abs() < 1e-12);
        assert!(res.state.expect("a state").initialized);
    }
    // Open loop commands the reference's own twist.
    let res = c
        .step(step_request(law(L::OpenLoop(pb::OpenLoopLaw {}), M::Twist)))
        .await
        .unwrap()
        .into_inner();
    let [v, omega] = command_numbers(&res.command.unwrap());
    assert!((v - 0.3).abs() < 1e-12 && omega.abs() < 1e-12);
}

#[tokio::test]
async fn state_round_trips() {
    use pb::controller_spec::Law as L;
    let server = Server::start(BIN).await;
    let mut c = client(server.channel());
    let spec = law(
        L::DeLuca(pb::DeLucaLaw::default()),
        common::CommandMode::Twist,
    );
    let first = c.step(step_request(spec)).await.unwrap().into_inner();
    let s1 = first.state.unwrap();
    // ξ starts at the reference speed, 0.3 m/s, and moves by (2.30) over the period:
    // ξ̇ = u1 cos ψ + u2 sin ψ, with table 2.2's gains and the error entering as
    // K (x_r − x) (the thesis prints K (x − x_r), unstable with its positive gains).
    let (xi0, psi, dt) = (0.3, 0.1_f64, 0.1);
    let u1 = 3.0 * (0.0 - 0.0) + 1.5 * (0.3 - xi0 * psi.cos());
    let u2 = 3.0 * (0.0 - -0.05) + 1.5 * (0.0 - xi0 * psi.sin());
    let xi1 = xi0 + dt * (u1 * psi.cos() + u2 * psi.sin());
    assert!(
        s1.initialized && (s1.xi - xi1).abs() < 1e-12,
        "{s1:?}, want ξ = {xi1}"
    );
    assert!((s1.t - 1.0).abs() < 1e-12);
    let mut again = step_request(spec);
    again.state = Some(s1);
    if let Some(r) = again.robot.as_mut() {
        r.t = 1.1;
    }
    let second = c.step(again.clone()).await.unwrap().into_inner();
    let s2 = second.state.unwrap();
    assert!((s2.t - 1.1).abs() < 1e-12);
    // The same state in gives the same answer (a pure function of its inputs).
    let third = c.step(again).await.unwrap().into_inner();
    assert_eq!(third.state.unwrap(), s2);
    assert_eq!(third.command, second.command);
    // The potential pilot with speed output carries v and omega.
    let pot = law(
        L::Potential(pb::PotentialLaw::default()),
        common::CommandMode::WheelSpeeds,
    );
    let p1 = c
        .step(step_request(pot))
        .await
        .unwrap()
        .into_inner()
        .state
        .unwrap();
    // rumbo's preset (table 2.1's gains, damping on the speed error, linear gain 20, a
    // control point 0.5 m ahead, faded by cos(θ − θ_r) at this speed): with Ω = 0 at the
    // start there is no drift, so over the period v̇ = c_v − k1d v, Ω̇ = c_Ω − k2d Ω
    // (unsaturated here), solved exactly from v = 0.25, Ω = 0.
    let (k1p, k1d, k2p, k2d, k_lin) = (20.0, 16.0, 2.25, 4.5, 20.0);
    let d = 0.5 * psi.cos();
    let ex = (0.0 + d) - (0.0 + d * psi.cos());
    let ey = (0.0 + 0.0) - (-0.05 + d * psi.sin());
    let g = k1p * ex.hypot(ey) + k_lin;
    let c_v = g * (ex * psi.cos() + ey * psi.sin()) + k1d * 0.3;
    let c_omega = k2p * g * (-ex * psi.sin() + ey * psi.cos());
    let v = c_v / k1d + (0.25 - c_v / k1d) * (-k1d * dt).exp();
    let omega = c_omega / k2d * (1.0 - (-k2d * dt).exp());
    // The pilot integrates on sub-steps (backward Euler): within 1e-3 m/s of the exact v
    // here (the step moves v by 0.04), and of Ω to 2 %.
    assert!((p1.v - v).abs() < 1e-3, "{p1:?}, want v = {v}");
    assert!(
        (p1.omega - omega).abs() < 0.02 * omega.abs(),
        "{p1:?}, want omega = {omega}"
    );
}

#[tokio::test]
async fn malformed_requests_are_invalid_argument_naming_the_field() {
    use common::CommandMode as M;
    use pb::controller_spec::Law as L;
    let server = Server::start(BIN).await;
    let mut c = client(server.channel());
    let pot = |p: pb::PotentialLaw| law(L::Potential(p), M::Unspecified);
    let mut cases: Vec<(pb::StepRequest, &str)> = vec![
        (
            step_request(pot(pb::PotentialLaw {
                k1p: Some(-1.0),
                ..Default::default()
            })),
            "controller.potential.k1p",
        ),
        (
            step_request(pot(pb::PotentialLaw {
                k2d: Some(f64::NAN),
                ..Default::default()
            })),
            "controller.potential.k2d",
        ),
        (
            step_request(pot(pb::PotentialLaw {
                max_force: Some(0.0),
                ..Default::default()
            })),
            "controller.potential.max_force",
        ),
        (
            step_request(pot(pb::PotentialLaw {
                lookahead: Some(-0.5),
                ..Default::default()
            })),
            "controller.potential.lookahead",
        ),
        (
            step_request(pot(pb::PotentialLaw {
                preset: 99,
                ..Default::default()
            })),
            "controller.potential.preset",
        ),
        (
            step_request(law(
                L::DeLuca(pb::DeLucaLaw {
                    min_speed: Some(0.0),
                    ..Default::default()
                }),
                M::Unspecified,
            )),
            "controller.de_luca.min_speed",
        ),
        (
            step_request(law(
                L::DeLuca(pb::DeLucaLaw {
                    k3: Some(f64::INFINITY),
                    ..Default::default()
                }),
                M::Unspecified,
            )),
            "controller.de_luca.k3",
        ),
        (
            step_request(law(
                L::Kanayama(pb::KanayamaLaw {
                    ky: Some(-10.0),
                    ..Default::default()
                }),
                M::Unspecified,
            )),
            "controller.kanayama.ky",
        ),
        (
            step_request(law(L::DeLuca(pb::DeLucaLaw::default()), M::WheelTorques)),
            "controller.output",
        ),
        (
            step_request(law(
                L::Kanayama(pb::KanayamaLaw::default()),
                M::WheelTorques,
            )),
            "controller.output",
        ),
        (
            step_request(Some(pb::ControllerSpec {
                law: None,
                output: 42,
                robot: None,
            })),
            "controller.output",
        ),
        (
            step_request(Some(pb::ControllerSpec {
                law: None,
                output: 0,
                robot: Some(common::RobotParams {
                    mass: -3.6,
                    inertia: 0.04,
                    wheel_radius: 0.05,
                    half_track: 0.09,
                    ..Default::default()
                }),
            })),
            "controller.robot.mass",
        ),
    ];
    let mut r = step_request(None);
    r.dt = 0.0;
    cases.push((r, "dt"));
    let mut r = step_request(None);
    r.dt = f64::NAN;
    cases.push((r, "dt"));
    let mut r = step_request(None);
    r.robot = None;
    cases.push((r, "robot"));
    let mut r = step_request(None);
    r.robot.as_mut().unwrap().pose = None;
    cases.push((r, "robot.pose"));
    let mut r = step_request(None);
    r.robot.as_mut().unwrap().v = f64::NAN;
    cases.push((r, "robot.v"));
    let mut r = step_request(None);
    r.reference = None;
    cases.push((r, "reference"));
    let mut r = step_request(None);
    r.reference.as_mut().unwrap().ddx = f64::INFINITY;
    cases.push((r, "reference.ddx"));
    let mut r = step_request(None);
    r.lookahead_reference = Some(common::TrajectorySample {
        x: f64::NAN,
        ..Default::default()
    });
    cases.push((r, "lookahead_reference.x"));
    let mut r = step_request(None);
    r.state = Some(pb::ControllerState {
        initialized: true,
        xi: f64::NAN,
        ..Default::default()
    });
    cases.push((r, "state.xi"));
    for (req, field) in cases {
        let status = c.step(req).await.expect_err(field);
        assert_eq!(
            status.code(),
            tonic::Code::InvalidArgument,
            "{field}: {status:?}"
        );
        assert!(
            status.message().starts_with(&format!("{field}:")),
            "expected the message to name `{field}`: {}",
            status.message()
        );
    }
}

#[tokio::test]
async fn sigterm_exits_zero_with_a_stream_open() {
    assert_sigterm_with_open_stream(BIN).await;
}

#[tokio::test]
async fn bad_config_exits_64() {
    assert_bad_config_exits_64(BIN, "controller").await;
}

#[tokio::test]
async fn deadlines_are_enforced() {
    assert_deadlines(BIN).await;
}

#[tokio::test]
async fn load_is_shed() {
    assert_load_shed(BIN, probe).await;
}
