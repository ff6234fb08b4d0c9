//! Contract tests of `rumbo-simulator`, through the real binary.

use std::time::Duration;

use pb::simulator_service_server::SERVICE_NAME;
use prost::Message;
use rumbo_contract_tests::*;
use rumbo_proto::common::v1 as common;
use rumbo_proto::simulator::v1 as pb;
use tokio::sync::mpsc;
use tokio_stream::StreamExt;
use tokio_stream::wrappers::ReceiverStream;
use tonic::transport::Channel;
use tonic::{Code, Streaming};

const BIN: &str = "rumbo-simulator";

type Client = pb::simulator_service_client::SimulatorServiceClient<Channel>;

fn client(channel: Channel) -> Client {
    pb::simulator_service_client::SimulatorServiceClient::new(channel)
}

async fn probe(channel: Channel) -> Result<(), tonic::Status> {
    client(channel)
        .list_robots(pb::ListRobotsRequest::default())
        .await
        .map(drop)
}

fn wheel_speeds(left: f64, right: f64, hold: f64) -> common::MotionCommand {
    common::MotionCommand {
        command: Some(common::motion_command::Command::WheelSpeeds(
            common::WheelPair { left, right },
        )),
        hold,
    }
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

fn act(robot_id: &str, command: common::MotionCommand) -> pb::ConnectRequest {
    pb::ConnectRequest {
        robot_id: robot_id.into(),
        command: Some(command),
        include_truth: true,
    }
}

fn subscribe(robot_id: &str, include_truth: bool) -> pb::ConnectRequest {
    pb::ConnectRequest {
        robot_id: robot_id.into(),
        command: None,
        include_truth,
    }
}

/// Opens a Connect stream; the sender feeds it.
async fn open(
    c: &mut Client,
) -> (
    mpsc::Sender<pb::ConnectRequest>,
    Streaming<pb::ConnectResponse>,
) {
    let (tx, rx) = mpsc::channel(1024);
    let stream = c
        .connect(ReceiverStream::new(rx))
        .await
        .expect("connect")
        .into_inner();
    (tx, stream)
}

async fn next(
    stream: &mut Streaming<pb::ConnectResponse>,
) -> Result<pb::ConnectResponse, tonic::Status> {
    tokio::time::timeout(Duration::from_secs(10), stream.next())
        .await
        .expect("an observation within 10 s")
        .expect("the stream to go on")
}

fn source(r: &pb::ConnectResponse) -> common::PoseSource {
    r.observation.as_ref().unwrap().source()
}

async fn spawn(c: &mut Client, req: pb::SpawnRobotRequest) -> String {
    c.spawn_robot(req)
        .await
        .expect("spawn")
        .into_inner()
        .robot_id
}

fn assert_invalid(status: &tonic::Status, field: &str, value: &str) {
    assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");
    assert!(
        status.message().contains(field),
        "{field} in {:?}",
        status.message()
    );
    assert!(
        status.message().contains(value),
        "{value} in {:?}",
        status.message()
    );
}

#[tokio::test]
async fn health_and_reflection() {
    let server = Server::start(BIN).await;
    assert_serving(&server, SERVICE_NAME).await;
    assert_reflection(
        &server,
        SERVICE_NAME,
        &[
            "SpawnRobot",
            "DeleteRobot",
            "ListRobots",
            "Reset",
            "PutObstacle",
            "DeleteObstacle",
            "Connect",
            "ConnectFleet",
        ],
    )
    .await;
}

#[tokio::test]
async fn spawn_list_reset_delete() {
    let server = Server::start(BIN).await;
    let mut c = client(server.channel());
    assert_eq!(
        spawn(
            &mut c,
            pb::SpawnRobotRequest {
                robot_id: "b".into(),
                ..Default::default()
            }
        )
        .await,
        "b"
    );
    let picked = spawn(&mut c, pb::SpawnRobotRequest::default()).await;
    assert!(!picked.is_empty() && picked != "b");
    let taken = c
        .spawn_robot(pb::SpawnRobotRequest {
            robot_id: "b".into(),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(taken.code(), Code::AlreadyExists, "{taken:?}");
    assert!(taken.message().contains("\"b\""), "{taken:?}");

    let pose = common::Pose2 {
        x: 0.5,
        y: -0.25,
        theta: 1.0,
    };
    let a = pb::SpawnRobotRequest {
        robot_id: "a".into(),
        initial_pose: Some(pose),
        model: pb::Model::Kinematic as i32,
        clock: pb::Clock::Lockstep as i32,
        ..Default::default()
    };
    spawn(&mut c, a).await;
    let list = c
        .list_robots(pb::ListRobotsRequest::default())
        .await
        .unwrap()
        .into_inner()
        .robots;
    let ids: Vec<_> = list.iter().map(|r| r.robot_id.as_str()).collect();
    let mut sorted = ids.clone();
    sorted.sort();
    assert_eq!(ids, sorted, "ordered by id");
    assert_eq!(ids.len(), 3);
    // A filtered list: only the named robots that exist, each once, ordered by id.
    let some = c
        .list_robots(pb::ListRobotsRequest {
            robot_ids: vec![ids[2].to_owned(), "nobody".into(), "a".into(), "a".into()],
        })
        .await
        .unwrap()
        .into_inner()
        .robots;
    let some: Vec<_> = some.iter().map(|r| r.robot_id.as_str()).collect();
    assert_eq!(some, vec!["a", ids[2]]);
    let info = &list[0];
    assert_eq!(info.robot_id, "a");
    assert_eq!(info.model(), pb::Model::Kinematic);
    assert_eq!(info.input_mode(), pb::InputMode::WheelSpeed);
    assert_eq!(info.clock(), pb::Clock::Lockstep);
    assert_eq!(info.params.unwrap().mass, 3.6, "AmigoBot defaults");
    assert_eq!(info.truth.as_ref().unwrap().pose, Some(pose));
    assert!(!info.collided);

    // Drive it, then reset it to a new pose and back to its initial pose.
    let (tx, mut stream) = open(&mut c).await;
    tx.send(act("a", wheel_speeds(5.0, 5.0, 1.0)))
        .await
        .unwrap();
    let mut last = next(&mut stream).await.unwrap();
    while source(&last) != common::PoseSource::Truth {
        last = next(&mut stream).await.unwrap();
    }
    let moved = last.observation.unwrap();
    assert!(
        (moved.t - 1.0).abs() < 1e-12 && (moved.v - 0.25).abs() < 1e-12,
        "{moved:?}"
    );
    let there = common::Pose2 {
        x: -1.0,
        y: 2.0,
        theta: 0.0,
    };
    c.reset(pb::ResetRequest {
        robot_id: "a".into(),
        pose: Some(there),
    })
    .await
    .unwrap();
    let truth = |list: Vec<pb::RobotInfo>| {
        list.into_iter()
            .find(|r| r.robot_id == "a")
            .unwrap()
            .truth
            .unwrap()
    };
    let t = truth(
        c.list_robots(pb::ListRobotsRequest::default())
            .await
            .unwrap()
            .into_inner()
            .robots,
    );
    assert_eq!((t.t, t.pose, t.v), (0.0, Some(there), 0.0));
    c.reset(pb::ResetRequest {
        robot_id: "a".into(),
        pose: None,
    })
    .await
    .unwrap();
    let t = truth(
        c.list_robots(pb::ListRobotsRequest::default())
            .await
            .unwrap()
            .into_inner()
            .robots,
    );
    assert_eq!(t.pose, Some(pose));

    let bad = c
        .reset(pb::ResetRequest {
            robot_id: "a".into(),
            pose: Some(common::Pose2 {
                x: f64::NAN,
                y: 0.0,
                theta: 0.0,
            }),
        })
        .await
        .unwrap_err();
    assert_invalid(&bad, "pose.x", "NaN");
    for status in [
        c.reset(pb::ResetRequest {
            robot_id: "zz".into(),
            pose: None,
        })
        .await
        .unwrap_err(),
        c.delete_robot(pb::DeleteRobotRequest {
            robot_id: "zz".into(),
        })
        .await
        .unwrap_err(),
    ] {
        assert_eq!(status.code(), Code::NotFound, "{status:?}");
        assert!(status.message().contains("zz"), "{status:?}");
    }
    c.delete_robot(pb::DeleteRobotRequest {
        robot_id: "b".into(),
    })
    .await
    .unwrap();
    let ids: Vec<_> = c
        .list_robots(pb::ListRobotsRequest::default())
        .await
        .unwrap()
        .into_inner()
        .robots
        .into_iter()
        .map(|r| r.robot_id)
        .collect();
    assert_eq!(ids.len(), 2);
    assert!(!ids.contains(&"b".to_string()));
}

#[tokio::test]
async fn bad_spawn_parameters_name_the_field_and_value() {
    let server = Server::start(BIN).await;
    let mut c = client(server.channel());
    let amigo = common::RobotParams {
        mass: 3.6,
        inertia: 0.04,
        wheel_radius: 0.05,
        half_track: 0.09,
        ..Default::default()
    };
    let noise = pb::PoseNoise {
        position_stddev: 0.001,
        ..Default::default()
    };
    let cases: Vec<(pb::SpawnRobotRequest, &str, &str)> = vec![
        (
            pb::SpawnRobotRequest {
                params: Some(common::RobotParams {
                    mass: -1.0,
                    ..amigo
                }),
                ..Default::default()
            },
            "params.mass",
            "-1",
        ),
        (
            pb::SpawnRobotRequest {
                params: Some(common::RobotParams {
                    inertia: 0.0,
                    ..amigo
                }),
                ..Default::default()
            },
            "params.inertia",
            "0",
        ),
        (
            pb::SpawnRobotRequest {
                params: Some(common::RobotParams {
                    wheel_radius: f64::NAN,
                    ..amigo
                }),
                ..Default::default()
            },
            "params.wheel_radius",
            "NaN",
        ),
        (
            pb::SpawnRobotRequest {
                params: Some(common::RobotParams {
                    half_track: -0.2,
                    ..amigo
                }),
                ..Default::default()
            },
            "params.half_track",
            "-0.2",
        ),
        (
            pb::SpawnRobotRequest {
                params: Some(common::RobotParams {
                    max_wheel_torque: -3.0,
                    ..amigo
                }),
                ..Default::default()
            },
            "params.max_wheel_torque",
            "-3",
        ),
        (
            pb::SpawnRobotRequest {
                initial_pose: Some(common::Pose2 {
                    x: 0.0,
                    y: f64::INFINITY,
                    theta: 0.0,
                }),
                ..Default::default()
            },
            "initial_pose.y",
            "inf",
        ),
        (
            pb::SpawnRobotRequest {
                noise: Some(pb::PoseNoise {
                    dropout_probability: 1.5,
                    ..noise
                }),
                ..Default::default()
            },
            "noise.dropout_probability",
            "1.5",
        ),
        (
            pb::SpawnRobotRequest {
                noise: Some(pb::PoseNoise {
                    rate_hz: 5000.0,
                    ..noise
                }),
                ..Default::default()
            },
            "noise.rate_hz",
            "5000",
        ),
        (
            pb::SpawnRobotRequest {
                noise: Some(pb::PoseNoise {
                    position_stddev: -0.1,
                    ..noise
                }),
                ..Default::default()
            },
            "noise.position_stddev",
            "-0.1",
        ),
        (
            pb::SpawnRobotRequest {
                noise: Some(pb::PoseNoise {
                    latency: -1.0,
                    ..noise
                }),
                ..Default::default()
            },
            "noise.latency",
            "-1",
        ),
        (
            pb::SpawnRobotRequest {
                slope: Some(pb::Slope {
                    angle: 2.0,
                    downhill: 0.0,
                }),
                ..Default::default()
            },
            "slope.angle",
            "2",
        ),
        (
            pb::SpawnRobotRequest {
                robot_id: "no spaces".into(),
                ..Default::default()
            },
            "robot_id",
            "no spaces",
        ),
        (
            pb::SpawnRobotRequest {
                velocity_loop_bandwidth: -5.0,
                ..Default::default()
            },
            "velocity_loop_bandwidth",
            "-5",
        ),
        (
            pb::SpawnRobotRequest {
                model: pb::Model::Kinematic as i32,
                input_mode: pb::InputMode::Torque as i32,
                ..Default::default()
            },
            "input_mode",
            "KINEMATIC",
        ),
        (
            pb::SpawnRobotRequest {
                model: 9,
                ..Default::default()
            },
            "model",
            "9",
        ),
        (
            pb::SpawnRobotRequest {
                map: Some(common::Map {
                    bounds: None,
                    ..Default::default()
                }),
                ..Default::default()
            },
            "map.bounds",
            "3",
        ),
    ];
    for (req, field, value) in cases {
        let status = c.spawn_robot(req).await.unwrap_err();
        assert_invalid(&status, field, value);
    }
    assert!(
        c.list_robots(pb::ListRobotsRequest::default())
            .await
            .unwrap()
            .into_inner()
            .robots
            .is_empty()
    );
}

fn noisy_robot(id: &str) -> pb::SpawnRobotRequest {
    pb::SpawnRobotRequest {
        robot_id: id.into(),
        initial_pose: Some(common::Pose2 {
            x: 0.1,
            y: 0.2,
            theta: 0.3,
        }),
        noise: Some(pb::PoseNoise {
            position_stddev: 0.001,
            heading_stddev: 0.005,
            latency: 0.02,
            dropout_probability: 0.05,
            rate_hz: 120.0,
            resolution: 0.001,
        }),
        clock: pb::Clock::Lockstep as i32,
        seed: 42,
        ..Default::default()
    }
}

/// Runs 30 pipelined lock-step actuations on a fresh server; returns the encoded
/// observations and the number of answers seen by their ends.
async fn lockstep_run() -> Vec<Vec<u8>> {
    let server = Server::start(BIN).await;
    let mut c = client(server.channel());
    spawn(&mut c, noisy_robot("r")).await;
    let (tx, mut stream) = open(&mut c).await;
    for k in 0..30 {
        tx.send(act("r", twist(0.3, (k as f64 * 0.2).sin(), 0.1)))
            .await
            .unwrap();
    }
    drop(tx);
    let mut out = Vec::new();
    while let Some(item) = stream.next().await {
        out.push(item.expect("observation").encode_to_vec());
    }
    out
}

#[tokio::test]
async fn lockstep_is_deterministic_bit_for_bit() {
    let (a, b) = tokio::join!(lockstep_run(), lockstep_run());
    assert_eq!(a, b, "two runs, same seed, same bytes");
    let obs: Vec<_> = a
        .iter()
        .map(|b| pb::ConnectResponse::decode(b.as_slice()).unwrap())
        .collect();
    // Every actuation is answered, the last observation at the end of its hold: the
    // truth ends each answer, at t = 0.1 k.
    let truths: Vec<_> = obs
        .iter()
        .filter(|o| source(o) == common::PoseSource::Truth)
        .collect();
    assert_eq!(truths.len(), 30);
    for (k, o) in truths.iter().enumerate() {
        assert!((o.observation.as_ref().unwrap().t - 0.1 * (k + 1) as f64).abs() < 1e-9);
    }
    assert_eq!(source(obs.last().unwrap()), common::PoseSource::Truth);
    let odometry = obs
        .iter()
        .filter(|o| source(o) == common::PoseSource::Odometry)
        .count();
    assert_eq!(odometry, 30);
    let mocap: Vec<_> = obs
        .iter()
        .filter(|o| source(o) == common::PoseSource::Mocap)
        .collect();
    // 360 frames minus those still in flight (20 ms latency) and ~5 % dropped.
    assert!(mocap.len() > 300 && mocap.len() < 358, "{}", mocap.len());
    let p = mocap[5].observation.as_ref().unwrap().pose.unwrap();
    assert!(
        ((p.x * 1000.0).round() - p.x * 1000.0).abs() < 1e-6,
        "millimetre resolution: {p:?}"
    );
}

#[tokio::test]
async fn exact_robot_answers_with_the_frames_of_each_hold() {
    let server = Server::start(BIN).await;
    let mut c = client(server.channel());
    spawn(
        &mut c,
        pb::SpawnRobotRequest {
            robot_id: "x".into(),
            ..Default::default()
        },
    )
    .await;
    let (tx, mut stream) = open(&mut c).await;
    tx.send(pb::ConnectRequest {
        include_truth: false,
        ..act("x", wheel_speeds(4.0, 6.0, 0.25))
    })
    .await
    .unwrap();
    let mut got = Vec::new();
    for _ in 0..31 {
        got.push(next(&mut stream).await.unwrap());
    }
    // 30 frames at 120 Hz in (0, 0.25], then odometry at 0.25; no truth.
    for (i, o) in got[..30].iter().enumerate() {
        assert_eq!(source(o), common::PoseSource::Mocap);
        let s = o.observation.as_ref().unwrap();
        assert!((s.t - (i + 1) as f64 / 120.0).abs() < 1e-9);
        assert_eq!(s.robot_id, "x");
    }
    let odo = got[30].observation.as_ref().unwrap();
    assert_eq!(odo.source(), common::PoseSource::Odometry);
    assert!((odo.t - 0.25).abs() < 1e-12);
    let (a, b) = (
        odo.pose.unwrap(),
        got[29].observation.as_ref().unwrap().pose.unwrap(),
    );
    // Exact encoders: dead reckoning over one hold is off only by the arc approximation.
    assert!(
        (a.x - b.x).abs() < 1e-6 && (a.y - b.y).abs() < 1e-6,
        "odometry {a:?} vs mocap {b:?}"
    );
    assert!(odo.omega > 0.0, "right wheel faster turns left");
    drop(tx);
    assert!(
        tokio::time::timeout(Duration::from_secs(5), stream.next())
            .await
            .unwrap()
            .is_none(),
        "ends after the last answer"
    );
}

#[tokio::test]
async fn connect_errors() {
    let server = Server::start(BIN).await;
    let mut c = client(server.channel());
    spawn(
        &mut c,
        pb::SpawnRobotRequest {
            robot_id: "w".into(),
            ..Default::default()
        },
    )
    .await;
    let torques = common::MotionCommand {
        command: Some(common::motion_command::Command::WheelTorques(
            common::WheelPair {
                left: 0.1,
                right: 0.1,
            },
        )),
        hold: 0.1,
    };
    let cases: Vec<(pb::ConnectRequest, Code, &str, &str)> = vec![
        (
            act("nobody", wheel_speeds(1.0, 1.0, 0.1)),
            Code::NotFound,
            "nobody",
            "not found",
        ),
        (
            subscribe("", false),
            Code::InvalidArgument,
            "robot_id",
            "\"\"",
        ),
        (
            act("w", wheel_speeds(1.0, 1.0, 0.0)),
            Code::InvalidArgument,
            "command.hold",
            "0",
        ),
        (
            act("w", wheel_speeds(1.0, 1.0, 11.0)),
            Code::InvalidArgument,
            "command.hold",
            "11",
        ),
        (
            act("w", wheel_speeds(f64::NAN, 1.0, 0.1)),
            Code::InvalidArgument,
            "command.wheel_speeds.left",
            "NaN",
        ),
        (
            act("w", torques),
            Code::InvalidArgument,
            "command.wheel_torques",
            "WHEEL_SPEED",
        ),
        (
            act(
                "w",
                common::MotionCommand {
                    command: None,
                    hold: 0.1,
                },
            ),
            Code::InvalidArgument,
            "command",
            "unset",
        ),
    ];
    for (req, code, a, b) in cases {
        let (tx, mut stream) = open(&mut c).await;
        tx.send(req).await.unwrap();
        let status = next(&mut stream).await.unwrap_err();
        assert_eq!(status.code(), code, "{status:?}");
        assert!(
            status.message().contains(a) && status.message().contains(b),
            "{a}, {b} in {status:?}"
        );
    }
    // A later message naming another robot.
    let (tx, mut stream) = open(&mut c).await;
    tx.send(subscribe("w", false)).await.unwrap();
    tx.send(act("other", wheel_speeds(1.0, 1.0, 0.1)))
        .await
        .unwrap();
    let status = next(&mut stream).await.unwrap_err();
    assert_invalid(&status, "robot_id", "other");
}

#[tokio::test]
async fn several_streams_observe_one_robot_and_deletion_ends_them_with_not_found() {
    let server = Server::start(BIN).await;
    let mut c = client(server.channel());
    spawn(
        &mut c,
        pb::SpawnRobotRequest {
            robot_id: "s".into(),
            ..Default::default()
        },
    )
    .await;
    let (_watch_tx, mut watcher) = open(&mut c).await;
    _watch_tx.send(subscribe("s", true)).await.unwrap();
    // Let the subscription be registered before the actuation.
    tokio::time::sleep(Duration::from_millis(200)).await;
    let (tx, mut actor) = open(&mut c).await;
    tx.send(act("s", wheel_speeds(3.0, 3.0, 0.05)))
        .await
        .unwrap();
    for _ in 0..8 {
        let mine = next(&mut actor).await.unwrap();
        let theirs = next(&mut watcher).await.unwrap();
        assert_eq!(mine, theirs);
    }
    c.delete_robot(pb::DeleteRobotRequest {
        robot_id: "s".into(),
    })
    .await
    .unwrap();
    for stream in [&mut watcher, &mut actor] {
        let status = next(stream).await.unwrap_err();
        assert_eq!(status.code(), Code::NotFound, "{status:?}");
    }
}

#[tokio::test]
async fn a_robot_that_touches_an_obstacle_is_reported_collided_and_stops() {
    let server = Server::start(BIN).await;
    let mut c = client(server.channel());
    let rect = |x0: f64, y0: f64, x1: f64, y1: f64| common::Polygon {
        points: [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
            .iter()
            .map(|&(x, y)| common::Vec2 { x, y })
            .collect(),
    };
    let map = common::Map {
        id: String::new(),
        bounds: Some(rect(-2.0, -2.0, 2.0, 2.0)),
        obstacles: vec![common::Obstacle {
            id: "wall".into(),
            polygon: Some(rect(1.0, -1.0, 1.2, 1.0)),
        }],
    };
    let req = pb::SpawnRobotRequest {
        robot_id: "c".into(),
        map: Some(map.clone()),
        ..Default::default()
    };
    spawn(&mut c, req).await;
    let on_wall = pb::SpawnRobotRequest {
        robot_id: "d".into(),
        map: Some(map),
        initial_pose: Some(common::Pose2 {
            x: 0.9,
            y: 0.0,
            theta: 0.0,
        }),
        ..Default::default()
    };
    assert_invalid(
        &c.spawn_robot(on_wall).await.unwrap_err(),
        "initial_pose",
        "0.9",
    );

    let (tx, mut stream) = open(&mut c).await;
    tx.send(act("c", wheel_speeds(8.0, 8.0, 5.0)))
        .await
        .unwrap();
    let mut first_collided = None;
    let last = loop {
        let o = next(&mut stream).await.unwrap();
        if o.collided && first_collided.is_none() {
            first_collided = o.observation.clone();
        }
        if source(&o) == common::PoseSource::Truth {
            break o;
        }
    };
    let hit = first_collided.expect("a collided observation");
    assert!(last.collided);
    let end = last.observation.unwrap();
    // The disc of 0.18 m touches the wall at x = 1.0 and stays there.
    assert!((end.pose.unwrap().x + 0.18 - 1.0).abs() < 0.01, "{end:?}");
    assert_eq!(end.v, 0.0);
    assert!(hit.t < 5.0 && (end.t - 5.0).abs() < 1e-9);
    // Further actuations are not applied.
    tx.send(act("c", wheel_speeds(-8.0, -8.0, 1.0)))
        .await
        .unwrap();
    loop {
        let o = next(&mut stream).await.unwrap();
        if source(&o) == common::PoseSource::Truth {
            assert!(o.collided);
            assert_eq!(o.observation.unwrap().pose, end.pose);
            break;
        }
    }
    let info = c
        .list_robots(pb::ListRobotsRequest::default())
        .await
        .unwrap()
        .into_inner()
        .robots;
    assert!(info[0].collided);
    c.reset(pb::ResetRequest {
        robot_id: "c".into(),
        pose: None,
    })
    .await
    .unwrap();
    assert!(
        !c.list_robots(pb::ListRobotsRequest::default())
            .await
            .unwrap()
            .into_inner()
            .robots[0]
            .collided
    );
}

/// Counted on the robot's clock, not timed on the test's: MOCAP frames come at k/50 s of
/// robot time, one for (nearly) every period over a second of it; and the robot's clock
/// never runs ahead of the wall clock (a frame stamped t cannot arrive before t seconds
/// have passed since the spawn).
#[tokio::test]
async fn realtime_observations_arrive_at_about_the_configured_rate() {
    let server = Server::start(BIN).await;
    let mut c = client(server.channel());
    let before_spawn = tokio::time::Instant::now();
    let req = pb::SpawnRobotRequest {
        robot_id: "rt".into(),
        clock: pb::Clock::Realtime as i32,
        noise: Some(pb::PoseNoise {
            rate_hz: 50.0,
            ..Default::default()
        }),
        ..Default::default()
    };
    spawn(&mut c, req).await;
    let (_tx, mut stream) = open(&mut c).await;
    _tx.send(subscribe("rt", false)).await.unwrap();
    let first = next(&mut stream).await.unwrap();
    let t_first = first.observation.unwrap().t;
    let mut frames = 0usize;
    let mut first_mocap: Option<f64> = None;
    let mut last_t = t_first;
    let counted = tokio::time::timeout(Duration::from_secs(30), async {
        while first_mocap.is_none_or(|t0| last_t - t0 < 1.0) {
            let o = next(&mut stream).await.unwrap();
            let s = o.observation.unwrap();
            let wall = before_spawn.elapsed().as_secs_f64();
            assert!(
                s.t <= wall + 1e-3,
                "robot time {} ahead of the wall clock {wall}",
                s.t
            );
            assert_ne!(
                s.source(),
                common::PoseSource::Truth,
                "truth only when asked for"
            );
            if s.source() == common::PoseSource::Mocap {
                frames += 1;
                assert!(s.t > last_t - 1e-9, "in order");
                // On the 50 Hz schedule of the robot's clock.
                let k = s.t * 50.0;
                assert!((k - k.round()).abs() < 1e-6, "frame at {} s", s.t);
                first_mocap.get_or_insert(s.t);
                last_t = s.t;
            }
        }
    })
    .await;
    assert!(counted.is_ok(), "not a second of robot time in 30 s");
    let span = last_t - first_mocap.unwrap();
    let expected = (span * 50.0).round() as usize + 1;
    assert!(
        frames <= expected && frames * 10 >= expected * 9,
        "{frames} frames over {span} s of robot time, want {expected} at 50 Hz"
    );
}

#[tokio::test]
async fn a_realtime_wheel_speed_command_stops_after_its_hold() {
    let server = Server::start(BIN).await;
    let mut c = client(server.channel());
    let req = pb::SpawnRobotRequest {
        robot_id: "h".into(),
        clock: pb::Clock::Realtime as i32,
        ..Default::default()
    };
    spawn(&mut c, req).await;
    let (tx, mut stream) = open(&mut c).await;
    tx.send(subscribe("h", true)).await.unwrap();
    // The first truth says when the command is about to be sent, on the robot's clock.
    let t_sent = loop {
        let o = next(&mut stream).await.unwrap();
        if source(&o) == common::PoseSource::Truth {
            break o.observation.unwrap().t;
        }
    };
    let hold = 0.6;
    tx.send(act("h", wheel_speeds(8.0, 8.0, hold)))
        .await
        .unwrap();
    let mut peak = 0.0_f64;
    let mut stopped_at = None;
    let mut x_stop = 0.0;
    loop {
        let o = next(&mut stream).await.unwrap();
        if source(&o) != common::PoseSource::Truth {
            continue;
        }
        let s = o.observation.unwrap();
        let x = s.pose.unwrap().x;
        if s.t < t_sent + hold {
            peak = peak.max(s.v);
        } else if stopped_at.is_none() && s.v.abs() < 1e-3 {
            stopped_at = Some(s.t);
            x_stop = x;
        } else if let Some(t) = stopped_at {
            assert!((x - x_stop).abs() < 1e-3, "stays stopped");
            if s.t > t + 0.5 {
                break;
            }
        }
        assert!(s.t < t_sent + hold + 3.0, "did not stop: {s:?}");
    }
    assert!(peak > 0.3, "moved during the hold: peak {peak}");
    let stopped_at = stopped_at.unwrap();
    // It decelerates once the hold ends (the speed loop brakes in a few tenths of a second).
    assert!(
        stopped_at > t_sent + hold && stopped_at < t_sent + hold + 1.0,
        "stopped at {stopped_at}, sent {t_sent}"
    );
}

/// The observations of a ConnectFleet stream, one at a time.
struct Fleet {
    tx: tokio::sync::mpsc::Sender<pb::ConnectFleetRequest>,
    stream: tonic::Streaming<pb::ConnectFleetResponse>,
    pending: std::collections::VecDeque<pb::FleetObservation>,
}

impl Fleet {
    async fn open(c: &mut Client) -> Fleet {
        let (tx, rx) = tokio::sync::mpsc::channel(16);
        let stream = c
            .connect_fleet(tokio_stream::wrappers::ReceiverStream::new(rx))
            .await
            .unwrap()
            .into_inner();
        Fleet {
            tx,
            stream,
            pending: Default::default(),
        }
    }

    async fn send(&self, request: pb::ConnectFleetRequest) {
        self.tx.send(request).await.unwrap();
    }

    /// The next observation that satisfies `pred` (earlier ones skipped), within 10 s.
    async fn next(&mut self, pred: impl Fn(&pb::FleetObservation) -> bool) -> pb::FleetObservation {
        tokio::time::timeout(Duration::from_secs(10), async {
            loop {
                while let Some(o) = self.pending.pop_front() {
                    if pred(&o) {
                        return o;
                    }
                }
                let m = self.stream.message().await.unwrap().expect("open");
                assert!(!m.observations.is_empty(), "no empty messages");
                self.pending.extend(m.observations);
            }
        })
        .await
        .expect("in time")
    }
}

#[tokio::test]
async fn connect_fleet_streams_many_robots_and_refuses_per_robot() {
    let server = Server::start(BIN).await;
    let mut c = client(server.channel());
    for id in ["a", "b"] {
        let req = pb::SpawnRobotRequest {
            robot_id: id.into(),
            clock: pb::Clock::Realtime as i32,
            ..Default::default()
        };
        spawn(&mut c, req).await;
    }
    spawn(
        &mut c,
        pb::SpawnRobotRequest {
            robot_id: "ls".into(),
            ..Default::default()
        },
    )
    .await;
    let mut fleet = Fleet::open(&mut c).await;
    let sub = |id: &str, include_truth| pb::FleetSubscription {
        robot_id: id.into(),
        include_truth,
    };
    fleet
        .send(pb::ConnectFleetRequest {
            subscribe: vec![
                sub("a", true),
                sub("b", false),
                sub("nobody", false),
                sub("ls", false),
            ],
            // Not subscribed: refused.
            actuations: vec![act("zz", twist(0.1, 0.0, 0.1))],
            ..Default::default()
        })
        .await;
    let mut seen = std::collections::BTreeMap::new();
    while seen.len() < 5 {
        let o = fleet.next(|_| true).await;
        let what = match &o.error {
            Some(e) => format!("{:?}: {}", tonic::Code::from(e.code), e.message),
            None => "observed".to_owned(),
        };
        seen.entry(o.robot_id.clone()).or_insert(what);
    }
    assert_eq!(seen["a"], "observed");
    assert_eq!(seen["b"], "observed");
    assert!(seen["nobody"].starts_with("NotFound"), "{seen:?}");
    assert!(
        seen["ls"].starts_with("FailedPrecondition") && seen["ls"].contains("lock-step"),
        "{seen:?}"
    );
    assert!(
        seen["zz"].starts_with("FailedPrecondition") && seen["zz"].contains("subscribe"),
        "{seen:?}"
    );
    // TRUTH only for the robot that asked.
    let truth = fleet
        .next(|o| {
            o.observation
                .as_ref()
                .is_some_and(|s| s.source() == common::PoseSource::Truth)
        })
        .await;
    assert_eq!(truth.robot_id, "a");
    // Actuations in one message move both robots; a bad one names its field.
    fleet
        .send(pb::ConnectFleetRequest {
            actuations: vec![
                act("a", twist(0.3, 0.0, 1.0)),
                act("b", twist(0.3, 0.0, 0.0)),
                act("b", twist(0.3, 0.0, 1.0)),
            ],
            ..Default::default()
        })
        .await;
    let bad = fleet.next(|o| o.error.is_some()).await;
    assert_eq!(bad.robot_id, "b");
    let e = bad.error.unwrap();
    assert_eq!(e.code, tonic::Code::InvalidArgument as i32);
    assert!(e.message.contains("actuations[1].command.hold"), "{e:?}");
    for id in ["a", "b"] {
        fleet
            .next(|o| {
                o.robot_id == id
                    && o.observation
                        .as_ref()
                        .is_some_and(|s| s.pose.unwrap().x > 0.05)
            })
            .await;
    }
    // Unsubscribed: no more of "b"; deleted: NOT_FOUND for "a".
    fleet
        .send(pb::ConnectFleetRequest {
            unsubscribe: vec!["b".into()],
            ..Default::default()
        })
        .await;
    c.delete_robot(pb::DeleteRobotRequest {
        robot_id: "a".into(),
    })
    .await
    .unwrap();
    let gone = fleet.next(|o| o.robot_id == "a" && o.error.is_some()).await;
    assert_eq!(gone.error.unwrap().code, tonic::Code::NotFound as i32);
    // Nothing from either afterwards (b may still have had a batch in flight: drain).
    tokio::time::sleep(Duration::from_millis(300)).await;
    fleet.pending.clear();
    let quiet = tokio::time::timeout(Duration::from_millis(500), fleet.stream.message()).await;
    assert!(
        quiet.is_err(),
        "no observation after unsubscribing and deleting: {quiet:?}"
    );
}

#[tokio::test]
async fn sigterm_exits_zero_with_a_stream_open() {
    assert_sigterm_with_open_stream(BIN).await;
}

#[tokio::test]
async fn bad_config_exits_64() {
    assert_bad_config_exits_64(BIN, "simulator").await;
}

#[tokio::test]
async fn deadlines_are_enforced() {
    assert_deadlines(BIN).await;
}

#[tokio::test]
async fn load_is_shed() {
    assert_load_shed(BIN, probe).await;
}
