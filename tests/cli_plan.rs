//! `rumbo plan`, `rumbo maps` and `rumbo robots` through the real binaries: a real
//! `rumbo-planner` on an ephemeral port, the `rumbo` binary as a user runs it.

use std::net::TcpListener;
use std::path::{Path, PathBuf};

use rumbo_contract_tests::{Server, StartOptions, binary};
use tokio::process::Command;

/// The thesis map's shortest path for a point robot (the oracle of crates/geometry).
const THESIS_LENGTH: f64 = 2.2994373774267745;

fn thesis_map() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/maps/thesis.json")
}

async fn planner(dir: &Path) -> Server {
    Server::start_with(
        "rumbo-planner",
        StartOptions {
            config_toml: Some(format!("[planner]\ndata_dir = {:?}\n", dir.join("maps"))),
            ..Default::default()
        },
    )
    .await
}

use rumbo_contract_tests::{CliOutput as Out, rumbo_cli as rumbo};

/// Runs `rumbo` with its standard output a pipe whose reading end is closed before the
/// command can write (what `rumbo ... | head -1` does to the rest of the output): every
/// write then fails with EPIPE.
async fn rumbo_into_a_closed_pipe(args: &[&str]) -> Out {
    let mut child = Command::new(binary("rumbo"))
        .args(args)
        .env_remove("RUMBO_PLANNER")
        .env_remove("RUMBO_GATEWAY")
        .env_remove("RUMBO_TOKEN")
        .env("RUST_BACKTRACE", "1")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take().expect("piped"));
    let out = child.wait_with_output().await.unwrap();
    Out {
        ok: out.status.success(),
        code: out.status.code(),
        stdout: String::new(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// A loopback address that nothing listens on (bound, then released).
fn dead_address() -> String {
    let probe = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = probe.local_addr().unwrap();
    drop(probe);
    addr.to_string()
}

fn svg_texts(svg: &str) -> Vec<String> {
    let doc = roxmltree::Document::parse(svg)
        .unwrap_or_else(|e| panic!("SVG is not well-formed XML: {e}"));
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or("").trim().to_owned())
        .collect()
}

#[tokio::test]
async fn plan_on_the_thesis_map_prints_json_and_draws_the_workspace() {
    let dir = tempfile::tempdir().unwrap();
    let server = planner(dir.path()).await;
    let svg_path = dir.path().join("thesis.svg");
    let map = thesis_map();
    let out = rumbo(&[
        "plan",
        "--map",
        map.to_str().unwrap(),
        "--planner",
        server.address(),
        "--json",
        "--svg",
        svg_path.to_str().unwrap(),
    ])
    .await;
    assert!(out.ok, "rumbo plan failed: {}\n{}", out.stderr, out.stdout);
    let doc: serde_json::Value = serde_json::from_str(&out.stdout)
        .unwrap_or_else(|e| panic!("stdout is not one JSON document ({e}):\n{}", out.stdout));
    assert_eq!(doc["outcome"], "FOUND");
    let length = doc["path"]["length"].as_f64().unwrap();
    assert!((length - THESIS_LENGTH).abs() < 1e-9, "length {length}");
    // Start and goal came from the file.
    assert_eq!(doc["start"], serde_json::json!([1.2, 0.0]));
    assert_eq!(doc["goal"], serde_json::json!([-1.0, 0.0]));
    let waypoints = doc["path"]["waypoints"].as_array().unwrap();
    assert!(
        waypoints.len() >= 3,
        "the straight line is blocked: {waypoints:?}"
    );
    // The waypoints add up to the length.
    let walked: f64 = waypoints
        .windows(2)
        .map(|w| {
            let (a, b) = (&w[0], &w[1]);
            let dx = b[0].as_f64().unwrap() - a[0].as_f64().unwrap();
            let dy = b[1].as_f64().unwrap() - a[1].as_f64().unwrap();
            dx.hypot(dy)
        })
        .sum();
    assert!((walked - length).abs() < 1e-9, "{walked} vs {length}");
    assert_eq!(doc["inflated_obstacles"].as_array().unwrap().len(), 2);
    // The mesh searched; the figure asked for the graph, so it was built too.
    assert_eq!(doc["algorithm"], "mesh");
    assert_eq!(doc["stats"]["algorithm"], "mesh");
    assert!(doc["stats"]["mesh_triangles"].as_u64().unwrap() > 0);
    assert!(doc["stats"]["nodes"].as_u64().unwrap() >= 6);
    assert!(doc["stats"]["graph_time"].as_f64().unwrap() > 0.0);

    let svg = std::fs::read_to_string(&svg_path).expect("the SVG was written");
    let texts = svg_texts(&svg);
    for label in [
        "x (m)",
        "y (m)",
        "path",
        "obstacle",
        "visibility graph",
        "start",
        "goal",
    ] {
        assert!(
            texts.iter().any(|t| t == label),
            "no {label:?} in the figure: {texts:?}"
        );
    }
}

#[tokio::test]
async fn plan_prints_text_and_the_three_algorithms_agree() {
    let dir = tempfile::tempdir().unwrap();
    let server = planner(dir.path()).await;
    let map = thesis_map();
    let mut lengths = Vec::new();
    for algorithm in ["mesh", "dijkstra", "a-star"] {
        let out = rumbo(&[
            "plan",
            "--map",
            map.to_str().unwrap(),
            "--planner",
            server.address(),
            "--algorithm",
            algorithm,
            "--footprint",
            "square:0.18",
            "--margin",
            "0.02",
            "--from",
            "1.2,0",
            "--to=-1,0",
        ])
        .await;
        assert!(out.ok, "{}\n{}", out.stderr, out.stdout);
        let line = out
            .stdout
            .lines()
            .find(|l| l.starts_with("path: "))
            .unwrap_or_else(|| panic!("no path line:\n{}", out.stdout));
        let length: f64 = line["path: ".len()..]
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(
            out.stdout.contains("start") && out.stdout.contains("goal"),
            "{}",
            out.stdout
        );
        assert!(
            out.stdout.contains(&format!("expanded by {algorithm}")),
            "{}",
            out.stdout
        );
        lengths.push(length);
    }
    assert!((lengths[0] - lengths[1]).abs() < 1e-9, "{lengths:?}");
    assert!((lengths[0] - lengths[2]).abs() < 1e-9, "{lengths:?}");
    assert!(
        lengths[0] > THESIS_LENGTH,
        "a grown robot takes a longer way: {lengths:?}"
    );
}

#[tokio::test]
async fn maps_put_list_get_delete_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let server = planner(dir.path()).await;
    let addr = server.address();
    let map = thesis_map();

    let out = rumbo(&[
        "maps",
        "put",
        map.to_str().unwrap(),
        "--id",
        "lab",
        "--planner",
        addr,
    ])
    .await;
    assert!(out.ok, "{}", out.stderr);
    assert!(out.stdout.contains("stored map lab"), "{}", out.stdout);
    assert!(
        out.stdout.contains("2 obstacles, 6 vertices"),
        "{}",
        out.stdout
    );

    let out = rumbo(&["maps", "list", "--planner", addr]).await;
    assert!(out.ok, "{}", out.stderr);
    assert!(
        out.stdout.lines().any(|l| l.starts_with("lab ")),
        "{}",
        out.stdout
    );

    let out = rumbo(&["maps", "list", "--json", "--planner", addr]).await;
    let listed: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    assert_eq!(listed["maps"][0]["id"], "lab");
    assert_eq!(listed["maps"][0]["obstacle_count"], 2);

    // get --json prints the rumbo map format, which put reads back.
    let out = rumbo(&["maps", "get", "lab", "--json", "--planner", addr]).await;
    assert!(out.ok, "{}", out.stderr);
    let got: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    assert_eq!(got["id"], "lab");
    assert_eq!(got["bounds"].as_array().unwrap().len(), 4);
    assert_eq!(got["obstacles"].as_array().unwrap().len(), 2);
    assert_eq!(got["obstacles"][0]["points"].as_array().unwrap().len(), 3);
    let copy = dir.path().join("copy.json");
    std::fs::write(&copy, &out.stdout).unwrap();
    let out = rumbo(&["maps", "put", copy.to_str().unwrap(), "--planner", addr]).await;
    assert!(out.ok, "{}", out.stderr);
    assert!(
        out.stdout.contains("stored map lab"),
        "the id comes from the file: {}",
        out.stdout
    );

    // Plan on the stored map.
    let out = rumbo(&[
        "plan",
        "--map-id",
        "lab",
        "--from",
        "1.2,0",
        "--to=-1,0",
        "--json",
        "--planner",
        addr,
    ])
    .await;
    assert!(out.ok, "{}", out.stderr);
    let doc: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    assert!((doc["path"]["length"].as_f64().unwrap() - THESIS_LENGTH).abs() < 1e-9);

    let out = rumbo(&["maps", "get", "lab", "--planner", addr]).await;
    assert!(out.ok && out.stdout.contains("map lab"), "{}", out.stdout);

    let out = rumbo(&["maps", "delete", "lab", "--planner", addr]).await;
    assert!(out.ok, "{}", out.stderr);
    let out = rumbo(&["maps", "get", "lab", "--planner", addr]).await;
    assert!(!out.ok, "a deleted map is gone");
    assert!(
        out.stderr.contains("NotFound") && out.stderr.contains("lab"),
        "{}",
        out.stderr
    );
    let out = rumbo(&["maps", "list", "--planner", addr]).await;
    assert!(
        out.ok && out.stdout.contains("no maps stored"),
        "{}",
        out.stdout
    );
}

#[tokio::test]
async fn an_unreachable_planner_is_reported_clearly() {
    let addr = dead_address();
    let map = thesis_map();
    for args in [
        vec![
            "plan",
            "--map",
            map.to_str().unwrap(),
            "--planner",
            &addr,
            "--timeout",
            "0.3",
        ],
        vec!["maps", "list", "--planner", &addr, "--timeout", "0.3"],
    ] {
        let out = rumbo(&args).await;
        assert!(!out.ok, "{args:?} succeeded");
        assert_eq!(out.code, Some(1));
        assert!(
            out.stderr
                .contains(&format!("no planner answers at {addr}"))
                && out.stderr.contains("rumbo up"),
            "{args:?}: {}",
            out.stderr
        );
    }
}

#[tokio::test]
async fn bad_command_lines_name_what_is_wrong() {
    let map = thesis_map();
    let map = map.to_str().unwrap();
    let out = rumbo(&["plan", "--map", map, "--footprint", "circle:0.2"]).await;
    assert!(!out.ok);
    assert_eq!(out.code, Some(2), "a usage error");
    assert!(
        out.stderr.contains("--footprint") && out.stderr.contains("radius:R"),
        "{}",
        out.stderr
    );

    let out = rumbo(&["plan", "--map", map, "--footprint", "polygon:0,0;1,1"]).await;
    assert!(
        !out.ok && out.stderr.contains("at least 3 vertices"),
        "{}",
        out.stderr
    );

    let out = rumbo(&["plan", "--map", map, "--from", "1.2"]).await;
    assert!(!out.ok && out.stderr.contains("--from"), "{}", out.stderr);

    let missing = "/nonexistent/map.json";
    let out = rumbo(&["plan", "--map", missing]).await;
    assert!(!out.ok && out.stderr.contains(missing), "{}", out.stderr);
}

#[tokio::test]
async fn a_start_outside_the_map_is_the_planners_invalid_argument() {
    let dir = tempfile::tempdir().unwrap();
    let server = planner(dir.path()).await;
    let map = thesis_map();
    let out = rumbo(&[
        "plan",
        "--map",
        map.to_str().unwrap(),
        "--from",
        "3,3",
        "--planner",
        server.address(),
    ])
    .await;
    assert!(!out.ok);
    assert!(
        out.stderr.contains("InvalidArgument") && out.stderr.contains("start"),
        "{}",
        out.stderr
    );
}

#[tokio::test]
async fn robots_lists_the_gateways_robots() {
    // One simulated robot whose simulator is not there: listed all the same, link not up.
    // Auth on, with an observer token from the environment.
    let config = "[[gateway.robots]]\nid = \"amigo-1\"\nbackend = \"simulator\"\n\
                  [gateway.robots.simulator]\naddress = \"127.0.0.1:1\"\n\
                  [[gateway.tokens]]\nname = \"viewer\"\nrole = \"observer\"\ntoken_env = \"RUMBO_TEST_OBSERVER_TOKEN\"\n\
                  [[gateway.tokens]]\nname = \"alice\"\nrole = \"pilot\"\ntoken_env = \"RUMBO_TEST_PILOT_TOKEN\"\n";
    let server = Server::start_with(
        "rumbo-gateway",
        StartOptions {
            config_toml: Some(config.into()),
            env: vec![
                ("RUMBO_TEST_OBSERVER_TOKEN".into(), "observer-s3cret".into()),
                ("RUMBO_TEST_PILOT_TOKEN".into(), "pilot-s3cret".into()),
            ],
            ..Default::default()
        },
    )
    .await;
    let addr = server.address();

    // Listed with its link down, and the failed connects told: the last error, its age.
    let mut doc = serde_json::Value::Null;
    for _ in 0..50 {
        let out = rumbo(&[
            "robots",
            "--gateway",
            addr,
            "--token",
            "observer-s3cret",
            "--json",
        ])
        .await;
        assert!(out.ok, "{}\n{}", out.stderr, server.stderr());
        doc = serde_json::from_str(&out.stdout).unwrap();
        if !doc["robots"][0]["last_error"].is_null() {
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
    }
    let robot = &doc["robots"][0];
    assert_eq!(robot["robot_id"], "amigo-1", "{doc}");
    assert_eq!(robot["backend"], "simulator", "{doc}");
    assert_ne!(robot["link"], "connected", "{doc}");
    assert_eq!(robot["lease_holder"], "", "{doc}");
    let last_error = &robot["last_error"];
    assert!(
        last_error["message"]
            .as_str()
            .is_some_and(|m| !m.is_empty())
            && last_error["age"].as_f64().unwrap() >= 0.0,
        "{doc}"
    );

    // set-pose: a simulated robot's pose is its world's; an observer may not; X,Y,THETA.
    let set_pose = |pose: &'static str, token: &'static str| {
        let addr = addr.to_owned();
        async move {
            rumbo(&[
                "robots",
                "set-pose",
                "amigo-1",
                pose,
                "--gateway",
                &addr,
                "--token",
                token,
            ])
            .await
        }
    };
    let out = set_pose("1,-2,0.5", "pilot-s3cret").await;
    assert!(
        !out.ok && out.stderr.contains("FailedPrecondition"),
        "{}",
        out.stderr
    );
    let out = set_pose("-1,2,0.5", "observer-s3cret").await;
    assert!(
        !out.ok && out.stderr.contains("PermissionDenied"),
        "{}",
        out.stderr
    );
    let out = set_pose("1,2", "pilot-s3cret").await;
    assert!(
        !out.ok && out.stderr.contains("X,Y,THETA"),
        "{}",
        out.stderr
    );

    let out = rumbo(&["robots", "--gateway", addr, "--token", "observer-s3cret"]).await;
    assert!(out.ok, "{}", out.stderr);
    let row = out
        .stdout
        .lines()
        .find(|l| l.starts_with("amigo-1"))
        .unwrap_or_else(|| panic!("{}", out.stdout));
    assert!(row.contains("simulator") && row.contains(" - "), "{row}");
    assert!(out.stdout.contains("last error"), "{}", out.stdout);

    let out = rumbo(&["robots", "--gateway", addr]).await;
    assert!(
        !out.ok && out.stderr.contains("Unauthenticated"),
        "{}",
        out.stderr
    );

    let out = rumbo(&["robots", "--gateway", &dead_address(), "--timeout", "0.3"]).await;
    assert!(
        !out.ok && out.stderr.contains("no gateway answers"),
        "{}",
        out.stderr
    );
}

#[tokio::test]
async fn a_closed_output_pipe_ends_every_printing_command_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let server = planner(dir.path()).await;
    let addr = server.address();
    let map = thesis_map();
    let map = map.to_str().unwrap();
    let put = rumbo(&["maps", "put", map, "--id", "lab", "--planner", addr]).await;
    assert!(put.ok, "{}", put.stderr);
    let commands: [&[&str]; 5] = [
        &["plan", "--map", map, "--planner", addr, "--json"],
        &["plan", "--map", map, "--planner", addr],
        &["maps", "list", "--planner", addr],
        &["maps", "list", "--json", "--planner", addr],
        &["maps", "get", "lab", "--planner", addr],
    ];
    for args in commands {
        let out = rumbo_into_a_closed_pipe(args).await;
        assert_eq!(out.code, Some(0), "rumbo {args:?}: {}", out.stderr);
        assert!(
            !out.stderr.contains("panicked"),
            "rumbo {args:?}: {}",
            out.stderr
        );
    }
}
