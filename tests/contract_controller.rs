//! Contract tests of `rumbo-controller`, through the real binary.

use pb::controller_service_server::SERVICE_NAME;
use rumbo_contract_tests::*;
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
async fn unimplemented_rpcs_say_so() {
    let server = Server::start(BIN).await;
    let status = client(server.channel())
        .follow(pb::FollowRequest::default())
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
