//! The command watchdog: a robot whose commands stop is commanded to stop.
//!
//! Real time: each command arms the watchdog for `timeout` (default 0.3 s, three missed
//! cycles of the thesis's 10 Hz pilot loop); when it lapses with no newer command, the
//! gateway commands zero wheel speed and reports `watchdog_stopped`. A pilot whose Control
//! stream ends or breaks trips it at once.
//!
//! Lock-step: the robot's time advances only by the holds of its commands, so between two
//! commands it does not move at all, however long the pilot thinks; a wall-clock timer
//! would stop fast, correct pilots at random and change deterministic runs. There the
//! watchdog is not armed by commands: it acts only when the pilot's stream ends or breaks
//! and when its lease lapses (wall time, `ttl`).
//!
//! Time is injected (`now`), so the rules are tested without sleeping.

use std::sync::LazyLock;
use std::time::Duration;

use rumbo_kit::metrics::LabeledCounter;
use tokio::time::Instant;

/// `rumbo_gateway_watchdog_stops_total{reason="timeout"|"stream_end"}`.
static STOPS: LazyLock<LabeledCounter> = LazyLock::new(|| {
    LabeledCounter::new(
        "rumbo_gateway_watchdog_stops",
        "Robots stopped by the command watchdog: no command within the timeout, or the \
         pilot's Control stream ended while it held the lease",
        "reason",
        &["timeout", "stream_end"],
    )
});

/// Registers the watchdog metrics (so that they are listed before the first stop).
pub fn init_metrics() {
    LazyLock::force(&STOPS);
}

/// The watchdog of one robot.
#[derive(Debug, Clone)]
pub struct Watchdog {
    timeout: Duration,
    wall_clock: bool,
    due: Option<Instant>,
    stopped: bool,
}

impl Watchdog {
    /// `wall_clock`: armed by commands (real time) or only tripped (lock-step).
    pub fn new(timeout: Duration, wall_clock: bool) -> Self {
        Self {
            timeout,
            wall_clock,
            due: None,
            stopped: false,
        }
    }

    /// How long without a command before the robot is stopped.
    pub fn timeout(&self) -> Duration {
        self.timeout
    }

    /// Switches between real time and lock-step (known once the backend has connected).
    pub fn set_wall_clock(&mut self, wall_clock: bool) {
        self.wall_clock = wall_clock;
        if !wall_clock {
            self.due = None;
        }
    }

    /// A command was accepted at `now`: clears a watchdog stop and (re)arms.
    pub fn on_command(&mut self, now: Instant) {
        self.stopped = false;
        self.due = self.wall_clock.then(|| now + self.timeout);
    }

    /// When the watchdog fires unless a command arrives.
    pub fn deadline(&self) -> Option<Instant> {
        self.due
    }

    /// Fires if due by `now`: returns true once, and the robot must be stopped.
    pub fn poll(&mut self, now: Instant) -> bool {
        match self.due {
            Some(due) if due <= now => {
                self.due = None;
                self.stopped = true;
                STOPS.inc("timeout");
                true
            }
            _ => false,
        }
    }

    /// Stops at once (the pilot's stream ended): the robot must be stopped.
    pub fn trip(&mut self) {
        self.due = None;
        self.stopped = true;
        STOPS.inc("stream_end");
    }

    /// The robot was stopped for another reason (Stop, lease released or lapsed): nothing
    /// left to watch.
    pub fn disarm(&mut self) {
        self.due = None;
    }

    /// Whether the robot stands stopped by the watchdog.
    pub fn stopped(&self) -> bool {
        self.stopped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: Duration = Duration::from_millis(300);

    #[test]
    fn fires_once_after_the_last_command() {
        let t0 = Instant::now();
        let mut dog = Watchdog::new(T, true);
        assert_eq!(dog.deadline(), None, "not armed before a command");
        assert!(!dog.poll(t0 + Duration::from_secs(10)));
        dog.on_command(t0);
        dog.on_command(t0 + Duration::from_millis(100));
        assert_eq!(dog.deadline(), Some(t0 + Duration::from_millis(400)));
        assert!(!dog.poll(t0 + Duration::from_millis(399)));
        assert!(!dog.stopped());
        assert!(dog.poll(t0 + Duration::from_millis(400)));
        assert!(dog.stopped());
        assert!(!dog.poll(t0 + Duration::from_secs(1)), "fires once");
        dog.on_command(t0 + Duration::from_secs(2));
        assert!(!dog.stopped(), "a command clears the stop");
    }

    #[test]
    fn a_steady_10_hz_pilot_never_trips_it() {
        let t0 = Instant::now();
        let mut dog = Watchdog::new(T, true);
        for k in 0..100 {
            let now = t0 + Duration::from_millis(100 * k);
            assert!(!dog.poll(now), "cycle {k}");
            dog.on_command(now);
        }
    }

    #[test]
    fn lock_step_is_not_armed_by_wall_time() {
        let t0 = Instant::now();
        let mut dog = Watchdog::new(T, false);
        dog.on_command(t0);
        assert_eq!(dog.deadline(), None);
        assert!(!dog.poll(t0 + Duration::from_secs(60)));
        dog.trip();
        assert!(dog.stopped());
    }

    #[test]
    fn disarm_and_trip() {
        let t0 = Instant::now();
        let mut dog = Watchdog::new(T, true);
        dog.on_command(t0);
        dog.disarm();
        assert!(!dog.poll(t0 + Duration::from_secs(1)));
        assert!(!dog.stopped());
        dog.on_command(t0);
        dog.trip();
        assert!(dog.stopped());
        assert_eq!(dog.deadline(), None);
    }
}
