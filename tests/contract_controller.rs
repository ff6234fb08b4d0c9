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

#[tokio::test]
async fn follow_is_not_yet() {
    // Follow needs the gateway (issue #7's second part).
    let server = Server::start(BIN).await;
    let status = client(server.channel())
        .follow(pb::FollowRequest::default())
        .await
        .unwrap_err();
    assert_not_yet(status);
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
            .step(step_request(spec.clone()))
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
    let first = c
        .step(step_request(spec.clone()))
        .await
        .unwrap()
        .into_inner();
    let s1 = first.state.unwrap();
    // xi starts at the reference speed.
    assert!(s1.initialized && (s1.xi - 0.3).abs() < 0.3 * 0.1 * 10.0);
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
    assert!(p1.v.is_finite() && p1.omega.is_finite() && p1.v != 0.25);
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
