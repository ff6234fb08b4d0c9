//! `rumbo-bench load` (issue #9) against the real planner, briefly: the tool stores the map,
//! drives concurrent clients for a bounded time, and the planner sheds what exceeds its
//! `server.max_concurrent_requests` with RESOURCE_EXHAUSTED and nothing else. The numbers
//! themselves are measured in release by hand (see the closing notes), not asserted.

use rumbo_contract_tests::*;

#[tokio::test]
async fn load_levels_shed_above_the_limit_and_fail_on_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("load.json");
    let output = tokio::process::Command::new(binary("rumbo-bench"))
        .args([
            "load",
            "--map",
            "random_50",
            "--clients",
            "1,12",
            "--seconds",
            "1",
        ])
        .args(["--max-concurrent", "3", "--json"])
        .arg(&json)
        .arg("--planner-bin")
        .arg(binary("rumbo-planner"))
        .kill_on_drop(true)
        .output()
        .await
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stdout}\n{stderr}");
    assert!(
        stdout.contains("| clients | answered | plans/s |"),
        "{stdout}"
    );
    let levels: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let levels = levels.as_array().unwrap();
    assert_eq!(levels.len(), 2);
    for level in levels {
        assert!(level["ok"].as_u64().unwrap() > 0, "{level}");
        assert_eq!(level["wrong"], 0, "{level}");
        let errors = level["errors"].as_object().unwrap();
        assert!(
            errors.keys().all(|code| code == "RESOURCE_EXHAUSTED"),
            "{level}"
        );
    }
    // One client never exceeds the limit; twelve clients against a limit of three do.
    assert!(
        levels[0]["errors"].as_object().unwrap().is_empty(),
        "{}",
        levels[0]
    );
    assert!(
        levels[1]["errors"]["RESOURCE_EXHAUSTED"]
            .as_u64()
            .unwrap_or(0)
            > 0,
        "{}",
        levels[1]
    );
}
