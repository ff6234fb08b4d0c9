//! Contract tests of `rumbo-gateway`, through the real binary.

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
        ],
    )
    .await;
}

/// With no configuration the gateway serves no robots (auth off, with a warning): every
/// robot RPC answers NOT_FOUND or INVALID_ARGUMENT, none UNIMPLEMENTED.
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
        server.stderr().contains("AUTH IS OFF"),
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
