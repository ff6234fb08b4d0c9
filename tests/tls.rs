//! TLS and mutual TLS on a real binary (`rumbo-gateway`), with certificates made at test
//! time: a CA, a server certificate for `localhost`/127.0.0.1 and client certificates, in a
//! temporary directory.

use std::path::PathBuf;
use std::time::Duration;

use pb::robot_gateway_service_server::SERVICE_NAME;
use rcgen::{
    BasicConstraints, CertificateParams, CertifiedIssuer, DnType, ExtendedKeyUsagePurpose, IsCa,
    KeyPair, KeyUsagePurpose,
};
use rumbo_contract_tests::maps::bench_map;
use rumbo_contract_tests::*;
use rumbo_kit::client::{ClientTls, ConnectError, ConnectOptions, wait_serving};
use rumbo_proto::gateway::v1 as pb;
use tonic::transport::Channel;

const BIN: &str = "rumbo-gateway";
const OBSERVER_TOKEN: &str = "observer-token-0123456789";

/// A CA and the certificates it signed, as PEM files in a temporary directory.
struct Pki {
    dir: tempfile::TempDir,
}

fn make_ca(name: &str) -> CertifiedIssuer<'static, KeyPair> {
    let mut params = CertificateParams::new(Vec::<String>::new()).expect("ca params");
    params.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    params.distinguished_name.push(DnType::CommonName, name);
    params.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    CertifiedIssuer::self_signed(params, KeyPair::generate().expect("ca key")).expect("ca")
}

/// A certificate for `names` signed by `ca`: (certificate PEM, key PEM).
fn make_leaf(
    ca: &CertifiedIssuer<'static, KeyPair>,
    names: &[&str],
    usage: ExtendedKeyUsagePurpose,
) -> (String, String) {
    let mut params =
        CertificateParams::new(names.iter().map(|n| n.to_string()).collect::<Vec<_>>())
            .expect("leaf params");
    params.distinguished_name.push(DnType::CommonName, names[0]);
    params.extended_key_usages = vec![usage];
    let key = KeyPair::generate().expect("leaf key");
    let cert = params.signed_by(&key, &**ca).expect("sign leaf");
    (cert.pem(), key.serialize_pem())
}

impl Pki {
    fn new() -> Self {
        let dir = tempfile::tempdir().expect("pki dir");
        let write = |name: &str, text: &str| std::fs::write(dir.path().join(name), text).unwrap();
        let ca = make_ca("rumbo test CA");
        let other = make_ca("some other CA");
        write("ca.pem", &ca.pem());
        write("other-ca.pem", &other.pem());
        let (cert, key) = make_leaf(
            &ca,
            &["localhost", "127.0.0.1"],
            ExtendedKeyUsagePurpose::ServerAuth,
        );
        write("server.pem", &cert);
        write("server.key", &key);
        let (cert, key) = make_leaf(&ca, &["rumbo-planner"], ExtendedKeyUsagePurpose::ClientAuth);
        write("client.pem", &cert);
        write("client.key", &key);
        let (cert, key) = make_leaf(&other, &["intruder"], ExtendedKeyUsagePurpose::ClientAuth);
        write("intruder.pem", &cert);
        write("intruder.key", &key);
        write("junk.pem", "this is not PEM\n");
        Self { dir }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// `path` as a TOML string.
    fn toml(&self, name: &str) -> String {
        format!("{:?}", self.path(name).display().to_string())
    }

    /// `[server]` with TLS, and mutual TLS when `mutual`.
    fn server_toml(&self, mutual: bool) -> String {
        let mut text = format!(
            "[server]\ntls_cert = {}\ntls_key = {}\n",
            self.toml("server.pem"),
            self.toml("server.key")
        );
        if mutual {
            text.push_str(&format!("tls_client_ca = {}\n", self.toml("ca.pem")));
        }
        text
    }

    /// A client trusting `ca` (file name), with the certificate `identity` (`client` →
    /// `client.pem` + `client.key`) if given.
    fn client(&self, ca: &str, identity: Option<&str>) -> ClientTls {
        ClientTls {
            ca: Some(self.path(ca)),
            domain: None,
            cert: identity.map(|name| self.path(&format!("{name}.pem"))),
            key: identity.map(|name| self.path(&format!("{name}.key"))),
        }
    }
}

/// Connection options that give up quickly (for connections that must fail).
fn quick(tls: ClientTls) -> ConnectOptions {
    ConnectOptions {
        deadline: Duration::from_millis(1500),
        connect_timeout: Duration::from_millis(500),
        tls,
        ..Default::default()
    }
}

/// `address` must not report SERVING to a client with `tls`.
async fn assert_refused(address: &str, tls: ClientTls, what: &str) {
    match wait_serving(address, "", &quick(tls)).await {
        Ok(_) => panic!("{what}: reached {address}"),
        Err(ConnectError::Unreachable { .. } | ConnectError::NotServing { .. }) => {}
        Err(other) => panic!("{what}: unexpected error {other}"),
    }
}

fn gateway(
    channel: Channel,
) -> pb::robot_gateway_service_client::RobotGatewayServiceClient<Channel> {
    pb::robot_gateway_service_client::RobotGatewayServiceClient::new(channel)
}

#[tokio::test]
async fn tls_serves_health_and_reflection_and_refuses_plaintext_and_strangers() {
    let pki = Pki::new();
    let server = Server::start_with(
        BIN,
        StartOptions {
            config_toml: Some(pki.server_toml(false)),
            client_tls: pki.client("ca.pem", None),
            ..Default::default()
        },
    )
    .await;
    assert_serving(&server, SERVICE_NAME).await;
    let services = reflected_services(server.channel()).await;
    assert!(
        services.iter().any(|s| s == SERVICE_NAME),
        "{SERVICE_NAME} missing from {services:?}"
    );
    gateway(server.channel())
        .list_robots(pb::ListRobotsRequest::default())
        .await
        .expect("ListRobots over TLS");

    // The same server as an https:// URI, and by name with `domain`.
    let port = server.address().rsplit_once(':').expect("host:port").1;
    wait_serving(
        &format!("https://127.0.0.1:{port}"),
        "",
        &quick(pki.client("ca.pem", None)),
    )
    .await
    .expect("https:// URI");
    let by_name = ClientTls {
        domain: Some("localhost".into()),
        ..pki.client("ca.pem", None)
    };
    wait_serving(server.address(), "", &quick(by_name))
        .await
        .expect("domain = localhost");

    assert_refused(server.address(), ClientTls::default(), "plaintext client").await;
    assert_refused(
        server.address(),
        pki.client("other-ca.pem", None),
        "client trusting another CA",
    )
    .await;
    let wrong_name = ClientTls {
        domain: Some("planner.example".into()),
        ..pki.client("ca.pem", None)
    };
    assert_refused(
        server.address(),
        wrong_name,
        "client expecting another name",
    )
    .await;
}

#[tokio::test]
async fn mutual_tls_refuses_clients_without_a_certificate_and_composes_with_tokens() {
    let pki = Pki::new();
    let config = format!(
        "{}\n[gateway]\nauth = \"tokens\"\n\n[[gateway.tokens]]\nname = \"watcher\"\nrole = \"observer\"\ntoken = \"{OBSERVER_TOKEN}\"\n",
        pki.server_toml(true)
    );
    let server = Server::start_with(
        BIN,
        StartOptions {
            config_toml: Some(config),
            client_tls: pki.client("ca.pem", Some("client")),
            ..Default::default()
        },
    )
    .await;
    assert_serving(&server, SERVICE_NAME).await;

    assert_refused(
        server.address(),
        pki.client("ca.pem", None),
        "client without a certificate",
    )
    .await;
    assert_refused(
        server.address(),
        pki.client("ca.pem", Some("intruder")),
        "client with a certificate of another CA",
    )
    .await;
    assert_refused(server.address(), ClientTls::default(), "plaintext client").await;

    // The certificate opens the connection; the token still decides what may be done.
    let mut client = gateway(server.channel());
    let mut request = tonic::Request::new(pb::ListRobotsRequest::default());
    request.metadata_mut().insert(
        "authorization",
        format!("Bearer {OBSERVER_TOKEN}").parse().unwrap(),
    );
    client
        .list_robots(request)
        .await
        .expect("ListRobots with an observer token over mutual TLS");
    let status = client
        .list_robots(pb::ListRobotsRequest::default())
        .await
        .expect_err("ListRobots without a token");
    assert_eq!(status.code(), tonic::Code::Unauthenticated, "{status}");
}

#[tokio::test]
async fn bad_tls_settings_exit_64_naming_the_setting() {
    let pki = Pki::new();
    let cases = [
        (
            format!("[server]\ntls_cert = {}\n", pki.toml("server.pem")),
            "server.tls_key",
        ),
        (
            format!("[server]\ntls_key = {}\n", pki.toml("server.key")),
            "server.tls_cert",
        ),
        (
            format!("[server]\ntls_client_ca = {}\n", pki.toml("ca.pem")),
            "server.tls_cert",
        ),
        (
            format!(
                "[server]\ntls_cert = \"/nonexistent/server.pem\"\ntls_key = {}\n",
                pki.toml("server.key")
            ),
            "server.tls_cert",
        ),
        (
            format!(
                "[server]\ntls_cert = {}\ntls_key = {}\n",
                pki.toml("junk.pem"),
                pki.toml("server.key")
            ),
            "server.tls_cert",
        ),
        (
            format!(
                "[server]\ntls_cert = {}\ntls_key = {}\n",
                pki.toml("server.pem"),
                pki.toml("server.pem")
            ),
            "server.tls_key",
        ),
        (
            format!(
                "[server]\ntls_cert = {}\ntls_key = {}\n",
                pki.toml("server.pem"),
                pki.toml("client.key")
            ),
            "server.tls_key",
        ),
        (
            format!(
                "{}tls_client_ca = {}\n",
                pki.server_toml(false),
                pki.toml("junk.pem")
            ),
            "server.tls_client_ca",
        ),
    ];
    for (config, needle) in cases {
        let (status, stderr) = run_to_exit(BIN, &[], Some(&config)).await;
        assert_eq!(status.code(), Some(64), "{config}: {status:?}\n{stderr}");
        assert!(
            stderr.contains(needle),
            "{config}: stderr does not name {needle:?}:\n{stderr}"
        );
    }
}

#[tokio::test]
async fn the_planner_reaches_a_mutual_tls_gateway_with_its_client_certificate() {
    use rumbo_proto::planner::v1 as planner;
    let pki = Pki::new();
    let config = format!(
        "{}\n[gateway]\n[[gateway.tokens]]\nname = \"planner\"\nrole = \"observer\"\ntoken = \"{OBSERVER_TOKEN}\"\n",
        pki.server_toml(true)
    );
    let gateway = Server::start_with(
        BIN,
        StartOptions {
            config_toml: Some(config),
            client_tls: pki.client("ca.pem", Some("client")),
            ..Default::default()
        },
    )
    .await;
    let planner_config = |tls: &str| {
        format!(
            "[planner]\ndata_dir = \"\"\ngateway_address = \"{}\"\ngateway_token = \"{OBSERVER_TOKEN}\"\ngateway_tls = {tls}\n",
            gateway.address()
        )
    };
    let with_cert = format!(
        "{{ ca = {}, cert = {}, key = {} }}",
        pki.toml("ca.pem"),
        pki.toml("client.pem"),
        pki.toml("client.key")
    );
    let without_cert = format!("{{ ca = {} }}", pki.toml("ca.pem"));
    let thesis = bench_map("thesis");
    let request = planner::NavigateRequest {
        robot_id: "ghost".into(),
        map_source: Some(planner::navigate_request::MapSource::Map(
            thesis.map.clone(),
        )),
        goal: Some(thesis.goal),
        ..Default::default()
    };
    // The mission fails at its first step (the pose of an unknown robot); the reason says
    // whether the gateway answered (over mutual TLS, with the caller's token) or could not
    // be reached.
    for (tls, reached) in [(&with_cert, true), (&without_cert, false)] {
        let server = Server::start_with(
            "rumbo-planner",
            StartOptions {
                config_toml: Some(planner_config(tls)),
                ..Default::default()
            },
        )
        .await;
        let mut client =
            planner::planner_service_client::PlannerServiceClient::new(server.channel());
        // The caller's token, which the planner passes on to the gateway
        // (docs/security.md: a service acts with its caller's credentials).
        let mut navigate = tonic::Request::new(request.clone());
        navigate.metadata_mut().insert(
            "authorization",
            format!("Bearer {OBSERVER_TOKEN}").parse().unwrap(),
        );
        let mut events = client.navigate(navigate).await.unwrap().into_inner();
        let first = tokio::time::timeout(
            Duration::from_secs(20),
            futures::StreamExt::next(&mut events),
        )
        .await
        .expect("an event")
        .expect("not the end")
        .expect("an event, not an error");
        match first.event.unwrap().event.unwrap() {
            planner::mission_event::Event::Failed(f) => assert_eq!(
                f.reason.contains("robot \"ghost\" not found"),
                reached,
                "{tls}: {}",
                f.reason
            ),
            other => panic!("expected a failure, got {other:?}"),
        }
    }
}

#[tokio::test]
async fn bad_client_tls_settings_exit_64_naming_the_setting() {
    let pki = Pki::new();
    let cases = [
        (
            "gateway_tls = { ca = \"/nonexistent/ca.pem\" }".to_owned(),
            "planner.gateway_tls.ca",
        ),
        (
            format!(
                "trajectory_tls = {{ ca = {}, cert = {} }}",
                pki.toml("ca.pem"),
                pki.toml("client.pem")
            ),
            "planner.trajectory_tls.key",
        ),
        (
            format!("controller_tls = {{ ca = {} }}", pki.toml("junk.pem")),
            "planner.controller_tls.ca",
        ),
        (
            "controller_tls = { domain = \"pilot.lab\" }".to_owned(),
            "planner.controller_tls.ca",
        ),
        (
            format!(
                "gateway_address = \"http://127.0.0.1:1\"\ngateway_tls = {{ ca = {} }}",
                pki.toml("ca.pem")
            ),
            "planner.gateway_address",
        ),
        (
            "gateway_address = \"https://127.0.0.1:1\"".to_owned(),
            "planner.gateway_tls.ca",
        ),
    ];
    for (settings, needle) in cases {
        let config = format!("[planner]\ndata_dir = \"\"\n{settings}\n");
        let (status, stderr) = run_to_exit("rumbo-planner", &[], Some(&config)).await;
        assert_eq!(status.code(), Some(64), "{config}: {status:?}\n{stderr}");
        assert!(
            stderr.contains(needle),
            "{config}: stderr does not name {needle:?}:\n{stderr}"
        );
    }
}
