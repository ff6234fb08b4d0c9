//! `rumbo up` and `rumbo status` through the real binaries.

use std::time::Duration;

use rumbo_contract_tests::{binary, free_base_port, rumbo_up};
use tokio::process::Command;

async fn status(base: u16) -> (bool, String) {
    let out = Command::new(binary("rumbo"))
        .args(["status", "--base-port", &base.to_string()])
        .output()
        .await
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
    )
}

/// Rows of `rumbo status` whose state column says SERVING (a down service's message may
/// quote the word: `did not report "..." SERVING within 1s`).
fn serving(table: &str) -> usize {
    table
        .lines()
        .filter(|row| row.split_whitespace().nth(2) == Some("SERVING"))
        .count()
}

#[tokio::test]
#[allow(unsafe_code)]
async fn up_starts_all_five_and_stops_them_on_sigterm() {
    let base = free_base_port();
    let (up_before, _) = status(base).await;
    assert!(!up_before, "nothing should be listening yet");

    // Server-side recordings on, into a directory the services create.
    let work = tempfile::tempdir().unwrap();
    let recordings = work.path().join("recordings");
    let base_port = base.to_string();
    let (mut up, seen) = rumbo_up([
        std::ffi::OsStr::new("--base-port"),
        base_port.as_ref(),
        "--recording-dir".as_ref(),
        recordings.as_os_str(),
    ])
    .await;
    for (i, name) in [
        "planner",
        "trajectory",
        "controller",
        "gateway",
        "simulator",
    ]
    .iter()
    .enumerate()
    {
        let line = format!("127.0.0.1:{}", base + i as u16);
        assert!(
            seen.lines().any(|l| l.contains(name) && l.contains(&line)),
            "{name} at {line} not listed:\n{seen}"
        );
    }
    assert!(
        seen.lines()
            .any(|l| l.contains("recordings:") && l.contains(&recordings.display().to_string())),
        "the recording directory not listed:\n{seen}"
    );
    assert!(
        recordings.is_dir(),
        "the services create the recording directory"
    );

    let (all_up, table) = status(base).await;
    assert!(all_up, "rumbo status says not all up:\n{table}");
    assert_eq!(serving(&table), 5, "{table}");

    // The lab has the simulated robot amigo-1, and it goes where it is told (real time).
    let robots = Command::new(binary("rumbo"))
        .args(["robots", "--gateway", &format!("127.0.0.1:{}", base + 3)])
        .output()
        .await
        .unwrap();
    let listed = String::from_utf8_lossy(&robots.stdout);
    assert!(
        robots.status.success() && listed.contains("amigo-1"),
        "{listed}"
    );
    let map =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/maps/thesis.json");
    let navigate = tokio::time::timeout(
        Duration::from_secs(60),
        Command::new(binary("rumbo"))
            .args([
                "navigate",
                "--robot",
                "amigo-1",
                "--to",
                "0.9,-0.8",
                "--planner",
                &format!("127.0.0.1:{base}"),
                "--map",
            ])
            .arg(&map)
            .output(),
    )
    .await
    .expect("navigate finished")
    .unwrap();
    let said = String::from_utf8_lossy(&navigate.stdout);
    assert!(
        navigate.status.success(),
        "navigate failed:\n{said}\n{}",
        String::from_utf8_lossy(&navigate.stderr)
    );
    assert!(said.contains("arrived in"), "{said}");

    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(up.id().unwrap() as i32, libc::SIGTERM) };
    // The limit only catches a hang (how fast it stops is not this test's question).
    let code = tokio::time::timeout(Duration::from_secs(60), up.wait())
        .await
        .expect("rumbo up did not stop")
        .unwrap();
    assert!(code.success(), "rumbo up exited with {code}");
    let (still_up, table) = status(base).await;
    assert!(
        !still_up,
        "services still up after rumbo up stopped:\n{table}"
    );
    assert_eq!(serving(&table), 0, "{table}");
}
