//! What the caller of `Navigate` is told: one `MissionEvent` at a time, stamped with the
//! mission's elapsed time, on the stream the handler returns.

use std::time::Instant;

use rumbo_proto::planner::v1 as pb;
use tokio::sync::mpsc;
use tonic::Status;

use crate::error::MissionError;

/// The sending side of a `Navigate` response stream.
pub type Sender = mpsc::Sender<Result<pb::NavigateResponse, Status>>;

/// The caller has gone: the mission ends, which drops the pilot's stream and so stops the
/// robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CallerGone;

/// The events of one mission.
pub struct Events {
    started: Instant,
    sender: Sender,
}

impl Events {
    /// Events on `sender`, timed from now.
    pub fn new(sender: Sender) -> Self {
        Self {
            started: Instant::now(),
            sender,
        }
    }

    /// Sends an event, unless the caller has gone.
    pub async fn send(&self, event: pb::mission_event::Event) -> Result<(), CallerGone> {
        let event = pb::MissionEvent {
            elapsed: self.started.elapsed().as_secs_f64(),
            event: Some(event),
        };
        self.sender
            .send(Ok(pb::NavigateResponse { event: Some(event) }))
            .await
            .map_err(|_| CallerGone)
    }

    /// Completes when the caller has gone.
    pub async fn gone(&self) {
        self.sender.closed().await
    }

    /// The mission's last event: it failed, for `err`'s reason (the caller may have gone).
    pub async fn failed(&self, err: MissionError) {
        let (reason, result) = (err.to_string(), err.result().cloned());
        let code = Status::from(err).code();
        tracing::warn!(%reason, ?code, "mission failed");
        let _ = self
            .send(pb::mission_event::Event::Failed(pb::MissionFailed {
                reason,
                result,
            }))
            .await;
    }
}
