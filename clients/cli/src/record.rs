//! `rumbo navigate --record FILE`: the mission's MCAP recording written on this machine
//! from the Navigate stream's events, through `rumbo_record`'s recorder and its writers of
//! the contract's messages (`rumbo_record::proto`, which the planner's own recording uses),
//! so the topics, schemas and messages are the planner's: `/obstacles` (the map),
//! `/path` (each Planned event), `/robot/pose`, `/tf`, `/reference/pose`, `/command` (each
//! Following event). The events carry no grown obstacles: no `/grown_obstacles` here.

use std::path::Path;

use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as ctl;
use rumbo_record::{Recorder, Summary};

/// The client-side recording of one mission.
pub(super) struct FileRecording {
    recorder: Recorder,
    /// The map, written once the first robot time is known.
    map: Option<common::Map>,
    /// Paths planned before the first robot time is known.
    pending: Vec<Vec<common::Vec2>>,
    /// The latest robot time seen (s); `None` before the first Following event.
    t: Option<f64>,
}

impl FileRecording {
    /// Creates (or replaces) `path`, on this machine, for the mission on `map` (if known).
    pub(super) fn create(path: &Path, map: Option<common::Map>) -> anyhow::Result<FileRecording> {
        let recorder = Recorder::create(path).map_err(|e| anyhow::anyhow!("--record {e}"))?;
        Ok(FileRecording {
            recorder,
            map,
            pending: Vec::new(),
            t: None,
        })
    }

    /// Writes the map and the paths held back, at robot time `t`.
    fn flush(&mut self, t: f64) {
        if let Some(map) = self.map.take() {
            rumbo_record::proto::map(&mut self.recorder, t, &map);
        }
        for path in std::mem::take(&mut self.pending) {
            rumbo_record::proto::path(&mut self.recorder, t, &path);
        }
    }

    /// A Planned event's path on `/path`: at the latest robot time, or, before the robot
    /// has moved, at the first Following event's (the planner stamps its own at the time
    /// of the pose it planned from, just before).
    pub(super) fn planned(&mut self, waypoints: &[common::Vec2]) {
        match self.t {
            Some(t) => rumbo_record::proto::path(&mut self.recorder, t, waypoints),
            None => self.pending.push(waypoints.to_vec()),
        }
    }

    /// A Following event's pose, reference and command at its robot time.
    pub(super) fn feedback(&mut self, fb: &ctl::FollowFeedback) {
        if self.t.is_none() {
            self.flush(fb.t);
        }
        if fb.t.is_finite() && self.t.is_none_or(|t| fb.t > t) {
            self.t = Some(fb.t);
        }
        rumbo_record::proto::feedback(&mut self.recorder, fb);
    }

    /// Completes the file (summary and footer); what was held back goes at time 0 when no
    /// Following event came.
    pub(super) fn finish(mut self) -> anyhow::Result<Summary> {
        if self.t.is_none() {
            self.flush(0.0);
        }
        Ok(self.recorder.finish()?)
    }
}
