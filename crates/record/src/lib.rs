//! MCAP recordings and live views of a rumbo run, for Foxglove (issue #8).
//!
//! A [`Recorder`] writes one MCAP file ([`Recorder::create`], through the Foxglove SDK,
//! uncompressed) or serves a live Foxglove WebSocket ([`Recorder::serve`]), with the same
//! channels either way (`/robot/pose`, `/tf`, `/reference/pose`, `/command`, `/robot/state`,
//! `/path`, `/obstacles`, `/grown_obstacles`, `/reactive`; frame `map`), every message stamped with robot
//! time. [`Recorder::finish`] or a drop completes the file. The channel table, endings and
//! live behaviour: docs/tools.md, "Recordings". Where a server may write one:
//! [`Recordings`] (module [`dir`]).

pub mod dir;
pub mod proto;

pub use dir::{Recordings, Target};

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use foxglove::messages::{
    ArrowPrimitive, Color, FrameTransform, LinePrimitive, Point3, Pose, PoseInFrame, Quaternion,
    SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, TriangleListPrimitive, Vector3,
    line_primitive,
};
use foxglove::{Channel, ChannelBuilder, Context, McapWriteOptions, McapWriterHandle};
use foxglove::{PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle};
use rumbo_math::Real;
pub use rumbo_math::{Point2, Pose2};
use serde::Serialize;

/// The fixed frame every message is in.
pub const MAP_FRAME: &str = "map";
/// The robot's frame, child of [`MAP_FRAME`] on `/tf`.
pub const ROBOT_FRAME: &str = "base_link";

/// Topic names.
pub mod topics {
    /// The robot's pose in the map frame (`foxglove.PoseInFrame`).
    pub const POSE: &str = "/robot/pose";
    /// The robot frame's transform from the map frame (`foxglove.FrameTransform`).
    pub const TF: &str = "/tf";
    /// The pose the pilot tracks at each step (`foxglove.PoseInFrame`).
    pub const REFERENCE: &str = "/reference/pose";
    /// Each motion command sent to the robot (JSON, or the contract's message).
    pub const COMMAND: &str = "/command";
    /// The robot's measured state (JSON `rumbo.RobotState`).
    pub const STATE: &str = "/robot/state";
    /// The planned path.
    pub const PATH: &str = "/path";
    /// The map's obstacles as given.
    pub const OBSTACLES: &str = "/obstacles";
    /// The obstacles grown by the footprint.
    pub const GROWN_OBSTACLES: &str = "/grown_obstacles";
    /// The pilot's reactive layer: the echoes the map does not explain and the force they
    /// push the robot with (`foxglove.SceneUpdate`).
    pub const REACTIVE: &str = "/reactive";
}

/// What can go wrong with a recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The path is unusable (empty, a directory, no parent directory, …).
    #[error("{path}: {message}")]
    Path {
        /// The path as given.
        path: String,
        /// What is wrong with it.
        message: String,
    },
    /// Creating or writing the file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("{path}: {message}")]
    Mcap {
        /// The file.
        path: String,
        /// The writer's error.
        message: String,
    },
    /// A request asked for a recording and the server has none configured.
    #[error(
        "the server has no recording directory, so it records nothing; set {setting} to \
         record on the server, or record on the client from the stream's events (e.g. \
         rumbo navigate --record FILE)"
    )]
    Off {
        /// How an operator turns recordings on (the setting and its variable).
        setting: String,
    },
    /// A request's recording name outside the server's policy ([`Recordings::check`]).
    #[error("{name:?} {message}")]
    Name {
        /// The name as the request gave it.
        name: String,
        /// What is wrong with it.
        message: String,
    },
    /// The live WebSocket server could not start (a bad address, the port taken, …).
    #[error("Foxglove WebSocket server on {addr}: {message}")]
    Live {
        /// The address to listen on.
        addr: String,
        /// Why it could not start.
        message: String,
    },
}

/// A result with a [`RecordError`].
pub type Result<T, E = RecordError> = std::result::Result<T, E>;

/// Checks a recording path on the caller's own machine (the CLI's `--record FILE`) without
/// touching the file system beyond reading metadata: not empty, not a directory, its parent
/// directory exists. Relative paths are against the process's working directory. Returns
/// the path as given (made absolute). A server never takes a request's path through this:
/// it uses [`Recordings::check`].
///
/// Writability is only known by creating the file: [`Recorder::create`] answers that.
pub fn check_path(path: &str) -> Result<PathBuf> {
    let bad = |message: &str| RecordError::Path {
        path: path.to_owned(),
        message: message.to_owned(),
    };
    if path.is_empty() {
        return Err(bad("is empty"));
    }
    if path.contains('\0') {
        return Err(bad("contains a NUL character"));
    }
    let given = Path::new(path);
    let absolute = if given.is_absolute() {
        given.to_path_buf()
    } else {
        std::env::current_dir()
            .map_err(|source| RecordError::Io {
                path: path.to_owned(),
                source,
            })?
            .join(given)
    };
    if absolute.file_name().is_none() || path.ends_with('/') {
        return Err(bad("names no file"));
    }
    if absolute.is_dir() {
        return Err(bad("is a directory"));
    }
    let parent = absolute
        .parent()
        .ok_or_else(|| bad("has no parent directory"))?;
    match std::fs::metadata(parent) {
        Ok(m) if m.is_dir() => Ok(absolute),
        Ok(_) => Err(bad(&format!("{} is not a directory", parent.display()))),
        Err(e) => Err(bad(&format!(
            "its directory {} is not usable: {e}",
            parent.display()
        ))),
    }
}

/// Robot time (s) as MCAP nanoseconds: rounded, negative and non-finite times clamp to 0.
pub fn nanos(t: Real) -> u64 {
    if t.is_finite() && t > 0.0 {
        (t * 1e9).round().min(u64::MAX as Real) as u64
    } else {
        0
    }
}

fn stamp(t: Real) -> Timestamp {
    let ns = nanos(t);
    Timestamp::new(
        u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX),
        (ns % 1_000_000_000) as u32,
    )
}

/// A pair of wheel values (left, right).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Wheels {
    /// The left wheel's value.
    pub left: Real,
    /// The right wheel's value.
    pub right: Real,
}

/// A motion command as the contract's `MotionCommand` in JSON: one of the modes, and its
/// hold (s). Serialized as e.g. `{"wheel_speeds": {"left": 1.0, "right": 1.2}, "hold": 0.1}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Command {
    /// Which command, with its values.
    #[serde(flatten)]
    pub mode: CommandMode,
    /// How long the command is held (s).
    pub hold: Real,
}

/// The mode of a [`Command`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandMode {
    /// Motor torques (N·m).
    WheelTorques(Wheels),
    /// Wheel speed set points (rad/s).
    WheelSpeeds(Wheels),
    /// Forward speed (m/s) and turn rate (rad/s).
    Twist {
        /// Forward speed (m/s).
        v: Real,
        /// Turn rate (rad/s).
        omega: Real,
    },
}

/// The robot's measured state on `/robot/state`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct RobotState {
    /// Forward speed (m/s).
    pub v: Real,
    /// Turn rate (rad/s, counter-clockwise).
    pub omega: Real,
    /// Wheel speeds (rad/s), where reported.
    pub wheel_speeds: Option<Wheels>,
    /// Applied wheel torques (N·m), where reported.
    pub wheel_torques: Option<Wheels>,
}

/// A polygon to draw, in the map frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Outline {
    /// The entity id in Foxglove (the obstacle's id).
    pub id: String,
    /// Vertices (m), counter-clockwise.
    pub points: Vec<Point2>,
}

const WHEELS_SCHEMA: &str = r#"{"type":"object","properties":{"left":{"type":"number"},"right":{"type":"number"}},"required":["left","right"]}"#;

fn command_schema() -> String {
    format!(
        r#"{{"title":"rumbo.MotionCommand","description":"The command held for the next period: one of wheel_torques (N·m), wheel_speeds (rad/s) or twist (v m/s, omega rad/s), and its hold (s).","type":"object","properties":{{"wheel_torques":{w},"wheel_speeds":{w},"twist":{{"type":"object","properties":{{"v":{{"type":"number"}},"omega":{{"type":"number"}}}},"required":["v","omega"]}},"hold":{{"type":"number"}}}},"required":["hold"]}}"#,
        w = WHEELS_SCHEMA
    )
}

fn state_schema() -> String {
    format!(
        r#"{{"title":"rumbo.RobotState","description":"The measured state: v (m/s), omega (rad/s), wheel speeds (rad/s) and applied wheel torques (N·m) where reported.","type":"object","properties":{{"v":{{"type":"number"}},"omega":{{"type":"number"}},"wheel_speeds":{{"anyOf":[{w},{{"type":"null"}}]}},"wheel_torques":{{"anyOf":[{w},{{"type":"null"}}]}}}},"required":["v","omega"]}}"#,
        w = WHEELS_SCHEMA
    )
}

fn json_channel(
    ctx: &Arc<Context>,
    topic: &str,
    name: &str,
    schema: String,
) -> std::result::Result<Arc<RawChannel>, foxglove::FoxgloveError> {
    ChannelBuilder::new(topic)
        .context(ctx)
        .message_encoding("json")
        .schema(Schema::new(name, "jsonschema", schema.into_bytes()))
        .build_raw()
}

fn pose3(p: &Pose2) -> Pose {
    let half = 0.5 * p.theta;
    Pose {
        position: Some(Vector3 {
            x: p.x,
            y: p.y,
            z: 0.0,
        }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: half.sin(),
            w: half.cos(),
        }),
    }
}

fn point3(p: &Point2) -> Point3 {
    Point3 {
        x: p.x,
        y: p.y,
        z: 0.0,
    }
}

fn color(r: Real, g: Real, b: Real, a: Real) -> Option<Color> {
    Some(Color { r, g, b, a })
}

/// Whether a polygon is strictly convex enough to fill with a fan (all turns one way).
fn is_convex(points: &[Point2]) -> bool {
    let n = points.len();
    if n < 3 {
        return false;
    }
    let mut sign = 0.0;
    for i in 0..n {
        let (a, b, c) = (points[i], points[(i + 1) % n], points[(i + 2) % n]);
        let cross = (b.x - a.x) * (c.y - b.y) - (b.y - a.y) * (c.x - b.x);
        if cross.abs() < 1e-15 {
            continue;
        }
        if sign == 0.0 {
            sign = cross.signum();
        } else if cross.signum() != sign {
            return false;
        }
    }
    sign != 0.0
}

fn line(
    kind: line_primitive::Type,
    points: &[Point2],
    thickness: Real,
    c: Option<Color>,
) -> LinePrimitive {
    LinePrimitive {
        r#type: kind as i32,
        pose: Some(pose3(&Pose2::default())),
        thickness,
        scale_invariant: false,
        points: points.iter().map(point3).collect(),
        color: c,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

/// A fan of triangles over a convex polygon (n − 2 triangles).
fn fan(points: &[Point2], c: Option<Color>) -> TriangleListPrimitive {
    let mut tri = Vec::with_capacity(3 * points.len().saturating_sub(2));
    for i in 1..points.len().saturating_sub(1) {
        tri.extend([points[0], points[i], points[i + 1]].iter().map(point3));
    }
    TriangleListPrimitive {
        pose: Some(pose3(&Pose2::default())),
        points: tri,
        color: c,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

fn entity(t: Real, id: &str) -> SceneEntity {
    SceneEntity {
        timestamp: Some(stamp(t)),
        frame_id: MAP_FRAME.to_owned(),
        id: id.to_owned(),
        ..Default::default()
    }
}

/// Outlines as scene entities: each a line loop, filled when convex.
fn outlines(t: Real, shapes: &[Outline], edge: Option<Color>, fill: Option<Color>) -> SceneUpdate {
    SceneUpdate {
        deletions: Vec::new(),
        entities: shapes
            .iter()
            .map(|s| {
                let mut e = entity(t, &s.id);
                e.lines
                    .push(line(line_primitive::Type::LineLoop, &s.points, 0.01, edge));
                if fill.is_some() && is_convex(&s.points) {
                    e.triangles.push(fan(&s.points, fill));
                }
                e
            })
            .collect(),
    }
}

/// Where a recorder's messages go.
enum Sink {
    /// An MCAP file; `None` once closed.
    Mcap(Option<McapWriterHandle<BufWriter<File>>>),
    /// A live WebSocket server on `addr`; `None` once stopped.
    Live {
        addr: SocketAddr,
        server: Option<WebSocketServerHandle>,
    },
}

/// One MCAP recording, or one live view, of a run. Not `Clone`; `Send`, so a run's task
/// can own it.
pub struct Recorder {
    /// The MCAP file; empty for a live view.
    path: PathBuf,
    sink: Sink,
    // The context owns the channels; kept so they live as long as the writer.
    _context: Arc<Context>,
    pose: Channel<PoseInFrame>,
    tf: Channel<FrameTransform>,
    reference: Channel<PoseInFrame>,
    path_channel: Channel<SceneUpdate>,
    obstacles: Channel<SceneUpdate>,
    grown: Channel<SceneUpdate>,
    reactive: Channel<SceneUpdate>,
    command: Arc<RawChannel>,
    state: Arc<RawChannel>,
    counts: BTreeMap<&'static str, u64>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .field("live", &self.live_addr())
            .field(
                "open",
                &match &self.sink {
                    Sink::Mcap(w) => w.is_some(),
                    Sink::Live { server, .. } => server.is_some(),
                },
            )
            .field("counts", &self.counts)
            .finish_non_exhaustive()
    }
}

/// What a finished recording holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Summary {
    /// The MCAP file; empty for a live view.
    pub path: PathBuf,
    /// Messages written per topic.
    pub counts: BTreeMap<&'static str, u64>,
}

impl Summary {
    /// All messages written.
    pub fn messages(&self) -> u64 {
        self.counts.values().sum()
    }
}

impl Recorder {
    /// Creates (or truncates) the file at `path` and starts a recording: for a path the
    /// caller chose on its own machine (a server's requests go through
    /// [`Recordings::check`] and [`Target::create`], which never replace a file). Relative
    /// paths are against the working directory.
    ///
    /// Errors: the path is unusable ([`check_path`]) or the file cannot be created (no
    /// permission, read-only file system, …).
    pub fn create(path: impl AsRef<Path>) -> Result<Recorder> {
        let shown = path.as_ref().display().to_string();
        let path = check_path(&shown)?;
        let file = File::create(&path).map_err(|source| RecordError::Io {
            path: shown.clone(),
            source,
        })?;
        Recorder::from_file(file, path)
    }

    /// Starts a recording into `file`, opened for writing and empty; `path` is where it is
    /// (for the summary and messages).
    pub fn from_file(file: File, path: PathBuf) -> Result<Recorder> {
        let shown = path.display().to_string();
        let mcap = |e: foxglove::FoxgloveError| RecordError::Mcap {
            path: shown.clone(),
            message: e.to_string(),
        };
        let ctx = Context::new();
        let options = McapWriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("rumbo-record ", env!("CARGO_PKG_VERSION")));
        let writer = ctx
            .mcap_writer_with_options(options)
            .create(BufWriter::new(file))
            .map_err(mcap)?;
        Recorder::with_channels(ctx, path, Sink::Mcap(Some(writer))).map_err(mcap)
    }

    /// Starts a live view: the Foxglove WebSocket server (`foxglove.sdk.v1`) on
    /// `addr` (`HOST:PORT`; port 0 picks a free one), named `rumbo`, serving this
    /// recorder's channels. [`Recorder::live_addr`] tells where it listens.
    ///
    /// Errors: the address does not parse, or the server cannot listen there.
    pub async fn serve(addr: &str) -> Result<Recorder> {
        let live = |message: String| RecordError::Live {
            addr: addr.to_owned(),
            message,
        };
        let wanted: SocketAddr = addr
            .parse()
            .map_err(|e| live(format!("not a HOST:PORT address ({e})")))?;
        let ctx = Context::new();
        let server = WebSocketServer::new()
            .name("rumbo")
            .bind(wanted.ip().to_string(), wanted.port())
            .context(&ctx)
            .start()
            .await
            .map_err(|e| live(e.to_string()))?;
        let bound = SocketAddr::new(wanted.ip(), server.port());
        let sink = Sink::Live {
            addr: bound,
            server: Some(server),
        };
        Recorder::with_channels(ctx, PathBuf::new(), sink).map_err(|e| live(e.to_string()))
    }

    fn with_channels(
        ctx: Arc<Context>,
        path: PathBuf,
        sink: Sink,
    ) -> std::result::Result<Recorder, foxglove::FoxgloveError> {
        let typed = |topic: &str| ChannelBuilder::new(topic).context(&ctx);
        let recorder = Recorder {
            pose: typed(topics::POSE).build(),
            tf: typed(topics::TF).build(),
            reference: typed(topics::REFERENCE).build(),
            path_channel: typed(topics::PATH).build(),
            obstacles: typed(topics::OBSTACLES).build(),
            grown: typed(topics::GROWN_OBSTACLES).build(),
            reactive: typed(topics::REACTIVE).build(),
            command: json_channel(
                &ctx,
                topics::COMMAND,
                "rumbo.MotionCommand",
                command_schema(),
            )?,
            state: json_channel(&ctx, topics::STATE, "rumbo.RobotState", state_schema())?,
            path,
            sink,
            _context: ctx,
            counts: BTreeMap::new(),
        };
        Ok(recorder)
    }

    /// The file being written (absolute); empty for a live view.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Where a live view's server listens; `None` for a file.
    pub fn live_addr(&self) -> Option<SocketAddr> {
        match &self.sink {
            Sink::Live { addr, .. } => Some(*addr),
            Sink::Mcap(_) => None,
        }
    }

    /// Messages written so far per topic.
    pub fn counts(&self) -> &BTreeMap<&'static str, u64> {
        &self.counts
    }

    fn count(&mut self, topic: &'static str) {
        *self.counts.entry(topic).or_default() += 1;
    }

    /// The observed pose at robot time `t` (s) on `/robot/pose`, and `map` → `base_link` on
    /// `/tf`.
    pub fn record_pose(&mut self, t: Real, pose: &Pose2) {
        let p = pose3(pose);
        self.pose.log_with_time(
            &PoseInFrame {
                timestamp: Some(stamp(t)),
                frame_id: MAP_FRAME.to_owned(),
                pose: Some(p),
            },
            nanos(t),
        );
        self.tf.log_with_time(
            &FrameTransform {
                timestamp: Some(stamp(t)),
                parent_frame_id: MAP_FRAME.to_owned(),
                child_frame_id: ROBOT_FRAME.to_owned(),
                translation: p.position,
                rotation: p.orientation,
            },
            nanos(t),
        );
        self.count(topics::POSE);
        self.count(topics::TF);
    }

    /// The reference pose at robot time `t` (s) on `/reference/pose`.
    pub fn record_reference(&mut self, t: Real, reference: &Pose2) {
        self.reference.log_with_time(
            &PoseInFrame {
                timestamp: Some(stamp(t)),
                frame_id: MAP_FRAME.to_owned(),
                pose: Some(pose3(reference)),
            },
            nanos(t),
        );
        self.count(topics::REFERENCE);
    }

    fn json(&mut self, topic: &'static str, t: Real, value: &impl Serialize) {
        let channel = if topic == topics::COMMAND {
            &self.command
        } else {
            &self.state
        };
        match serde_json::to_vec(value) {
            Ok(bytes) => {
                channel.log_with_meta(&bytes, PartialMetadata::with_log_time(nanos(t)));
                self.count(topic);
            }
            // Non-finite numbers do not serialize to JSON; skip the message.
            Err(e) => tracing::debug!(topic, error = %e, "recording skipped a message"),
        }
    }

    /// The command sent at robot time `t` (s) on `/command`.
    pub fn record_command(&mut self, t: Real, command: &Command) {
        self.json(topics::COMMAND, t, command);
    }

    /// The measured state at robot time `t` (s) on `/robot/state`.
    pub fn record_state(&mut self, t: Real, state: &RobotState) {
        self.json(topics::STATE, t, state);
    }

    /// The planned path (map frame, m) at robot time `t` on `/path`: one line strip, entity
    /// `path` (a later path replaces it in Foxglove).
    pub fn record_path(&mut self, t: Real, waypoints: &[Point2]) {
        let mut e = entity(t, "path");
        e.lines.push(line(
            line_primitive::Type::LineStrip,
            waypoints,
            0.02,
            color(0.1, 0.5, 1.0, 1.0),
        ));
        self.path_channel.log_with_time(
            &SceneUpdate {
                deletions: Vec::new(),
                entities: vec![e],
            },
            nanos(t),
        );
        self.count(topics::PATH);
    }

    /// The map at robot time `t` on `/obstacles`: its bounds (entity `bounds`, a line loop)
    /// and each obstacle (a line loop, filled when convex).
    pub fn record_obstacles(&mut self, t: Real, bounds: Option<&[Point2]>, obstacles: &[Outline]) {
        let mut update = outlines(
            t,
            obstacles,
            color(0.8, 0.2, 0.2, 1.0),
            color(0.8, 0.2, 0.2, 0.5),
        );
        if let Some(b) = bounds {
            let mut e = entity(t, "bounds");
            e.lines.push(line(
                line_primitive::Type::LineLoop,
                b,
                0.01,
                color(0.5, 0.5, 0.5, 1.0),
            ));
            update.entities.insert(0, e);
        }
        self.obstacles.log_with_time(&update, nanos(t));
        self.count(topics::OBSTACLES);
    }

    /// The obstacles grown by the robot's footprint (configuration-space obstacles) at
    /// robot time `t` on `/grown_obstacles`.
    pub fn record_grown_obstacles(&mut self, t: Real, grown: &[Outline]) {
        let update = outlines(
            t,
            grown,
            color(1.0, 0.6, 0.0, 1.0),
            color(1.0, 0.6, 0.0, 0.2),
        );
        self.grown.log_with_time(&update, nanos(t));
        self.count(topics::GROWN_OBSTACLES);
    }

    /// The pilot's reactive layer at robot time `t` on `/reactive` (entity `reactive`,
    /// replaced at every step): the echoes the map does not explain, as 4 cm spheres, and
    /// the repulsive force on the robot at `robot` (m/s², map frame) as an arrow of 0.5 m
    /// per m/s² (none when zero).
    pub fn record_reactive(
        &mut self,
        t: Real,
        robot: &Pose2,
        echoes: &[Point2],
        force: (Real, Real),
    ) {
        let mut e = entity(t, "reactive");
        e.spheres = echoes
            .iter()
            .map(|q| SpherePrimitive {
                pose: Some(pose3(&Pose2::new(q.x, q.y, 0.0))),
                size: Some(Vector3 {
                    x: 0.04,
                    y: 0.04,
                    z: 0.04,
                }),
                color: color(0.9, 0.1, 0.9, 1.0),
            })
            .collect();
        let magnitude = force.0.hypot(force.1);
        if magnitude > 0.0 && magnitude.is_finite() {
            e.arrows.push(ArrowPrimitive {
                pose: Some(pose3(&Pose2::new(robot.x, robot.y, force.1.atan2(force.0)))),
                shaft_length: 0.5 * magnitude,
                shaft_diameter: 0.02,
                head_length: 0.05,
                head_diameter: 0.05,
                color: color(0.9, 0.1, 0.9, 1.0),
            });
        }
        self.reactive.log_with_time(
            &SceneUpdate {
                deletions: Vec::new(),
                entities: vec![e],
            },
            nanos(t),
        );
        self.count(topics::REACTIVE);
    }

    /// Writes the summary and footer and closes the file; stops a live view's server.
    pub fn finish(mut self) -> Result<Summary> {
        self.close()?;
        Ok(Summary {
            path: self.path.clone(),
            counts: std::mem::take(&mut self.counts),
        })
    }

    fn close(&mut self) -> Result<()> {
        let writer = match &mut self.sink {
            Sink::Mcap(writer) => writer.take(),
            Sink::Live { server, .. } => {
                if let Some(server) = server.take() {
                    // Dropping the shutdown handle ends the client tasks at once.
                    drop(server.stop());
                }
                None
            }
        };
        let Some(writer) = writer else {
            return Ok(());
        };
        let path = self.path.display().to_string();
        let file = writer.close().map_err(|e| RecordError::Mcap {
            path: path.clone(),
            message: e.to_string(),
        })?;
        let file = file.into_inner().map_err(|e| RecordError::Io {
            path: path.clone(),
            source: e.into_error(),
        })?;
        file.sync_all()
            .map_err(|source| RecordError::Io { path, source })
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if let Err(e) = self.close() {
            tracing::warn!(error = %e, "closing a recording failed");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(path: &Path) -> (mcap::Summary, Vec<(String, String, u64)>) {
        let bytes = std::fs::read(path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
        let messages = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                let schema = m
                    .channel
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .unwrap_or_default();
                (m.channel.topic.clone(), schema, m.log_time)
            })
            .collect();
        (summary, messages)
    }

    #[test]
    fn a_recording_has_the_channels_schemas_and_times() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("run.mcap");
        let mut r = Recorder::create(&file).unwrap();
        let square = vec![
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(1.0, 1.0),
            Point2::new(0.0, 1.0),
        ];
        r.record_obstacles(
            1.0,
            Some(&square),
            &[Outline {
                id: "o1".into(),
                points: square.clone(),
            }],
        );
        r.record_grown_obstacles(
            1.0,
            &[Outline {
                id: "o1".into(),
                points: square.clone(),
            }],
        );
        r.record_path(1.0, &square);
        r.record_reactive(1.0, &Pose2::new(0.5, 0.5, 0.0), &square, (-0.2, 0.1));
        for k in 0..10 {
            let t = 1.0 + 0.1 * Real::from(k);
            r.record_pose(t, &Pose2::new(t, 0.0, 0.1));
            r.record_reference(t, &Pose2::new(t, 0.0, 0.0));
            r.record_command(
                t,
                &Command {
                    mode: CommandMode::WheelSpeeds(Wheels {
                        left: 1.0,
                        right: 1.1,
                    }),
                    hold: 0.1,
                },
            );
            r.record_state(
                t,
                &RobotState {
                    v: 0.2,
                    omega: 0.0,
                    wheel_speeds: Some(Wheels {
                        left: 4.0,
                        right: 4.0,
                    }),
                    wheel_torques: None,
                },
            );
        }
        let summary = r.finish().unwrap();
        assert_eq!(summary.counts[topics::POSE], 10);
        let (s, messages) = read(&file);
        let stats = s.stats.unwrap();
        assert_eq!(stats.message_count, summary.messages());
        let schemas: BTreeMap<String, String> = s
            .channels
            .values()
            .map(|c| (c.topic.clone(), c.schema.as_ref().unwrap().name.clone()))
            .collect();
        assert_eq!(schemas[topics::POSE], "foxglove.PoseInFrame");
        assert_eq!(schemas[topics::TF], "foxglove.FrameTransform");
        assert_eq!(schemas[topics::PATH], "foxglove.SceneUpdate");
        assert_eq!(schemas[topics::COMMAND], "rumbo.MotionCommand");
        assert_eq!(schemas[topics::STATE], "rumbo.RobotState");
        assert_eq!(schemas[topics::REACTIVE], "foxglove.SceneUpdate");
        assert_eq!(summary.counts[topics::REACTIVE], 1);
        let poses: Vec<u64> = messages
            .iter()
            .filter(|(topic, _, _)| topic == topics::POSE)
            .map(|m| m.2)
            .collect();
        assert_eq!(poses.len(), 10);
        assert!(poses.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(poses[0], 1_000_000_000);
    }

    #[test]
    fn a_dropped_recorder_leaves_a_complete_file() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("dropped.mcap");
        {
            let mut r = Recorder::create(&file).unwrap();
            r.record_pose(0.5, &Pose2::default());
        }
        let (s, messages) = read(&file);
        assert_eq!(s.stats.unwrap().message_count, 2);
        assert_eq!(messages.len(), 2);
    }

    #[test]
    fn bad_paths_are_named() {
        let dir = tempfile::tempdir().unwrap();
        assert!(check_path("").is_err());
        assert!(check_path(dir.path().to_str().unwrap()).is_err());
        let missing = dir.path().join("no/such/dir/x.mcap");
        let e = Recorder::create(&missing).unwrap_err();
        assert!(e.to_string().contains("not usable"), "{e}");
        assert!(check_path("relative.mcap").is_ok());
    }

    #[tokio::test]
    async fn a_live_view_serves_on_its_address_and_names_bad_ones() {
        let mut r = Recorder::serve("127.0.0.1:0").await.unwrap();
        let addr = r.live_addr().unwrap();
        assert_ne!(addr.port(), 0, "the bound port");
        assert_eq!(r.path(), Path::new(""));
        // No client: messages go nowhere, and are counted.
        r.record_pose(0.1, &Pose2::default());
        let taken = Recorder::serve(&addr.to_string()).await.unwrap_err();
        assert!(matches!(taken, RecordError::Live { .. }), "{taken}");
        let summary = r.finish().unwrap();
        assert_eq!(summary.counts[topics::POSE], 1);
        let e = Recorder::serve("localhost").await.unwrap_err();
        assert!(e.to_string().contains("HOST:PORT"), "{e}");
    }

    #[test]
    fn commands_serialize_like_the_contract() {
        let c = Command {
            mode: CommandMode::Twist { v: 0.1, omega: 0.2 },
            hold: 0.1,
        };
        assert_eq!(
            serde_json::to_string(&c).unwrap(),
            r#"{"twist":{"v":0.1,"omega":0.2},"hold":0.1}"#
        );
        assert!(is_convex(&[
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(0.0, 1.0)
        ]));
        assert!(!is_convex(&[
            Point2::new(0.0, 0.0),
            Point2::new(2.0, 0.0),
            Point2::new(1.0, 0.2),
            Point2::new(1.0, 1.0)
        ]));
    }
}
