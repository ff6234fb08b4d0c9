//! Contract tests of `rumbo-simulator`, through the real binary.

use pb::simulator_service_server::SERVICE_NAME;
use rumbo_contract_tests::*;
use rumbo_proto::simulator::v1 as pb;
use tonic::transport::Channel;

const BIN: &str = "rumbo-simulator";

fn client(channel: Channel) -> pb::simulator_service_client::SimulatorServiceClient<Channel> {
    pb::simulator_service_client::SimulatorServiceClient::new(channel)
}

async fn probe(channel: Channel) -> Result<(), tonic::Status> {
    client(channel)
        .list_robots(pb::ListRobotsRequest {})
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
            "SpawnRobot",
            "DeleteRobot",
            "ListRobots",
            "Reset",
            "Connect",
        ],
    )
    .await;
}

#[tokio::test]
async fn unimplemented_rpcs_say_so() {
    let server = Server::start(BIN).await;
    let status = client(server.channel())
        .reset(pb::ResetRequest::default())
        .await
        .unwrap_err();
    assert_not_yet(status);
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
