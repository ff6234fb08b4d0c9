//! MCAP recordings (issue #8) through the real binaries: `ControllerService.Follow` and
//! `PlannerService.Navigate` with `recording_path`, read back with the `mcap` crate —
//! channels, schemas, one pose per step, monotonic robot-time stamps — and a recording
//! that survives a cancelled Follow and a SIGTERM'd controller with its summary and footer.
//! The lab gives both services a recording directory; a `recording_path` is a plain name
//! inside it, and absolute paths, `..` and existing files are refused (issue #19), as is
//! any recording by a service with no directory configured.
//!
//! `cargo test -p rumbo-contract-tests --test recording -- --nocapture`
//! (after `cargo build --workspace --bins`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use futures::StreamExt;
use prost::Message;
use rumbo_contract_tests::binary;
use rumbo_lab::experiment;
use rumbo_lab::scenario;
use rumbo_lab::stack::Lab;
use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as ctl;
use rumbo_proto::planner::v1 as pb;
use rumbo_proto::simulator::v1 as sim;

/// One lab at a time in this binary: the SIGTERM test finds its controller among this
/// process's children by name, and two cores run one stack well.
static ONE_LAB: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

fn scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

fn bin_dir() -> PathBuf {
    binary("rumbo-planner").parent().unwrap().to_path_buf()
}

async fn e3_lab() -> (Lab, scenario::MissionScenario) {
    e3_lab_logging("warn").await
}

async fn e3_lab_logging(level: &str) -> (Lab, scenario::MissionScenario) {
    e3_lab_with(level, sim::Clock::Lockstep).await
}

async fn e3_lab_with(level: &str, clock: sim::Clock) -> (Lab, scenario::MissionScenario) {
    let s = scenario::mission(&scenarios()).unwrap();
    let mut robot =
        experiment::robot("e3", &s.robot, &s.noise, experiment::mission_start(&s)).unwrap();
    robot.spawn.clock = clock as i32;
    let lab = Lab::start(&bin_dir(), &[robot], level).await.unwrap();
    let mut planner =
        pb::planner_service_client::PlannerServiceClient::new(lab.planner.channel.clone());
    let map = experiment::bench_map(&scenarios().join(&s.map), "e3").unwrap();
    planner
        .put_map(pb::PutMapRequest { map: Some(map) })
        .await
        .unwrap();
    (lab, s)
}

/// The lab's recording directory.
fn recordings(lab: &Lab) -> PathBuf {
    lab.recording_dir()
        .expect("a started lab records")
        .to_path_buf()
}

/// A straight line from the robot's start along its heading at 0.2 m/s for `duration` s,
/// recorded under `recording` (a name in the controller's recording directory).
fn follow(s: &scenario::MissionScenario, duration: f64, recording: &str) -> ctl::FollowRequest {
    let start = experiment::mission_start(s);
    ctl::FollowRequest {
        robot_id: "e3".into(),
        trajectory: Some(common::Trajectory {
            summary: Some(common::TrajectorySummary {
                duration,
                ..Default::default()
            }),
            curve: Some(common::ReferenceCurve {
                curve: Some(common::reference_curve::Curve::Line(common::Line {
                    start: Some(common::Vec2 {
                        x: start.x,
                        y: start.y,
                    }),
                    heading: start.theta,
                    speed: 0.2,
                })),
            }),
            ..Default::default()
        }),
        recording_path: recording.into(),
        ..Default::default()
    }
}

/// A refusal must be `code`, name `recording_path` and show the value.
fn assert_refused(status: &tonic::Status, code: tonic::Code, value: &str) {
    assert_eq!(status.code(), code, "{}", status.message());
    assert!(
        status.message().starts_with("recording_path"),
        "{}",
        status.message()
    );
    assert!(
        status.message().contains(&format!("{value:?}")),
        "{}",
        status.message()
    );
}

/// A recording read back.
struct Recording {
    /// topic → (schema name, schema encoding, message encoding)
    channels: BTreeMap<String, (String, String, String)>,
    /// (topic, log time ns, data) in file order.
    messages: Vec<(String, u64, Vec<u8>)>,
    /// The summary's message count.
    summary_count: u64,
}

impl Recording {
    fn times(&self, topic: &str) -> Vec<u64> {
        self.messages
            .iter()
            .filter(|m| m.0 == topic)
            .map(|m| m.1)
            .collect()
    }

    fn count(&self, topic: &str) -> usize {
        self.times(topic).len()
    }

    fn data(&self, topic: &str) -> Vec<&[u8]> {
        self.messages
            .iter()
            .filter(|m| m.0 == topic)
            .map(|m| &m.2[..])
            .collect()
    }
}

/// Reads an MCAP file that must be complete: header, messages, summary with statistics,
/// footer and closing magic.
fn read(path: &Path) -> Result<Recording, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let summary = mcap::Summary::read(&bytes)
        .map_err(|e| format!("{}: {e}", path.display()))?
        .ok_or_else(|| format!("{}: no summary section", path.display()))?;
    let stats = summary.stats.as_ref().ok_or("no statistics record")?;
    let channels = summary
        .channels
        .values()
        .map(|c| {
            let schema = c
                .schema
                .as_ref()
                .map(|s| (s.name.clone(), s.encoding.clone()))
                .unwrap_or_default();
            (
                c.topic.clone(),
                (schema.0, schema.1, c.message_encoding.clone()),
            )
        })
        .collect();
    let messages = mcap::MessageStream::new(&bytes)
        .map_err(|e| e.to_string())?
        .map(|m| m.map(|m| (m.channel.topic.clone(), m.log_time, m.data.into_owned())))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| e.to_string())?;
    Ok(Recording {
        channels,
        messages,
        summary_count: stats.message_count,
    })
}

/// Waits for the server to finish writing `path` (the summary appears when it closes).
async fn read_when_finished(path: &Path) -> Recording {
    let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
    loop {
        match read(path) {
            Ok(r) => return r,
            Err(e) if tokio::time::Instant::now() > deadline => panic!("never finished: {e}"),
            Err(_) => tokio::time::sleep(Duration::from_millis(50)).await,
        }
    }
}

fn assert_non_decreasing(r: &Recording, topic: &str) {
    let t = r.times(topic);
    assert!(
        t.windows(2).all(|w| w[0] <= w[1]),
        "{topic} log times go back: {t:?}"
    );
}

fn assert_schema(r: &Recording, topic: &str, schema: &str, encoding: &str) {
    let (name, schema_encoding, message_encoding) = r
        .channels
        .get(topic)
        .unwrap_or_else(|| panic!("no channel {topic}: {:?}", r.channels.keys()));
    assert_eq!(name, schema, "{topic}");
    let want = if encoding == "json" {
        "jsonschema"
    } else {
        "protobuf"
    };
    assert_eq!(schema_encoding, want, "{topic}");
    assert_eq!(message_encoding, encoding, "{topic}");
}

fn pose_xy(data: &[u8]) -> (f64, f64) {
    let p = foxglove::messages::PoseInFrame::decode(data).unwrap();
    assert_eq!(p.frame_id, "map");
    let pos = p.pose.unwrap().position.unwrap();
    (pos.x, pos.y)
}

#[tokio::test]
async fn a_recorded_follow_has_every_step() {
    let _one = ONE_LAB.lock().await;
    let (lab, s) = e3_lab().await;
    let file = recordings(&lab).join("follow.mcap");
    let mut controller = ctl::controller_service_client::ControllerServiceClient::new(
        lab.controller.channel.clone(),
    );

    // A name outside the policy is INVALID_ARGUMENT naming the field and the value, before
    // the robot moves: a missing directory, an absolute path to an existing file, a
    // climb out.
    let outside = tempfile::tempdir().unwrap();
    let victim = outside.path().join("victim.txt");
    std::fs::write(&victim, "precious").unwrap();
    let victim_name = victim.display().to_string();
    let escape = format!("../../../../../../..{}", victim.display());
    for name in [
        "no/such/dir/x.mcap",
        &victim_name,
        &escape,
        "../follow.mcap",
    ] {
        let bad = controller.follow(follow(&s, 3.0, name)).await.unwrap_err();
        assert_refused(&bad, tonic::Code::InvalidArgument, name);
    }
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");

    let responses: Vec<ctl::FollowResponse> = controller
        .follow(follow(&s, 3.0, "follow.mcap"))
        .await
        .unwrap()
        .into_inner()
        .map(|r| r.unwrap())
        .collect()
        .await;
    let result = responses.last().unwrap().result.clone().expect("a result");
    assert_eq!(
        result.status(),
        ctl::FollowStatus::Arrived,
        "{}",
        result.reason
    );
    let feedback: Vec<&ctl::FollowFeedback> = responses
        .iter()
        .filter_map(|r| r.feedback.as_ref())
        .collect();

    // The Follow's end is the recording's: complete by the time the result arrives.
    let r = read(&file).unwrap();
    assert_schema(&r, "/robot/pose", "foxglove.PoseInFrame", "protobuf");
    assert_schema(&r, "/reference/pose", "foxglove.PoseInFrame", "protobuf");
    assert_schema(&r, "/tf", "foxglove.FrameTransform", "protobuf");
    assert_schema(&r, "/command", "rumbo.MotionCommand", "json");
    assert_schema(&r, "/robot/state", "rumbo.RobotState", "json");
    assert_eq!(r.summary_count as usize, r.messages.len());
    // One pose per step, with the feedback's pose and time.
    assert_eq!(r.count("/robot/pose"), feedback.len());
    let steps = result.metrics.as_ref().unwrap().steps as usize;
    assert_eq!(
        r.count("/robot/pose"),
        steps + 1,
        "every command and the final stop"
    );
    for topic in ["/reference/pose", "/command", "/robot/state", "/tf"] {
        assert_eq!(r.count(topic), feedback.len(), "{topic}");
        assert_non_decreasing(&r, topic);
    }
    let times = r.times("/robot/pose");
    assert!(
        times.windows(2).all(|w| w[0] < w[1]),
        "lock-step poses advance: {times:?}"
    );
    for ((fb, t), data) in feedback.iter().zip(&times).zip(r.data("/robot/pose")) {
        assert_eq!(*t, (fb.t * 1e9).round() as u64);
        let (x, y) = pose_xy(data);
        let p = fb.pose.unwrap();
        assert!((x - p.x).abs() < 1e-12 && (y - p.y).abs() < 1e-12);
    }
    let command: serde_json::Value = serde_json::from_slice(r.data("/command")[0]).unwrap();
    assert!(command["hold"].as_f64().unwrap() > 0.0, "{command}");
    let state: serde_json::Value = serde_json::from_slice(r.data("/robot/state")[5]).unwrap();
    assert!(state["v"].as_f64().unwrap().is_finite(), "{state}");
    println!(
        "follow: {} steps, {} messages, {:?}",
        feedback.len(),
        r.messages.len(),
        r.channels.keys()
    );
    // The file now exists: the same name again is refused, and the file is kept.
    let len = std::fs::metadata(&file).unwrap().len();
    let again = controller
        .follow(follow(&s, 3.0, "follow.mcap"))
        .await
        .unwrap_err();
    assert_refused(&again, tonic::Code::InvalidArgument, "follow.mcap");
    assert!(
        again.message().contains("already exists"),
        "{}",
        again.message()
    );
    assert_eq!(std::fs::metadata(&file).unwrap().len(), len);
    lab.stop().await;
}

/// Issue #24: a Follow with the reactive layer records it on `/reactive` at every step it
/// ran (the robot, spawned in the thesis's room, senses its walls and triangles; the Follow
/// gives no map, so every echo is unexplained and the robot is stopped "obstacle sensed"),
/// and its result carries the echoes.
#[tokio::test]
async fn a_reactive_follow_records_its_echoes_and_force() {
    let _one = ONE_LAB.lock().await;
    let s = scenario::mission(&scenarios()).unwrap();
    let mut robot =
        experiment::robot("e3", &s.robot, &s.noise, experiment::mission_start(&s)).unwrap();
    robot.spawn.map = Some(experiment::bench_map(&scenarios().join(&s.map), "room").unwrap());
    let lab = Lab::start(&bin_dir(), &[robot], "warn").await.unwrap();
    let file = recordings(&lab).join("reactive.mcap");
    let mut controller = ctl::controller_service_client::ControllerServiceClient::new(
        lab.controller.channel.clone(),
    );
    let responses: Vec<ctl::FollowResponse> = controller
        .follow(ctl::FollowRequest {
            reactive: Some(ctl::ReactiveLayer::default()),
            max_position_error: 10.0,
            ..follow(&s, 8.0, "reactive.mcap")
        })
        .await
        .unwrap()
        .into_inner()
        .map(|r| r.unwrap())
        .collect()
        .await;
    let result = responses.last().unwrap().result.clone().expect("a result");
    assert!(
        result.reason.starts_with("obstacle sensed"),
        "{}",
        result.reason
    );
    assert!(!result.sensed_obstacle.is_empty());
    let r = read(&file).unwrap();
    assert_schema(&r, "/reactive", "foxglove.SceneUpdate", "protobuf");
    let steps = r.count("/reactive");
    assert!(steps >= 1 && steps <= r.count("/robot/pose"), "{steps}");
    assert_non_decreasing(&r, "/reactive");
    lab.stop().await;
}

#[tokio::test]
async fn a_recorded_real_time_follow_has_one_pose_per_step() {
    let _one = ONE_LAB.lock().await;
    let (lab, s) = e3_lab_with("warn", sim::Clock::Realtime).await;
    let file = recordings(&lab).join("realtime.mcap");
    let mut controller = ctl::controller_service_client::ControllerServiceClient::new(
        lab.controller.channel.clone(),
    );
    let responses: Vec<ctl::FollowResponse> = controller
        .follow(follow(&s, 2.0, "realtime.mcap"))
        .await
        .unwrap()
        .into_inner()
        .map(|r| r.unwrap())
        .collect()
        .await;
    let result = responses.last().unwrap().result.clone().expect("a result");
    let steps = result.metrics.as_ref().unwrap().steps as usize;
    let r = read(&file).unwrap();
    // Every command sent, and the final stop, is a recorded step.
    assert_eq!(
        r.count("/robot/pose"),
        steps + 1,
        "{:?} {}",
        result.status(),
        result.reason
    );
    assert!(steps >= 20, "{steps}");
    for topic in r.channels.keys() {
        assert_non_decreasing(&r, topic);
    }
    println!(
        "real time: {steps} steps, {:?} {}",
        result.status(),
        result.reason
    );
    lab.stop().await;
}

#[tokio::test]
async fn a_recorded_navigate_has_the_map_the_path_and_the_run() {
    let _one = ONE_LAB.lock().await;
    let (lab, _) = e3_lab().await;
    let file = recordings(&lab).join("mission.mcap");
    let mut planner =
        pb::planner_service_client::PlannerServiceClient::new(lab.planner.channel.clone());
    let navigate = |name: &str| pb::NavigateRequest {
        robot_id: "e3".into(),
        map_source: Some(pb::navigate_request::MapSource::MapId("e3".into())),
        goal: Some(common::Vec2 { x: -1.0, y: 0.0 }),
        recording_path: name.into(),
        ..Default::default()
    };
    let outside = tempfile::tempdir().unwrap();
    let victim = outside.path().join("victim.txt");
    std::fs::write(&victim, "precious").unwrap();
    let victim_name = victim.display().to_string();
    let escape = format!("../../../../../../..{}", victim.display());
    for name in ["missing/x.mcap", &victim_name, &escape] {
        let bad = planner.navigate(navigate(name)).await.unwrap_err();
        assert_refused(&bad, tonic::Code::InvalidArgument, name);
    }
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");

    let events: Vec<pb::NavigateResponse> = planner
        .navigate(navigate("mission.mcap"))
        .await
        .unwrap()
        .into_inner()
        .map(|e| e.unwrap())
        .collect()
        .await;
    use pb::mission_event::Event;
    let kinds: Vec<&Event> = events
        .iter()
        .filter_map(|e| e.event.as_ref()?.event.as_ref())
        .collect();
    assert!(
        matches!(kinds.last(), Some(Event::Arrived(_))),
        "{:?}",
        kinds.last()
    );
    let following = kinds
        .iter()
        .filter(|k| matches!(k, Event::Following(_)))
        .count();
    let plans = kinds
        .iter()
        .filter(|k| matches!(k, Event::Planned(_)))
        .count();

    let r = read_when_finished(&file).await;
    assert_schema(&r, "/obstacles", "foxglove.SceneUpdate", "protobuf");
    assert_schema(&r, "/grown_obstacles", "foxglove.SceneUpdate", "protobuf");
    assert_schema(&r, "/path", "foxglove.SceneUpdate", "protobuf");
    assert_schema(&r, "/robot/pose", "foxglove.PoseInFrame", "protobuf");
    assert_schema(&r, "/reference/pose", "foxglove.PoseInFrame", "protobuf");
    assert_schema(&r, "/command", "rumbo.MotionCommand", "json");
    assert_eq!(r.count("/obstacles"), 1);
    assert_eq!(r.count("/path"), plans);
    assert_eq!(r.count("/grown_obstacles"), plans);
    assert_eq!(r.count("/robot/pose"), following);
    for topic in r.channels.keys() {
        assert_non_decreasing(&r, topic);
    }
    // The map is there before the run, the path is a line strip in the map frame.
    assert!(r.times("/obstacles")[0] <= r.times("/robot/pose")[0]);
    let path = foxglove::messages::SceneUpdate::decode(r.data("/path")[0]).unwrap();
    let line = &path.entities[0].lines[0];
    assert_eq!(path.entities[0].frame_id, "map");
    assert!(line.points.len() >= 2, "{line:?}");
    let obstacles = foxglove::messages::SceneUpdate::decode(r.data("/obstacles")[0]).unwrap();
    assert!(
        obstacles.entities.len() >= 2,
        "bounds and obstacles: {}",
        obstacles.entities.len()
    );
    println!("navigate: {following} steps, {} messages", r.messages.len());
    lab.stop().await;
}

#[tokio::test]
async fn a_cancelled_follow_leaves_a_complete_recording() {
    let _one = ONE_LAB.lock().await;
    let (lab, s) = e3_lab().await;
    let file = recordings(&lab).join("cancelled.mcap");
    let mut controller = ctl::controller_service_client::ControllerServiceClient::new(
        lab.controller.channel.clone(),
    );
    let mut stream = controller
        .follow(follow(&s, 600.0, "cancelled.mcap"))
        .await
        .unwrap()
        .into_inner();
    let mut seen = 0;
    while let Some(r) = stream.next().await {
        assert!(r.unwrap().result.is_none(), "ended before the cancel");
        seen += 1;
        if seen == 20 {
            break;
        }
    }
    drop(stream);
    let r = read_when_finished(&file).await;
    let poses = r.count("/robot/pose");
    // At least what was read; far from the 6000 steps of the whole run (HTTP/2 windows
    // and the feedback buffer let the lock-step pilot run ahead of the reader a little).
    assert!((20..3000).contains(&poses), "{poses} poses for 20 read");
    assert_eq!(r.summary_count as usize, r.messages.len());
    assert_non_decreasing(&r, "/robot/pose");
    println!("cancelled: {poses} poses for 20 read");
    lab.stop().await;
}

/// This process's child running `name` (one lab at a time: see [`ONE_LAB`]).
fn child_pid(name: &str) -> i32 {
    let me = std::process::id().to_string();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(entry.path().join("stat")) else {
            continue;
        };
        // pid (comm) state ppid ...: comm may hold spaces, so split after the last ')'.
        let Some(rest) = stat.rsplit_once(')').map(|(_, r)| r) else {
            continue;
        };
        let ppid = rest.split_whitespace().nth(1).unwrap_or_default();
        let exe = std::fs::read_link(entry.path().join("exe")).unwrap_or_default();
        if ppid == me && exe.file_name().is_some_and(|n| n == name) {
            return pid;
        }
    }
    panic!("no child process {name}");
}

#[tokio::test]
#[allow(unsafe_code)]
async fn a_sigtermed_controller_finishes_its_recording() {
    let _one = ONE_LAB.lock().await;
    let (lab, s) = e3_lab_logging("info").await;
    let file = recordings(&lab).join("sigterm.mcap");
    let mut controller = ctl::controller_service_client::ControllerServiceClient::new(
        lab.controller.channel.clone(),
    );
    let mut stream = controller
        .follow(follow(&s, 600.0, "sigterm.mcap"))
        .await
        .unwrap()
        .into_inner();
    let mut seen = 0;
    while let Some(r) = stream.next().await {
        assert!(r.unwrap().result.is_none());
        seen += 1;
        if seen == 20 {
            break;
        }
    }
    let pid = child_pid("rumbo-controller");
    // SAFETY: kill(2) on our own child with a valid signal number.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGTERM) }, 0);
    // The Follow ends (the pilot sees the shutdown) and the stream closes.
    let mut last = None;
    let ended = tokio::time::timeout(Duration::from_secs(10), async {
        while let Some(r) = stream.next().await {
            match r {
                Ok(r) => {
                    if r.result.is_some() {
                        last = r.result;
                    }
                }
                Err(status) => {
                    println!(
                        "stream ended with {:?}: {}",
                        status.code(),
                        status.message()
                    );
                    break;
                }
            }
        }
    })
    .await;
    assert!(ended.is_ok(), "the Follow never ended after SIGTERM");
    if let Some(result) = &last {
        assert_ne!(result.status(), ctl::FollowStatus::Arrived);
        println!("after SIGTERM: {:?} {}", result.status(), result.reason);
    }
    let r = read_when_finished(&file).await;
    assert!(r.count("/robot/pose") >= 20, "{}", r.count("/robot/pose"));
    assert_eq!(r.summary_count as usize, r.messages.len());
    // The file ends with the footer and the closing magic.
    let bytes = std::fs::read(&file).unwrap();
    assert!(bytes.ends_with(b"\x89MCAP0\r\n"), "no closing magic");
    // The pilot's own ending finished it (not only a drop at exit).
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    while !lab.controller.stderr().contains("recording finished") {
        assert!(
            tokio::time::Instant::now() < deadline,
            "controller log:\n{}",
            lab.controller.stderr()
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let log = lab.controller.stderr();
    let line = log
        .lines()
        .find(|l| l.contains("recording finished"))
        .unwrap();
    println!("sigterm: {} poses; {line}", r.count("/robot/pose"));
    lab.stop().await;
}

/// A Follow of a line, for the services started alone below (refused before the gateway).
fn line_follow(recording: &str) -> ctl::FollowRequest {
    ctl::FollowRequest {
        robot_id: "r".into(),
        trajectory: Some(common::Trajectory {
            summary: Some(common::TrajectorySummary {
                duration: 2.0,
                ..Default::default()
            }),
            curve: Some(common::ReferenceCurve {
                curve: Some(common::reference_curve::Curve::Line(common::Line {
                    start: None,
                    heading: 0.0,
                    speed: 0.2,
                })),
            }),
            ..Default::default()
        }),
        recording_path: recording.into(),
        ..Default::default()
    }
}

#[tokio::test]
async fn services_without_a_recording_directory_record_nothing_and_say_how_to_configure() {
    let controller = rumbo_contract_tests::Server::start("rumbo-controller").await;
    let planner = rumbo_contract_tests::Server::start("rumbo-planner").await;
    let st = ctl::controller_service_client::ControllerServiceClient::new(controller.channel())
        .follow(line_follow("run.mcap"))
        .await
        .unwrap_err();
    assert_eq!(
        st.code(),
        tonic::Code::FailedPrecondition,
        "{}",
        st.message()
    );
    assert!(
        st.message().starts_with("recording_path"),
        "{}",
        st.message()
    );
    assert!(
        st.message().contains("no recording directory")
            && st.message().contains("RUMBO_CONTROLLER_RECORDING_DIR"),
        "{}",
        st.message()
    );
    let st = pb::planner_service_client::PlannerServiceClient::new(planner.channel())
        .navigate(pb::NavigateRequest {
            robot_id: "r".into(),
            recording_path: "/etc/passwd".into(),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(
        st.code(),
        tonic::Code::FailedPrecondition,
        "{}",
        st.message()
    );
    assert!(
        st.message().starts_with("recording_path"),
        "{}",
        st.message()
    );
    assert!(
        st.message().contains("planner.recording_dir"),
        "{}",
        st.message()
    );
}

#[tokio::test]
async fn the_recording_directory_comes_from_the_environment_too() {
    let dir = tempfile::tempdir().unwrap();
    let recordings = dir.path().join("made-at-start");
    let controller = rumbo_contract_tests::Server::start_with(
        "rumbo-controller",
        rumbo_contract_tests::StartOptions {
            env: vec![(
                "RUMBO_CONTROLLER_RECORDING_DIR".into(),
                recordings.display().to_string(),
            )],
            ..Default::default()
        },
    )
    .await;
    assert!(recordings.is_dir(), "created at start");
    let mut client =
        ctl::controller_service_client::ControllerServiceClient::new(controller.channel());
    // With a directory, a climb out is a bad argument (not a missing setting).
    let st = client.follow(line_follow("../x.mcap")).await.unwrap_err();
    assert_refused(&st, tonic::Code::InvalidArgument, "../x.mcap");
    assert!(!dir.path().join("x.mcap").exists());
}
