//! `rumbo navigate --foxglove`: the live Foxglove view of a mission. A [`LiveView`] is a
//! `rumbo_record::Recorder` serving the Foxglove WebSocket protocol instead of writing an
//! MCAP file, so the topics, schemas and messages are those of a recording: `/robot/pose`,
//! `/tf`, `/reference/pose`, `/command` from each Following event, `/path` from each
//! Planned event, `/obstacles` from the map file.
//!
//! The server keeps no message for clients that subscribe later, so the map and the latest
//! path are sent again every [`RESEND`] of wall time while the mission runs.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as ctl;
use rumbo_record::{Outline, Point2, Recorder};

/// How often the map and the path are sent again (wall time).
pub(super) const RESEND: Duration = Duration::from_secs(1);

/// The default address of `--foxglove`, Foxglove's usual port.
pub(super) const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// The live view of one mission.
pub(super) struct LiveView {
    recorder: Recorder,
    /// The map's bounds and obstacles, if the map came from a file.
    map: Option<(Vec<Point2>, Vec<Outline>)>,
    /// The latest planned path.
    path: Option<Vec<Point2>>,
    /// The latest robot time seen (s): the stamp of re-sent messages.
    t: f64,
    sent: Instant,
}

impl LiveView {
    /// Starts the WebSocket server on `addr` (HOST:PORT) and sends the map, if any.
    pub(super) async fn start(addr: &str, map: Option<&common::Map>) -> anyhow::Result<LiveView> {
        let recorder = Recorder::serve(addr).await?;
        let map = map.map(rumbo_record::proto::outlines);
        let mut view = LiveView {
            recorder,
            map,
            path: None,
            t: 0.0,
            sent: Instant::now(),
        };
        view.send_static();
        Ok(view)
    }

    /// Where the server listens.
    pub(super) fn addr(&self) -> SocketAddr {
        self.recorder
            .live_addr()
            .expect("a live view's recorder serves")
    }

    /// The line that tells the user where to connect.
    pub(super) fn banner(&self) -> String {
        format!(
            "Foxglove: open ws://{} in Foxglove (Open connection → Foxglove WebSocket)",
            self.addr()
        )
    }

    fn send_static(&mut self) {
        if let Some((bounds, obstacles)) = &self.map {
            let bounds = (!bounds.is_empty()).then_some(&bounds[..]);
            self.recorder.record_obstacles(self.t, bounds, obstacles);
        }
        if let Some(path) = &self.path {
            self.recorder.record_path(self.t, path);
        }
        self.sent = Instant::now();
    }

    fn resend_when_due(&mut self) {
        if self.sent.elapsed() >= RESEND {
            self.send_static();
        }
    }

    /// A Planned event's path on `/path`.
    pub(super) fn planned(&mut self, waypoints: &[common::Vec2]) {
        let path: Vec<Point2> = waypoints.iter().map(|v| Point2::new(v.x, v.y)).collect();
        self.recorder.record_path(self.t, &path);
        self.path = Some(path);
        self.resend_when_due();
    }

    /// A Following event's pose (`/robot/pose`, `/tf`), reference (`/reference/pose`) and
    /// command (`/command`) at its robot time.
    pub(super) fn feedback(&mut self, fb: &ctl::FollowFeedback) {
        let t = fb.t;
        if t.is_finite() && t > self.t {
            self.t = t;
        }
        rumbo_record::proto::feedback(&mut self.recorder, fb);
        self.resend_when_due();
    }
}
