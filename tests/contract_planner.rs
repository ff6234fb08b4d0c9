//! Contract tests of `rumbo-planner`, through the real binary.

use pb::planner_service_server::SERVICE_NAME;
use rumbo_contract_tests::*;
use rumbo_proto::planner::v1 as pb;
use tonic::transport::Channel;

const BIN: &str = "rumbo-planner";

fn client(channel: Channel) -> pb::planner_service_client::PlannerServiceClient<Channel> {
    pb::planner_service_client::PlannerServiceClient::new(channel)
}

async fn probe(channel: Channel) -> Result<(), tonic::Status> {
    client(channel)
        .list_maps(pb::ListMapsRequest {})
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
            "PutMap",
            "GetMap",
            "ListMaps",
            "DeleteMap",
            "Plan",
            "Navigate",
        ],
    )
    .await;
}

#[tokio::test]
async fn unimplemented_rpcs_say_so() {
    let server = Server::start(BIN).await;
    let status = client(server.channel())
        .navigate(pb::NavigateRequest::default())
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
    assert_bad_config_exits_64(BIN, "planner").await;
}

#[tokio::test]
async fn deadlines_are_enforced() {
    assert_deadlines(BIN).await;
}

#[tokio::test]
async fn load_is_shed() {
    assert_load_shed(BIN, probe).await;
}
