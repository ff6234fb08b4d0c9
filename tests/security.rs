//! Issue #19 through the real binaries: a stack whose gateway, controller, planner and
//! navigator share one `[auth]` table. Every row of the issue's table is refused; a
//! controller acts for its caller with the caller's own identity (an observer's Follow is
//! refused, a pilot's is accepted and the lease names the pilot); per-robot rights;
//! malformed credentials. Recording paths: tests/recording.rs.

#[path = "e2e_stack.rs"]
mod stack;

use rumbo_contract_tests::*;
use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as ctl;
use rumbo_proto::gateway::v1 as gw;
use rumbo_proto::planner::v1 as plan;
use rumbo_proto::simulator::v1 as sim;
use stack::{PILOT_TOKEN, Stack, StackOptions, line, robot};
use tonic::{Code, Request};

const OBSERVER: &str = "observer-token-0123";
const BOB: &str = "bob-token-0123456";
const MAPS: &str = "maps-admin-token-0123";
const SERVICE: &str = "controller-service-token";

/// One table for every service: alice (the stack's pilot token) may drive amigo only,
/// bob other robots, the screen only watches, the map keeper edits maps, and the
/// controller's own identity may act for others.
fn auth_table() -> String {
    format!(
        r#"[auth]
[[auth.tokens]]
name = "alice"
role = "pilot"
token = "{PILOT_TOKEN}"
robots = ["amigo"]
[[auth.tokens]]
name = "bob"
role = "pilot"
token = "{BOB}"
robots = ["elsewhere"]
[[auth.tokens]]
name = "screen"
role = "observer"
token = "{OBSERVER}"
[[auth.tokens]]
name = "map-keeper"
role = "admin"
token = "{MAPS}"
[[auth.tokens]]
name = "rumbo-controller"
role = "pilot"
token = "{SERVICE}"
acts_for = true
"#
    )
}

fn with<T>(message: T, token: Option<&str>) -> Request<T> {
    let mut request = Request::new(message);
    if let Some(token) = token {
        request
            .metadata_mut()
            .insert("authorization", format!("Bearer {token}").parse().unwrap());
    }
    request
}

fn raw<T>(message: T, header: &str) -> Request<T> {
    let mut request = Request::new(message);
    request
        .metadata_mut()
        .insert("authorization", header.parse().unwrap());
    request
}

fn follow(robot: &str) -> ctl::FollowRequest {
    ctl::FollowRequest {
        robot_id: robot.into(),
        trajectory: Some(line(0.2, 3.0)),
        rate_hz: 10.0,
        ..Default::default()
    }
}

fn map() -> common::Map {
    let v = |x, y| common::Vec2 { x, y };
    common::Map {
        id: "room".into(),
        bounds: Some(common::Polygon {
            points: vec![v(-3.0, -3.0), v(3.0, -3.0), v(3.0, 3.0), v(-3.0, 3.0)],
        }),
        obstacles: vec![],
    }
}

#[tokio::test]
async fn every_service_knows_its_caller_and_acts_with_the_caller_s_authority() {
    let robots = [robot("amigo", sim::Clock::Lockstep, (0.0, 0.0, 0.0))];
    let stack = Stack::start_with(
        &robots,
        StackOptions {
            auth_toml: Some(auth_table()),
            controller_toml: format!("gateway_token = \"{SERVICE}\"\n"),
            ..Default::default()
        },
    )
    .await;
    let trajectory = Server::start_with(
        "rumbo-trajectory",
        StartOptions {
            config_toml: Some(auth_table()),
            ..Default::default()
        },
    )
    .await;
    let planner_server = Server::start_with(
        "rumbo-planner",
        StartOptions {
            config_toml: Some(format!(
                "{}[planner]\ntrajectory_address = \"{}\"\ncontroller_address = \"{}\"\ngateway_address = \"{}\"\ngateway_token = \"{SERVICE}\"\n",
                auth_table(),
                trajectory.address(),
                stack.controller.address(),
                stack.gateway.as_ref().unwrap().address(),
            )),
            ..Default::default()
        },
    )
    .await;
    let mut gateway = stack.gateway();
    let mut controller = stack.controller();
    let mut planner =
        plan::planner_service_client::PlannerServiceClient::new(planner_server.channel());

    // The issue's table, every row refused.
    let status = gateway
        .acquire_lease(with(
            gw::AcquireLeaseRequest {
                robot_id: "amigo".into(),
                holder: "me".into(),
                ttl: 1.0,
            },
            None,
        ))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::Unauthenticated, "{status}");
    let status = controller
        .follow(with(follow("amigo"), None))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::Unauthenticated, "{status}");
    let status = controller
        .follow(with(follow("amigo"), Some(OBSERVER)))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::PermissionDenied, "{status}");
    assert!(status.message().contains("needs role pilot"), "{status}");
    let navigate = plan::NavigateRequest {
        robot_id: "amigo".into(),
        map_source: Some(plan::navigate_request::MapSource::Map(map())),
        goal: Some(common::Vec2 { x: 1.0, y: 0.0 }),
        ..Default::default()
    };
    let status = planner
        .navigate(with(navigate.clone(), None))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::Unauthenticated, "{status}");
    let status = planner
        .navigate(with(navigate.clone(), Some(OBSERVER)))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::PermissionDenied, "{status}");
    for (token, want) in [
        (None, Code::Unauthenticated),
        (Some(PILOT_TOKEN), Code::PermissionDenied),
    ] {
        let status = planner
            .put_map(with(plan::PutMapRequest { map: Some(map()) }, token))
            .await
            .unwrap_err();
        assert_eq!(status.code(), want, "{status}");
        let status = planner
            .delete_map(with(
                plan::DeleteMapRequest {
                    map_id: "room".into(),
                },
                token,
            ))
            .await
            .unwrap_err();
        assert_eq!(status.code(), want, "{status}");
    }
    planner
        .put_map(with(plan::PutMapRequest { map: Some(map()) }, Some(MAPS)))
        .await
        .expect("the map keeper edits maps");

    // Per-robot rights: bob may not drive amigo, through the controller or the planner.
    let status = controller
        .follow(with(follow("amigo"), Some(BOB)))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::PermissionDenied, "{status}");
    assert!(status.message().contains("\"amigo\""), "{status}");
    let status = planner
        .navigate(with(navigate.clone(), Some(BOB)))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::PermissionDenied, "{status}");
    // ...nor the gateway's lease itself.
    let status = gateway
        .acquire_lease(with(
            gw::AcquireLeaseRequest {
                robot_id: "amigo".into(),
                holder: "bob".into(),
                ttl: 1.0,
            },
            Some(BOB),
        ))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::PermissionDenied, "{status}");

    // Malformed credentials: UNAUTHENTICATED saying what is wrong.
    for (header, says) in [
        ("Bearer", "Bearer <token>"),
        ("Basic YWxpY2U6cHc=", "Bearer scheme"),
        ("Bearer not-a-known-token", "unknown token"),
    ] {
        let status = controller
            .follow(raw(follow("amigo"), header))
            .await
            .unwrap_err();
        assert_eq!(status.code(), Code::Unauthenticated, "{header}: {status}");
        assert!(status.message().contains(says), "{header}: {status}");
    }
    // A person may not claim to act for another.
    let mut claim = with(follow("amigo"), Some(BOB));
    claim
        .metadata_mut()
        .insert("x-rumbo-on-behalf-of", "alice".parse().unwrap());
    let status = controller.follow(claim).await.unwrap_err();
    assert_eq!(status.code(), Code::PermissionDenied, "{status}");

    // Alice's Follow is accepted and the gateway's lease names her.
    let mut stream = controller
        .follow(with(follow("amigo"), Some(PILOT_TOKEN)))
        .await
        .expect("alice drives amigo")
        .into_inner();
    stream
        .message()
        .await
        .expect("feedback")
        .expect("a message");
    let robots = gateway
        .list_robots(with(gw::ListRobotsRequest::default(), Some(OBSERVER)))
        .await
        .unwrap()
        .into_inner()
        .robots;
    let holder = &robots[0].lease_holder;
    assert!(
        holder.contains("for alice") && holder.starts_with("rumbo-controller"),
        "{holder:?}"
    );
    drop(stream);

    // Alice's mission through the planner: the planner forwards her token to the
    // navigator, the pilot and the gateway.
    let mut events = planner
        .navigate(with(
            plan::NavigateRequest {
                map_source: Some(plan::navigate_request::MapSource::MapId("room".into())),
                ..navigate
            },
            Some(PILOT_TOKEN),
        ))
        .await
        .expect("alice's mission")
        .into_inner();
    let mut last = None;
    while let Some(e) = events.message().await.expect("events") {
        last = e.event.and_then(|e| e.event);
    }
    assert!(
        matches!(last, Some(plan::mission_event::Event::Arrived(_))),
        "{last:?}\nplanner: {}",
        stack.controller.stderr()
    );
}

/// A controller whose own auth is off still cannot drive a guarded gateway's robot for an
/// anonymous caller: it forwards the caller's (absent) credentials, never its own token,
/// and the gateway's verdict reaches the caller with the gateway's code.
#[tokio::test]
async fn a_controller_with_auth_off_passes_the_gateway_s_verdict_on() {
    let robots = [robot("amigo", sim::Clock::Lockstep, (0.0, 0.0, 0.0))];
    let stack = Stack::start_with(
        &robots,
        StackOptions {
            auth_toml: Some(auth_table()),
            ..Default::default()
        },
    )
    .await;
    let open = Server::start_with(
        "rumbo-controller",
        StartOptions {
            config_toml: Some(format!(
                "[auth]\nmode = \"off\"\n[controller]\ngateway_address = \"{}\"\ngateway_token = \"{SERVICE}\"\n",
                stack.gateway.as_ref().unwrap().address()
            )),
            ..Default::default()
        },
    )
    .await;
    let mut controller =
        ctl::controller_service_client::ControllerServiceClient::new(open.channel());
    for (token, want) in [
        (None, Code::Unauthenticated),
        (Some(OBSERVER), Code::PermissionDenied),
        (Some(BOB), Code::PermissionDenied),
    ] {
        let status = controller
            .follow(with(follow("amigo"), token))
            .await
            .unwrap_err();
        assert_eq!(status.code(), want, "{token:?}: {status}");
        assert!(status.message().contains("the gateway"), "{status}");
    }
    controller
        .follow(with(follow("amigo"), Some(PILOT_TOKEN)))
        .await
        .expect("alice's own token drives amigo through it");
}
