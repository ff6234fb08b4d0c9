//! Contract checks every service shares: health, reflection, shutdown, configuration,
//! deadlines and load shedding — each through the real binary.

use std::time::{Duration, Instant};

use futures::StreamExt;
use prost::Message;
use tonic::Code;
use tonic::transport::Channel;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;
use tonic_health::pb::{HealthCheckRequest, HealthCheckResponse};
use tonic_reflection::pb::v1 as refl;
use tonic_reflection::pb::v1alpha as refl_alpha;

use crate::{Server, StartOptions, run_to_exit};

/// Health answers SERVING for the server and for `service`.
pub async fn assert_serving(server: &Server, service: &str) {
    let mut health = HealthClient::new(server.channel());
    for name in ["", service] {
        let reply = health
            .check(HealthCheckRequest {
                service: name.into(),
            })
            .await
            .unwrap_or_else(|s| panic!("health check {name:?}: {s}"));
        assert_eq!(
            reply.get_ref().status(),
            ServingStatus::Serving,
            "service {name:?}"
        );
    }
    let unknown = health
        .check(HealthCheckRequest {
            service: "no.such.Service".into(),
        })
        .await
        .unwrap_err();
    assert_eq!(unknown.code(), Code::NotFound);
}

async fn reflect_v1(
    channel: Channel,
    request: refl::server_reflection_request::MessageRequest,
) -> refl::server_reflection_response::MessageResponse {
    let mut client = refl::server_reflection_client::ServerReflectionClient::new(channel);
    let request = refl::ServerReflectionRequest {
        host: String::new(),
        message_request: Some(request),
    };
    let mut replies = client
        .server_reflection_info(tokio_stream::once(request))
        .await
        .expect("reflection v1 call")
        .into_inner();
    let reply = replies
        .next()
        .await
        .expect("a reflection reply")
        .expect("reflection reply ok");
    reply.message_response.expect("reflection reply body")
}

/// The services listed by reflection v1.
pub async fn reflected_services(channel: Channel) -> Vec<String> {
    use refl::server_reflection_request::MessageRequest;
    use refl::server_reflection_response::MessageResponse;
    match reflect_v1(channel, MessageRequest::ListServices(String::new())).await {
        MessageResponse::ListServicesResponse(list) => {
            list.service.into_iter().map(|s| s.name).collect()
        }
        other => panic!("unexpected reflection reply {other:?}"),
    }
}

/// The RPC names of `service` (fully qualified), read from reflection v1 descriptors alone.
pub async fn reflected_methods(channel: Channel, service: &str) -> Vec<String> {
    use refl::server_reflection_request::MessageRequest;
    use refl::server_reflection_response::MessageResponse;
    let files = match reflect_v1(
        channel,
        MessageRequest::FileContainingSymbol(service.into()),
    )
    .await
    {
        MessageResponse::FileDescriptorResponse(files) => files.file_descriptor_proto,
        other => panic!("unexpected reflection reply {other:?}"),
    };
    let (package, name) = service.rsplit_once('.').expect("qualified name");
    for bytes in files {
        let file = prost_types::FileDescriptorProto::decode(bytes.as_slice()).expect("descriptor");
        if file.package() != package {
            continue;
        }
        if let Some(svc) = file.service.iter().find(|s| s.name() == name) {
            return svc.method.iter().map(|m| m.name().to_owned()).collect();
        }
    }
    panic!("reflection has no descriptor for {service}");
}

/// Reflection (v1 and v1alpha) lists `service` with exactly `rpcs`, plus health.
pub async fn assert_reflection(server: &Server, service: &str, rpcs: &[&str]) {
    let services = reflected_services(server.channel()).await;
    assert!(
        services.iter().any(|s| s == service),
        "{service} missing from {services:?}"
    );
    assert!(
        services.iter().any(|s| s == "grpc.health.v1.Health"),
        "health missing from {services:?}"
    );
    let mut methods = reflected_methods(server.channel(), service).await;
    methods.sort();
    let mut expected: Vec<String> = rpcs.iter().map(|s| s.to_string()).collect();
    expected.sort();
    assert_eq!(methods, expected, "RPCs of {service}");

    // v1alpha, as older grpcurl and Postman use.
    use refl_alpha::server_reflection_request::MessageRequest;
    use refl_alpha::server_reflection_response::MessageResponse;
    let mut client =
        refl_alpha::server_reflection_client::ServerReflectionClient::new(server.channel());
    let request = refl_alpha::ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::ListServices(String::new())),
    };
    let mut replies = client
        .server_reflection_info(tokio_stream::once(request))
        .await
        .expect("v1alpha")
        .into_inner();
    match replies
        .next()
        .await
        .expect("reply")
        .expect("ok")
        .message_response
    {
        Some(MessageResponse::ListServicesResponse(list)) => {
            assert!(
                list.service.iter().any(|s| s.name == service),
                "v1alpha lacks {service}"
            )
        }
        other => panic!("unexpected v1alpha reply {other:?}"),
    }
}

/// Opens a health `Watch` stream and returns it after its first (SERVING) message.
async fn open_watch(channel: Channel) -> tonic::Streaming<HealthCheckResponse> {
    let mut health = HealthClient::new(channel);
    let request = tonic::Request::new(HealthCheckRequest {
        service: String::new(),
    });
    let mut stream = health.watch(request).await.expect("watch").into_inner();
    let first = stream
        .next()
        .await
        .expect("first watch message")
        .expect("watch ok");
    assert_eq!(first.status(), ServingStatus::Serving);
    stream
}

/// SIGTERM ends the process with code 0 even with streams open (which never end by
/// themselves, so an exit proves the drain does not wait for them), and the open streams
/// end (they are not left hanging). The 30 s limit only catches a hang; how fast the drain
/// is belongs to a benchmark.
pub async fn assert_sigterm_with_open_stream(binary: &str) {
    let mut server = Server::start(binary).await;
    let mut watch = open_watch(server.channel()).await;
    // A reflection stream left open too (it is counted by the load-shed layer).
    let (_tx, rx) = tokio::sync::mpsc::channel::<refl::ServerReflectionRequest>(1);
    let mut client = refl::server_reflection_client::ServerReflectionClient::new(server.channel());
    let _reflection = client
        .server_reflection_info(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .expect("reflection stream");

    server.terminate();
    let status = server.wait_exit(Duration::from_secs(30)).await;
    let status = status.unwrap_or_else(|| {
        panic!(
            "{binary} still running 30 s after SIGTERM; stderr:\n{}",
            server.stderr()
        )
    });
    assert!(
        status.success(),
        "{binary} exited with {status:?}; stderr:\n{}",
        server.stderr()
    );
    // The watch stream saw NOT_SERVING or an error/end, never more SERVING forever.
    let ended = tokio::time::timeout(Duration::from_secs(2), async {
        while let Some(item) = watch.next().await {
            match item {
                Ok(msg) if msg.status() == ServingStatus::NotServing => continue,
                Ok(msg) => panic!("unexpected watch message after SIGTERM: {msg:?}"),
                Err(_) => return,
            }
        }
    })
    .await;
    assert!(ended.is_ok(), "the open stream did not end after SIGTERM");
}

/// A bad configuration (file or flag) prints what is wrong and exits 64.
pub async fn assert_bad_config_exits_64(binary: &str, section: &str) {
    let cases: Vec<(Vec<&str>, Option<String>, &str)> = vec![
        (vec!["--listen", "not-an-address"], None, "server.listen"),
        (
            vec![],
            Some("[server]\nmax_concurrent_requests = 0\n".into()),
            "server.max_concurrent_requests",
        ),
        (
            vec![],
            Some("[server]\nmax_deadline = \"soon\"\n".into()),
            "server.max_deadline",
        ),
        (
            vec![],
            Some(format!("[{section}]\nno_such_setting = 1\n")),
            section,
        ),
        (vec![], Some("[nonsense]\n".into()), "nonsense"),
        (
            vec!["--config", "/nonexistent/rumbo.toml"],
            None,
            "--config",
        ),
        (vec!["--no-such-flag"], None, "--no-such-flag"),
    ];
    for (args, config, needle) in cases {
        let (status, stderr) = run_to_exit(binary, &args, config.as_deref()).await;
        assert_eq!(
            status.code(),
            Some(64),
            "{binary} {args:?} {config:?}: {status:?}\n{stderr}"
        );
        assert!(
            stderr.contains(needle),
            "{binary} {args:?} {config:?}: stderr does not name {needle:?}:\n{stderr}"
        );
    }
}

/// The deadline layer: a caller's grpc-timeout ends a stream with DEADLINE_EXCEEDED; the
/// configured maximum does the same without a grpc-timeout. The client is a
/// [`crate::RawChannel`], so the DEADLINE_EXCEEDED can only come from the server, and
/// it cannot come before the 300 ms have passed (the server's timer starts when the
/// request arrives, after the client's clock started).
pub async fn assert_deadlines(binary: &str) {
    let server = Server::start(binary).await;
    let (raw, origin) = crate::raw_channel(server.address());
    let mut health = HealthClient::with_origin(raw, origin);
    let started = Instant::now();
    let request = crate::with_grpc_timeout(
        HealthCheckRequest {
            service: String::new(),
        },
        "300m",
    );
    let mut watch = health.watch(request).await.expect("watch").into_inner();
    let first = watch
        .next()
        .await
        .expect("first watch message")
        .expect("watch ok");
    assert_eq!(first.status(), ServingStatus::Serving);
    let err = watch
        .next()
        .await
        .expect("stream ended without a status")
        .expect_err("stream should fail");
    assert_eq!(err.code(), Code::DeadlineExceeded, "{err}");
    let elapsed = started.elapsed();
    assert!(
        elapsed >= Duration::from_millis(300),
        "the 300 ms deadline fired early, after {elapsed:?}"
    );

    let capped = Server::start_with(
        binary,
        StartOptions {
            config_toml: Some("[server]\nmax_deadline = 0.3\n".into()),
            ..Default::default()
        },
    )
    .await;
    let mut watch = open_watch(capped.channel()).await;
    let err = watch
        .next()
        .await
        .expect("stream ended without a status")
        .expect_err("stream should fail");
    assert_eq!(err.code(), Code::DeadlineExceeded, "{err}");
    assert!(err.message().contains("0.300"), "{}", err.message());
}

/// The load-shed layer: with max_concurrent_requests = 1 and one stream open, another RPC
/// (`probe`) is answered RESOURCE_EXHAUSTED while health still answers; once the stream
/// closes, the permit is free again.
pub async fn assert_load_shed<F, Fut>(binary: &str, probe: F)
where
    F: Fn(Channel) -> Fut,
    Fut: std::future::Future<Output = Result<(), tonic::Status>>,
{
    let server = Server::start_with(
        binary,
        StartOptions {
            config_toml: Some("[server]\nmax_concurrent_requests = 1\n".into()),
            ..Default::default()
        },
    )
    .await;
    let (tx, rx) = tokio::sync::mpsc::channel::<refl::ServerReflectionRequest>(1);
    let mut client = refl::server_reflection_client::ServerReflectionClient::new(server.channel());
    let open = client
        .server_reflection_info(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .expect("reflection stream");

    let shed = probe(server.channel())
        .await
        .expect_err("probe should be shed");
    assert_eq!(shed.code(), Code::ResourceExhausted, "{shed}");
    assert!(
        shed.message().contains("max_concurrent_requests"),
        "{}",
        shed.message()
    );
    let mut health = HealthClient::new(server.channel());
    let reply = health
        .check(HealthCheckRequest {
            service: String::new(),
        })
        .await
        .expect("health is exempt");
    assert_eq!(reply.get_ref().status(), ServingStatus::Serving);

    drop(tx);
    drop(open);
    // The permit is released when the stream's body ends; poll briefly for it.
    let give_up = Instant::now() + Duration::from_secs(5);
    loop {
        match probe(server.channel()).await {
            Err(s) if s.code() == Code::ResourceExhausted && Instant::now() < give_up => {
                tokio::time::sleep(Duration::from_millis(10)).await
            }
            Err(s) if s.code() == Code::ResourceExhausted => panic!("permit never released"),
            _ => break,
        }
    }
}

/// `status` is UNIMPLEMENTED and says which issue tracks it.
pub fn assert_not_yet(status: tonic::Status) {
    assert_eq!(status.code(), Code::Unimplemented, "{status}");
    assert!(
        status.message().contains("not implemented yet"),
        "{}",
        status.message()
    );
}

/// A loopback address nothing listens on (a port the OS just gave and took back): for
/// peers that must be unreachable.
pub fn unreachable_address() -> std::net::SocketAddr {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free loopback port")
}

/// What one run of the `rumbo` command line printed and how it ended.
pub struct CliOutput {
    /// Whether it exited 0.
    pub ok: bool,
    /// Its exit code (none when killed by a signal).
    pub code: Option<i32>,
    /// Standard output.
    pub stdout: String,
    /// Standard error.
    pub stderr: String,
}

/// Runs the `rumbo` binary with `args`, without the caller's RUMBO_PLANNER, RUMBO_GATEWAY
/// and RUMBO_TOKEN, and waits for it.
pub async fn rumbo_cli(args: &[&str]) -> CliOutput {
    let out = tokio::process::Command::new(crate::binary("rumbo"))
        .args(args)
        .env_remove("RUMBO_PLANNER")
        .env_remove("RUMBO_GATEWAY")
        .env_remove("RUMBO_TOKEN")
        .output()
        .await
        .expect("the rumbo binary runs");
    CliOutput {
        ok: out.status.success(),
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// The first of 5 consecutive free ports on 127.0.0.1 (`rumbo up --base-port`).
pub fn free_base_port() -> u16 {
    use std::net::TcpListener;
    for _ in 0..200 {
        let probe = TcpListener::bind("127.0.0.1:0").unwrap();
        let base = probe.local_addr().unwrap().port();
        drop(probe);
        if base > 65530 {
            continue;
        }
        if (0..5).all(|i| TcpListener::bind(("127.0.0.1", base + i)).is_ok()) {
            return base;
        }
    }
    panic!("no 5 consecutive free ports");
}

/// `rumbo up` with `args` (killed on drop), once it has said it is up (within 60 s), and
/// what it printed until then; the rest of its output is drained.
pub async fn rumbo_up<I, S>(args: I) -> (tokio::process::Child, String)
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    use tokio::io::{AsyncBufReadExt, BufReader};
    let mut up = tokio::process::Command::new(crate::binary("rumbo"))
        .arg("up")
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(up.stdout.take().unwrap()).lines();
    let mut seen = String::new();
    tokio::time::timeout(Duration::from_secs(60), async {
        while let Ok(Some(line)) = lines.next_line().await {
            seen.push_str(&line);
            seen.push('\n');
            if line.starts_with("Ctrl-C stops all") {
                return;
            }
        }
        panic!("rumbo up ended before it was up:\n{seen}");
    })
    .await
    .unwrap_or_else(|_| panic!("rumbo up was not up within 60 s"));
    tokio::spawn(async move { while let Ok(Some(_)) = lines.next_line().await {} });
    (up, seen)
}
