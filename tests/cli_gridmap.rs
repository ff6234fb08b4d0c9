//! ROS map_server maps (YAML + PGM) through the real binaries: `rumbo plan`, `rumbo maps
//! put | export | convert` against a real `rumbo-planner`, and `rumbo up` + `rumbo navigate`
//! on the Nav2 depot (scenarios/maps/ros). The import runs in the CLI (docs/rosmap.md).

use std::path::{Path, PathBuf};
use std::time::Duration;

use rumbo_contract_tests::{Server, StartOptions, binary, free_base_port, rumbo_up};
use tokio::process::Command;

fn ros_map(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../scenarios/maps/ros/{name}.yaml"))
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

use rumbo_contract_tests::rumbo_cli as rumbo;

/// A binary PGM's (width, height, pixels), top row first.
fn read_pgm(path: &Path) -> (usize, usize, Vec<u8>) {
    let bytes = std::fs::read(path).unwrap();
    let mut fields = Vec::new();
    let mut k = 0;
    while fields.len() < 4 {
        while bytes[k].is_ascii_whitespace() {
            k += 1;
        }
        if bytes[k] == b'#' {
            while bytes[k] != b'\n' {
                k += 1;
            }
            continue;
        }
        let start = k;
        while !bytes[k].is_ascii_whitespace() {
            k += 1;
        }
        fields.push(String::from_utf8_lossy(&bytes[start..k]).into_owned());
    }
    assert_eq!(fields[0], "P5");
    let (w, h): (usize, usize) = (fields[1].parse().unwrap(), fields[2].parse().unwrap());
    (w, h, bytes[k + 1..k + 1 + w * h].to_vec())
}

#[tokio::test]
async fn plan_put_export_and_convert_ros_maps() {
    let dir = tempfile::tempdir().unwrap();
    let server = planner(dir.path()).await;
    let depot = ros_map("depot");
    let depot = depot.to_str().unwrap();

    // Plan straight from the YAML: the import's summary on stderr, the plan on stdout.
    let out = rumbo(&[
        "plan",
        "--map",
        depot,
        "--from",
        "2,2",
        "--to",
        "28,13",
        "--footprint",
        "radius:0.2",
        "--json",
        "--planner",
        server.address(),
    ])
    .await;
    assert!(out.ok, "{}\n{}", out.stderr, out.stdout);
    assert!(
        out.stderr.contains("604 × 307 cells at 0.05 m"),
        "{}",
        out.stderr
    );
    let doc: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    assert_eq!(doc["outcome"], "FOUND");
    let length = doc["path"]["length"].as_f64().unwrap();
    assert!(
        length >= (26f64.powi(2) + 11f64.powi(2)).sqrt() - 1e-9,
        "{length}"
    );

    // The sandbox: unknown cells as obstacles (default) or free, both plannable inside
    // the arena; a point outside the arena is inside an obstacle by default.
    let sandbox = ros_map("tb3_sandbox");
    let sandbox = sandbox.to_str().unwrap();
    for unknown in ["occupied", "free"] {
        let out = rumbo(&[
            "plan",
            "--map",
            sandbox,
            "--from=-1.8,-0.5",
            "--to",
            "1.8,0.5",
            "--footprint",
            "radius:0.1",
            "--unknown",
            unknown,
            "--planner",
            server.address(),
        ])
        .await;
        assert!(
            out.ok,
            "--unknown {unknown}: {}\n{}",
            out.stderr, out.stdout
        );
    }
    let out = rumbo(&[
        "plan",
        "--map",
        sandbox,
        "--from=-8,-8",
        "--to",
        "1.8,0.5",
        "--planner",
        server.address(),
    ])
    .await;
    assert!(
        !out.ok && out.stderr.contains("start"),
        "{}\n{}",
        out.stderr,
        out.stdout
    );

    // Store it (the id from the file name), export it, and compare the grids: every cell
    // occupied in the depot is occupied in the export.
    let out = rumbo(&["maps", "put", depot, "--planner", server.address()]).await;
    assert!(
        out.ok && out.stdout.contains("stored map depot"),
        "{}\n{}",
        out.stderr,
        out.stdout
    );
    let back = dir.path().join("depot-back.yaml");
    let out = rumbo(&[
        "maps",
        "export",
        "depot",
        "--out",
        back.to_str().unwrap(),
        "--resolution",
        "0.05",
        "--planner",
        server.address(),
    ])
    .await;
    assert!(
        out.ok && out.stdout.contains("604 × 307 cells"),
        "{}\n{}",
        out.stderr,
        out.stdout
    );
    let yaml = std::fs::read_to_string(&back).unwrap();
    assert!(
        yaml.contains("image: depot-back.pgm") && yaml.contains("resolution: 0.05"),
        "{yaml}"
    );
    assert!(yaml.contains("origin: [0, 0, 0]"), "{yaml}");
    let (w, h, original) = read_pgm(&ros_map("depot").with_extension("pgm"));
    let (w2, h2, exported) = read_pgm(&dir.path().join("depot-back.pgm"));
    assert_eq!((w, h), (w2, h2));
    let occupied = |v: u8| (255.0 - f64::from(v)) / 255.0 > 0.65;
    let lost = original
        .iter()
        .zip(&exported)
        .filter(|&(&a, &b)| occupied(a) && !occupied(b))
        .count();
    assert_eq!(lost, 0, "occupied cells lost in the round trip");
    let grown = exported.iter().filter(|&&v| occupied(v)).count();
    let had = original.iter().filter(|&&v| occupied(v)).count();
    assert!(grown >= had && grown < 3 * had, "{had} → {grown}");

    // Offline conversions: the export back to JSON, and planning on that.
    let json = dir.path().join("back.json");
    let out = rumbo(&[
        "maps",
        "convert",
        back.to_str().unwrap(),
        "--out",
        json.to_str().unwrap(),
    ])
    .await;
    assert!(out.ok, "{}\n{}", out.stderr, out.stdout);
    let out = rumbo(&[
        "plan",
        "--map",
        json.to_str().unwrap(),
        "--from",
        "2,2",
        "--to",
        "28,13",
        "--planner",
        server.address(),
    ])
    .await;
    assert!(out.ok, "{}\n{}", out.stderr, out.stdout);
    let thesis = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/maps/thesis.json");
    let grid = dir.path().join("thesis.yaml");
    let out = rumbo(&[
        "maps",
        "convert",
        thesis.to_str().unwrap(),
        "--out",
        grid.to_str().unwrap(),
        "--resolution",
        "0.02",
    ])
    .await;
    assert!(
        out.ok && out.stdout.contains("200 × 200 cells at 0.02 m"),
        "{}\n{}",
        out.stderr,
        out.stdout
    );
    let out = rumbo(&[
        "plan",
        "--map",
        grid.to_str().unwrap(),
        "--from",
        "1.2,0",
        "--to=-1,0",
        "--planner",
        server.address(),
        "--json",
    ])
    .await;
    assert!(out.ok, "{}\n{}", out.stderr, out.stdout);
    let doc: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    // Around grown-out cells: longer than the polygon map's 2.2994 m, not by much.
    let length = doc["path"]["length"].as_f64().unwrap();
    assert!((2.2994..2.45).contains(&length), "{length}");
}

#[tokio::test]
async fn bad_yaml_maps_are_refused_with_the_key_and_the_value() {
    let dir = tempfile::tempdir().unwrap();
    let pgm = ros_map("depot").with_extension("pgm");
    let write = |name: &str, text: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_owned()
    };
    let image = pgm.to_str().unwrap();
    let cases = [
        (
            write(
                "res.yaml",
                &format!("image: {image}\nresolution: 0\norigin: [0, 0, 0]\n"),
            ),
            "resolution: 0: must be > 0",
        ),
        (
            write(
                "thr.yaml",
                &format!(
                    "image: {image}\nresolution: 0.05\norigin: [0, 0, 0]\noccupied_thresh: 1.2\n"
                ),
            ),
            "occupied_thresh: 1.2: must be in [0, 1]",
        ),
        (
            write(
                "free.yaml",
                &format!("image: {image}\nresolution: 0.05\norigin: [0, 0, 0]\nfree_thresh: 0.7\n"),
            ),
            "free_thresh: 0.7: must be below occupied_thresh",
        ),
        (
            write(
                "mode.yaml",
                &format!("image: {image}\nresolution: 0.05\norigin: [0, 0, 0]\nmode: color\n"),
            ),
            "mode: color: unknown mode",
        ),
        (
            write(
                "img.yaml",
                "image: missing.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n",
            ),
            "image: \"missing.pgm\"",
        ),
    ];
    for (path, needle) in &cases {
        // `plan` reads the file before it connects: no planner needed to be refused.
        let out = rumbo(&[
            "plan",
            "--map",
            path,
            "--from",
            "1,1",
            "--to",
            "2,2",
            "--planner",
            "127.0.0.1:1",
        ])
        .await;
        assert!(
            !out.ok && out.stderr.contains(needle),
            "{path}: {}",
            out.stderr
        );
        let out = rumbo(&["maps", "put", path, "--planner", "127.0.0.1:1"]).await;
        assert!(
            !out.ok && out.stderr.contains(needle),
            "{path}: {}",
            out.stderr
        );
    }
    let depot = ros_map("depot");
    let out = rumbo(&[
        "maps",
        "convert",
        depot.to_str().unwrap(),
        "--out",
        "x.json",
        "--max-cells",
        "1000",
    ])
    .await;
    assert!(
        !out.ok && out.stderr.contains("over the limit of 1000 cells"),
        "{}",
        out.stderr
    );
    let out = rumbo(&[
        "maps",
        "convert",
        depot.to_str().unwrap(),
        "--out",
        "x.json",
        "--simplify=-1",
    ])
    .await;
    assert!(
        !out.ok && out.stderr.contains("--simplify -1"),
        "{}",
        out.stderr
    );
}

#[tokio::test]
#[allow(unsafe_code)]
async fn up_and_navigate_on_the_depot() {
    let base = free_base_port();
    let depot = ros_map("depot");
    let base_port = base.to_string();
    let (mut up, _) = rumbo_up([
        std::ffi::OsStr::new("--base-port"),
        base_port.as_ref(),
        "--start".as_ref(),
        "2,2".as_ref(),
        "--map".as_ref(),
        depot.as_os_str(),
    ])
    .await;

    // The lab's map is the imported depot.
    let planner = format!("127.0.0.1:{base}");
    let out = rumbo(&["maps", "get", "lab", "--planner", &planner]).await;
    assert!(out.ok, "{}", out.stderr);
    let obstacles: usize = out
        .stdout
        .split_whitespace()
        .skip_while(|w| *w != "version")
        .nth(2)
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(obstacles > 100, "{}", out.stdout);

    let navigate = tokio::time::timeout(
        Duration::from_secs(90),
        Command::new(binary("rumbo"))
            .args([
                "navigate",
                "--robot",
                "amigo-1",
                "--to",
                "3,2.5",
                "--planner",
                &planner,
                "--map",
            ])
            .arg(&depot)
            .output(),
    )
    .await
    .expect("navigate finished")
    .unwrap();
    let said = String::from_utf8_lossy(&navigate.stdout);
    assert!(
        navigate.status.success() && said.contains("arrived in"),
        "navigate failed:\n{said}\n{}",
        String::from_utf8_lossy(&navigate.stderr)
    );

    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(up.id().unwrap() as i32, libc::SIGTERM) };
    let code = tokio::time::timeout(Duration::from_secs(60), up.wait())
        .await
        .expect("rumbo up did not stop")
        .unwrap();
    assert!(code.success(), "rumbo up exited with {code}");
}
