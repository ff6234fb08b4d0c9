//! The beat of the real-time Follows: one thread (`rumbo-pacer`) that steps every
//! real-time loop of a rate in one pass per period (chapter 3.3's 10 Hz pilot, many robots
//! at once), on an absolute schedule that a late beat delays but never bursts, each beat
//! in two passes (every loop's [`Paced::step`], then every loop's [`Paced::publish`]).
//! Why a thread, the schedule and the two passes: `docs/pilot.md`.

use std::sync::{Arc, Condvar, Mutex, MutexGuard, Weak};
use std::time::{Duration, Instant};

use tokio::sync::Notify;

/// A loop stepped on the beat.
pub trait Paced: Send + 'static {
    /// How the loop ended.
    type Ending: Send + 'static;

    /// One step at `now` (read just before the call); `Some` ends the loop.
    fn step(&mut self, now: Instant) -> Option<Self::Ending>;

    /// Sends what the last step produced, after every loop of the beat has stepped;
    /// `Some` ends the loop. Not called after a step that ended it.
    fn publish(&mut self) -> Option<Self::Ending> {
        None
    }

    /// The ending of a loop whose step panicked with `message` (the beat goes on with
    /// the other loops; this one is stepped no more).
    fn panicked(&mut self, message: &str) -> Self::Ending;
}

enum State<P: Paced> {
    Running(P),
    Over(P, P::Ending),
    Taken,
}

struct Member<P: Paced> {
    state: Mutex<State<P>>,
    over: Notify,
}

impl<P: Paced> Member<P> {
    fn lock(&self) -> MutexGuard<'_, State<P>> {
        // A panic in a step leaves the state as it was; the loop is still whole.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// One step if the loop is still running; `false`: it is not any more (drop it).
    fn step(&self) -> bool {
        self.run(|paced| paced.step(Instant::now()))
    }

    /// The step's sends if the loop is still running; `false`: it is not any more.
    fn publish(&self) -> bool {
        self.run(P::publish)
    }

    /// `act` on the running loop, inside its lock; an ending or a panic ends it. `false`:
    /// it is not running any more.
    fn run(&self, act: impl FnOnce(&mut P) -> Option<P::Ending>) -> bool {
        let mut state = self.lock();
        let State::Running(paced) = &mut *state else {
            return false;
        };
        let acted = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| act(paced)));
        let ending = match acted {
            Ok(None) => return true,
            Ok(Some(ending)) => ending,
            Err(panic) => {
                let message = panic
                    .downcast_ref::<&str>()
                    .map(|s| (*s).to_owned())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "a panic".to_owned());
                paced.panicked(&message)
            }
        };
        let State::Running(paced) = std::mem::replace(&mut *state, State::Taken) else {
            unreachable!("the state was Running above");
        };
        *state = State::Over(paced, ending);
        drop(state);
        self.over.notify_one();
        false
    }
}

/// A loop on the beat, as its owner holds it.
pub struct Membership<P: Paced> {
    member: Arc<Member<P>>,
}

impl<P: Paced> Membership<P> {
    /// Waits until the loop ends by itself (its step answered an ending).
    pub async fn ended(&self) {
        self.member.over.notified().await;
    }

    /// Takes the loop off the beat: with its ending if it ended by itself. `None` once
    /// taken.
    pub fn take(&self) -> Option<(P, Option<P::Ending>)> {
        match std::mem::replace(&mut *self.member.lock(), State::Taken) {
            State::Running(paced) => Some((paced, None)),
            State::Over(paced, ending) => Some((paced, Some(ending))),
            State::Taken => None,
        }
    }
}

impl<P: Paced> Drop for Membership<P> {
    fn drop(&mut self) {
        drop(self.take());
    }
}

struct Inbox<P: Paced> {
    joining: Vec<(Duration, Arc<Member<P>>)>,
    closed: bool,
    /// The beat thread, once spawned.
    thread: Option<std::thread::JoinHandle<()>>,
    started: bool,
}

struct Shared<P: Paced> {
    inbox: Mutex<Inbox<P>>,
    wake: Condvar,
}

impl<P: Paced> Shared<P> {
    fn lock(&self) -> MutexGuard<'_, Inbox<P>> {
        self.inbox.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The loops of one period.
struct Group<P: Paced> {
    period: Duration,
    next: Instant,
    members: Vec<Arc<Member<P>>>,
}

/// The beat: one thread for every rate, spawned on the first [`Pacer::join`] and ended
/// when the pacer is dropped.
pub struct Pacer<P: Paced> {
    shared: Arc<Shared<P>>,
}

impl<P: Paced> std::fmt::Debug for Pacer<P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pacer").finish_non_exhaustive()
    }
}

impl<P: Paced> Default for Pacer<P> {
    fn default() -> Self {
        Self::new()
    }
}

impl<P: Paced> Pacer<P> {
    /// A pacer with no members; its threads start with the first [`Pacer::join`].
    pub fn new() -> Self {
        Self {
            shared: Arc::new(Shared {
                inbox: Mutex::new(Inbox {
                    joining: Vec::new(),
                    closed: false,
                    thread: None,
                    started: false,
                }),
                wake: Condvar::new(),
            }),
        }
    }

    /// Puts `paced` on the beat of `period` (> 0). Its first step comes on that beat's
    /// next deadline (one period after now for a new beat). Errors: the thread could not
    /// be spawned.
    pub fn join(&self, period: Duration, paced: P) -> std::io::Result<Membership<P>> {
        assert!(!period.is_zero(), "a beat needs a period > 0");
        let member = Arc::new(Member {
            state: Mutex::new(State::Running(paced)),
            over: Notify::new(),
        });
        let mut inbox = self.shared.lock();
        if !inbox.started {
            let shared = Arc::downgrade(&self.shared);
            let thread = std::thread::Builder::new()
                .name("rumbo-pacer".into())
                .spawn(move || beat(&shared))?;
            inbox.thread = Some(thread);
            inbox.started = true;
        }
        inbox.joining.push((period, member.clone()));
        drop(inbox);
        self.shared.wake.notify_one();
        Ok(Membership { member })
    }
}

impl<P: Paced> Drop for Pacer<P> {
    fn drop(&mut self) {
        self.shared.lock().closed = true;
        self.shared.wake.notify_one();
    }
}

/// A beat later than this restarts the schedule (tokio's `Interval` uses the same 5 ms).
pub const LATE: Duration = Duration::from_millis(5);

/// The deadline after the beat due at `due`, which woke at `woke` and finished its steps
/// at `done`: one period later on the absolute schedule, or one period after the wake if
/// the beat was late by more than [`LATE`], or one period after `done` if its steps ran
/// past the next deadline. A stall thus makes one long period, not a long one and then a
/// short one, nor a burst of catch-up steps.
fn next_deadline(due: Instant, period: Duration, woke: Instant, done: Instant) -> Instant {
    let next = if woke.saturating_duration_since(due) > LATE {
        woke + period
    } else {
        due + period
    };
    if next <= done { done + period } else { next }
}

/// The beat thread: waits for the earliest deadline (or a join), steps the groups due.
fn beat<P: Paced>(shared: &Weak<Shared<P>>) {
    let mut groups: Vec<Group<P>> = Vec::new();
    loop {
        let Some(shared) = shared.upgrade() else {
            return;
        };
        let mut inbox = shared.lock();
        loop {
            if inbox.closed {
                return;
            }
            if !inbox.joining.is_empty() {
                break;
            }
            let due = groups.iter().map(|g| g.next).min();
            match due {
                None => inbox = shared.wake.wait(inbox).unwrap_or_else(|e| e.into_inner()),
                Some(due) => {
                    let now = Instant::now();
                    if now >= due {
                        break;
                    }
                    inbox = shared
                        .wake
                        .wait_timeout(inbox, due - now)
                        .unwrap_or_else(|e| e.into_inner())
                        .0;
                }
            }
        }
        let joining = std::mem::take(&mut inbox.joining);
        drop(inbox);
        drop(shared);
        for (period, member) in joining {
            match groups.iter_mut().find(|g| g.period == period) {
                Some(group) => group.members.push(member),
                None => groups.push(Group {
                    period,
                    next: Instant::now() + period,
                    members: vec![member],
                }),
            }
        }
        for group in &mut groups {
            let woke = Instant::now();
            if woke < group.next {
                continue;
            }
            group.members.retain(|m| m.step());
            group.members.retain(|m| m.publish());
            let done = Instant::now();
            group.next = next_deadline(group.next, group.period, woke, done);
            rumbo_kit::metrics::control_beat(done - woke);
        }
        groups.retain(|g| !g.members.is_empty());
        rumbo_kit::metrics::control_loops(groups.iter().map(|g| g.members.len()).sum());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Counts its steps and ends after `steps`; records when it was stepped.
    struct Counter {
        steps: usize,
        at: Vec<Instant>,
    }

    impl Paced for Counter {
        type Ending = usize;
        fn step(&mut self, now: Instant) -> Option<usize> {
            self.at.push(now);
            assert!(self.steps > 0, "a counter of no steps");
            (self.at.len() >= self.steps).then_some(self.at.len())
        }
        fn panicked(&mut self, message: &str) -> usize {
            assert!(message.contains("a counter of no steps"), "{message}");
            usize::MAX
        }
    }

    fn counter(steps: usize) -> Counter {
        Counter {
            steps,
            at: Vec::new(),
        }
    }

    fn periods(at: &[Instant]) -> Vec<f64> {
        at.windows(2).map(|w| (w[1] - w[0]).as_secs_f64()).collect()
    }

    #[tokio::test]
    async fn loops_are_stepped_at_their_own_periods_and_their_endings_reported() {
        let pacer = Pacer::new();
        let joined = Instant::now();
        let fast = pacer.join(Duration::from_millis(10), counter(10)).unwrap();
        let slow = pacer.join(Duration::from_millis(40), counter(3)).unwrap();
        tokio::time::timeout(Duration::from_secs(10), fast.ended())
            .await
            .expect("the 10 ms loop ends after 10 steps");
        tokio::time::timeout(Duration::from_secs(10), slow.ended())
            .await
            .expect("the 40 ms loop ends after 3 steps");
        let (fast, ending) = fast.take().unwrap();
        assert_eq!(ending, Some(10));
        let (slow, ending) = slow.take().unwrap();
        assert_eq!(ending, Some(3));
        // Each loop kept its own period and was never early: the schedule is absolute from
        // the beat's start (after the join), so the k-th step comes k periods after the join
        // or later (a late step does not make the next one early, but it can make the gap
        // to it short), and all of them within a generous bound for a loaded machine.
        for (c, period) in [(&fast, 0.010), (&slow, 0.040)] {
            for (k, at) in c.at.iter().enumerate() {
                let since = (*at - joined).as_secs_f64();
                assert!(since >= (k + 1) as f64 * period, "step {k}: {:?}", c.at);
            }
        }
        let span = (fast.at[9] - fast.at[0]).as_secs_f64();
        assert!(span < 9.0 * 0.010 + 2.0, "{:?}", periods(&fast.at));
    }

    #[tokio::test]
    async fn a_loop_taken_off_the_beat_is_not_stepped_again() {
        let pacer = Pacer::new();
        let member = pacer
            .join(Duration::from_millis(5), counter(usize::MAX))
            .unwrap();
        let other = pacer.join(Duration::from_millis(5), counter(30)).unwrap();
        tokio::time::sleep(Duration::from_millis(30)).await;
        let (taken, ending) = member.take().expect("running");
        assert_eq!(ending, None, "it did not end by itself");
        assert!(member.take().is_none(), "taken once");
        let steps = taken.at.len();
        // The other loop of the same beat goes on to its end.
        tokio::time::timeout(Duration::from_secs(10), other.ended())
            .await
            .expect("the other loop ends");
        assert_eq!(other.take().unwrap().1, Some(30));
        assert_eq!(taken.at.len(), steps);
    }

    #[tokio::test]
    async fn a_loop_that_panics_ends_with_its_panic_and_the_beat_goes_on() {
        let pacer = Pacer::new();
        let other = pacer.join(Duration::from_millis(5), counter(20)).unwrap();
        let broken = pacer.join(Duration::from_millis(5), counter(0)).unwrap();
        tokio::time::timeout(Duration::from_secs(10), broken.ended())
            .await
            .expect("the panicking loop ends");
        let (stepped, ending) = broken.take().unwrap();
        assert_eq!(ending, Some(usize::MAX), "its ending is the panic's");
        assert_eq!(stepped.at.len(), 1, "stepped once, not again");
        tokio::time::timeout(Duration::from_secs(10), other.ended())
            .await
            .expect("the other loop of the beat goes on to its end");
        assert_eq!(other.take().unwrap().1, Some(20));
    }

    #[tokio::test]
    async fn every_loop_of_a_beat_steps_before_any_publishes_and_a_publish_can_end_it() {
        // Each loop logs its steps and publishes as (beat, loop, what); the second ends on
        // its third publish.
        type Log = Arc<Mutex<Vec<(usize, usize, &'static str)>>>;
        struct Logged {
            id: usize,
            beats: usize,
            log: Log,
            end_on_publish: usize,
        }
        impl Paced for Logged {
            type Ending = &'static str;
            fn step(&mut self, _: Instant) -> Option<&'static str> {
                self.beats += 1;
                self.log.lock().unwrap().push((self.beats, self.id, "step"));
                None
            }
            fn publish(&mut self) -> Option<&'static str> {
                self.log
                    .lock()
                    .unwrap()
                    .push((self.beats, self.id, "publish"));
                (self.beats == self.end_on_publish).then_some("published")
            }
            fn panicked(&mut self, _: &str) -> &'static str {
                "panicked"
            }
        }
        let log: Log = Arc::default();
        let logged = |id, end_on_publish| Logged {
            id,
            beats: 0,
            log: log.clone(),
            end_on_publish,
        };
        let pacer = Pacer::new();
        // Long enough for both joins to land before the first beat on a loaded machine.
        let period = Duration::from_millis(50);
        let a = pacer.join(period, logged(0, 6)).unwrap();
        let b = pacer.join(period, logged(1, 3)).unwrap();
        tokio::time::timeout(Duration::from_secs(10), a.ended())
            .await
            .expect("a ends on its 6th publish");
        assert_eq!(b.take().unwrap().1, Some("published"));
        assert_eq!(a.take().unwrap().1, Some("published"));
        let log = log.lock().unwrap().clone();
        // Both joined before the first beat (the join wakes the thread, which only steps
        // once a period has gone by): beats 1..=3 hold both loops, steps first.
        for beat in 1..=3 {
            let this: Vec<_> = log.iter().filter(|e| e.0 == beat).collect();
            assert_eq!(this.len(), 4, "beat {beat}: {this:?}");
            assert!(this[..2].iter().all(|e| e.2 == "step"), "{this:?}");
            assert!(this[2..].iter().all(|e| e.2 == "publish"), "{this:?}");
        }
        // b ended on its third publish: not stepped again; a went on alone.
        assert!(!log.iter().any(|e| e.1 == 1 && e.0 > 3), "{log:?}");
        assert_eq!(log.iter().filter(|e| e.1 == 0).count(), 12, "{log:?}");
    }

    #[test]
    fn the_schedule_is_absolute_for_small_lateness_and_restarts_after_a_stall() {
        let t0 = Instant::now();
        let ms = Duration::from_millis;
        let p = ms(100);
        // On time, or late by up to LATE: the next deadline stays on the grid.
        assert_eq!(next_deadline(t0, p, t0, t0 + ms(1)), t0 + p);
        assert_eq!(next_deadline(t0, p, t0 + ms(4), t0 + ms(5)), t0 + p);
        // A 30 ms stall: one period after the late wake.
        assert_eq!(next_deadline(t0, p, t0 + ms(30), t0 + ms(31)), t0 + ms(130));
        // Steps that ran past the next deadline: one period after they finished.
        assert_eq!(next_deadline(t0, p, t0, t0 + ms(150)), t0 + ms(250));
    }

    #[test]
    fn a_late_beat_restarts_the_schedule_instead_of_bursting() {
        // A loop whose step takes 3 periods: each beat is late by more than a period, so
        // the next one comes a full period after it, never at once.
        struct Slow {
            at: Vec<Instant>,
        }
        impl Paced for Slow {
            type Ending = ();
            fn step(&mut self, now: Instant) -> Option<()> {
                self.at.push(now);
                std::thread::sleep(Duration::from_millis(15));
                (self.at.len() >= 5).then_some(())
            }
            fn panicked(&mut self, _: &str) {}
        }
        let pacer = Pacer::new();
        let member = pacer
            .join(Duration::from_millis(5), Slow { at: Vec::new() })
            .unwrap();
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_time()
            .build()
            .unwrap();
        runtime.block_on(async {
            tokio::time::timeout(Duration::from_secs(10), member.ended())
                .await
                .expect("ends after 5 steps");
        });
        let (slow, _) = member.take().unwrap();
        for gap in periods(&slow.at) {
            assert!(
                gap >= 0.015 + 0.005 - 1e-4,
                "a catch-up step came {gap} s after"
            );
        }
    }

    #[test]
    fn a_dropped_membership_leaves_the_beat_and_dropping_the_pacer_ends_its_thread() {
        struct Flagged(Arc<std::sync::atomic::AtomicUsize>);
        impl Paced for Flagged {
            type Ending = ();
            fn step(&mut self, _: Instant) -> Option<()> {
                self.0.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                None
            }
            fn panicked(&mut self, _: &str) {}
        }
        let steps = Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let pacer = Pacer::new();
        let member = pacer
            .join(Duration::from_millis(2), Flagged(steps.clone()))
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        while steps.load(std::sync::atomic::Ordering::SeqCst) < 3 && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(2));
        }
        assert!(
            steps.load(std::sync::atomic::Ordering::SeqCst) >= 3,
            "it is stepped"
        );
        drop(member);
        // The loop itself is dropped with its membership (the beat holds no other copy).
        assert_eq!(Arc::strong_count(&steps), 1, "the loop was dropped");
        let after = steps.load(std::sync::atomic::Ordering::SeqCst);
        std::thread::sleep(Duration::from_millis(20));
        assert_eq!(
            steps.load(std::sync::atomic::Ordering::SeqCst),
            after,
            "not stepped again"
        );

        let thread = pacer
            .shared
            .lock()
            .thread
            .take()
            .expect("the beat thread was spawned");
        drop(pacer);
        let (done, joined) = std::sync::mpsc::channel();
        std::thread::spawn(move || done.send(thread.join().is_ok()));
        assert_eq!(
            joined.recv_timeout(Duration::from_secs(5)),
            Ok(true),
            "the beat thread ends when its pacer is dropped"
        );
    }
}
