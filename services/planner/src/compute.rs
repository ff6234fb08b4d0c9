//! The planner's compute stage: a fixed pool of threads for CPU-bound work (plans, map
//! builds), served in arrival order. The `Plan`/`PutMap`/`DeleteMap` handlers and the
//! mission's (re-)plans all run through it; see docs/planner.md, "The compute stage".

use std::sync::Arc;

use rumbo_geometry::Cancel;

/// A job of the compute stage.
type Job = Box<dyn FnOnce() + Send>;

/// The compute stage: CPU-bound planner work runs on a few dedicated threads (by default
/// one per core), at most one job per thread at once; further callers wait in one queue,
/// served in arrival order. A job whose caller went away while it was queued is dropped,
/// not run; a job that has started runs to the end, unless it watches the token of
/// [`ComputeStage::run_cancellable`]. The threads end when the last handle to the stage is
/// dropped. Why a stage and not `spawn_blocking`: docs/planner.md, "The
/// compute stage".
#[derive(Clone)]
pub struct ComputeStage {
    queue: std::sync::mpsc::Sender<Job>,
}

/// The job panicked (its thread carries on with the next one).
#[derive(Debug, thiserror::Error)]
#[error("the planner job panicked")]
pub struct JobPanicked;

impl ComputeStage {
    /// `threads` dedicated threads (at least one).
    pub fn new(threads: usize) -> Self {
        let (queue, jobs) = std::sync::mpsc::channel::<Job>();
        let jobs = Arc::new(std::sync::Mutex::new(jobs));
        for k in 0..threads.max(1) {
            let jobs = jobs.clone();
            std::thread::Builder::new()
                .name(format!("planner-compute-{k}"))
                .spawn(move || {
                    loop {
                        // One thread at a time waits for the next job, so the queue is
                        // served in order; the lock is released before the job runs.
                        let next = jobs.lock().expect("compute queue lock").recv();
                        let Ok(job) = next else {
                            return; // every handle is gone
                        };
                        job();
                    }
                })
                .expect("cannot start a planner compute thread");
        }
        Self { queue }
    }

    /// One thread per core (`std::thread::available_parallelism`).
    pub fn per_core() -> Self {
        Self::new(std::thread::available_parallelism().map_or(1, |n| n.get()))
    }

    /// Runs `f` on a compute thread when its turn comes, unless the caller has gone away.
    pub async fn run<T: Send + 'static>(
        &self,
        f: impl FnOnce() -> T + Send + 'static,
    ) -> Result<T, JobPanicked> {
        self.enqueue(f).await.map_err(|_| JobPanicked)
    }

    /// Runs `f` like [`ComputeStage::run`], giving it a token that is cancelled as soon as
    /// the caller goes away (this future is dropped), so that long work can stop early.
    pub async fn run_cancellable<T: Send + 'static>(
        &self,
        f: impl FnOnce(&Cancel) -> T + Send + 'static,
    ) -> Result<T, JobPanicked> {
        let cancel = Cancel::new();
        let _gone = CancelOnDrop(cancel.clone());
        self.enqueue(move || f(&cancel))
            .await
            .map_err(|_| JobPanicked)
    }

    /// Queues `f` with nobody waiting for it (a build that several callers share, which
    /// watches its own token); a panic is logged and its thread carries on.
    pub fn submit(&self, f: impl FnOnce() + Send + 'static) {
        let job: Job = Box::new(move || {
            if std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).is_err() {
                tracing::error!("a submitted planner job panicked");
            }
        });
        self.queue
            .send(job)
            .expect("the compute threads outlive the stage's handles");
    }

    /// Queues `f`; the receiver gets its value, or an error when it panicked or was dropped
    /// because the receiver had gone when its turn came.
    fn enqueue<T: Send + 'static>(
        &self,
        f: impl FnOnce() -> T + Send + 'static,
    ) -> tokio::sync::oneshot::Receiver<T> {
        let (answer, answered) = tokio::sync::oneshot::channel();
        let job: Job = Box::new(move || {
            if answer.is_closed() {
                return; // the caller went away while the job was queued
            }
            // A panic drops `answer`, which tells the caller; the thread lives on.
            if let Ok(value) = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
                let _ = answer.send(value);
            }
        });
        self.queue
            .send(job)
            .expect("the compute threads outlive the stage's handles");
        answered
    }
}

/// Cancels its token when dropped: with the future of a call, when the caller goes away.
struct CancelOnDrop(Cancel);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.cancel();
    }
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::{Barrier, Mutex, mpsc};

    use super::*;

    /// A job that blocks its turn until `release` is sent to.
    fn holder(stage: &ComputeStage) -> (mpsc::Sender<()>, impl Future<Output = ()>) {
        let (release, wait) = mpsc::channel::<()>();
        let stage = stage.clone();
        let job = async move {
            stage
                .run(move || wait.recv().expect("released"))
                .await
                .unwrap()
        };
        (release, job)
    }

    #[tokio::test]
    async fn at_most_the_limit_runs_at_once() {
        let stage = ComputeStage::new(2);
        let running = Arc::new(AtomicUsize::new(0));
        let most = Arc::new(AtomicUsize::new(0));
        // Two jobs at a time meet at the barrier: the limit is reached (a limit of one
        // would never get past it), and never exceeded.
        let barrier = Arc::new(Barrier::new(2));
        let jobs = (0..8).map(|_| {
            let (running, most, barrier) = (running.clone(), most.clone(), barrier.clone());
            stage.run(move || {
                let now = running.fetch_add(1, Ordering::SeqCst) + 1;
                most.fetch_max(now, Ordering::SeqCst);
                barrier.wait();
                running.fetch_sub(1, Ordering::SeqCst);
            })
        });
        for done in futures::future::join_all(jobs).await {
            done.unwrap();
        }
        assert_eq!(most.load(Ordering::SeqCst), 2);
    }

    #[tokio::test]
    async fn waiting_callers_are_served_in_arrival_order() {
        let stage = ComputeStage::new(1);
        let (release, held) = holder(&stage);
        let mut held = std::pin::pin!(held);
        assert!(futures::poll!(&mut held).is_pending());
        let order = Arc::new(Mutex::new(Vec::new()));
        let mut waiters: Vec<_> = (0..6)
            .map(|k| {
                let (order, stage) = (order.clone(), stage.clone());
                Box::pin(async move { stage.run(move || order.lock().unwrap().push(k)).await })
            })
            .collect();
        // Each caller joins the queue in turn (0 first), while the holder runs.
        for waiter in &mut waiters {
            assert!(futures::poll!(waiter).is_pending());
        }
        release.send(()).unwrap();
        held.await;
        // Driven as tasks started in reverse order, they still run in arrival order.
        let tasks: Vec<_> = waiters.into_iter().rev().map(tokio::spawn).collect();
        for task in tasks {
            task.await.unwrap().unwrap();
        }
        assert_eq!(*order.lock().unwrap(), vec![0, 1, 2, 3, 4, 5]);
    }

    #[tokio::test]
    async fn a_caller_that_goes_away_while_queued_never_runs() {
        let stage = ComputeStage::new(1);
        let (release, held) = holder(&stage);
        let mut held = std::pin::pin!(held);
        assert!(futures::poll!(&mut held).is_pending());
        let ran = Arc::new(AtomicUsize::new(0));
        let mut gone = Box::pin({
            let ran = ran.clone();
            stage.run(move || ran.fetch_add(1, Ordering::SeqCst))
        });
        assert!(futures::poll!(&mut gone).is_pending());
        drop(gone);
        release.send(()).unwrap();
        held.await;
        // The turn passes to the next caller; the job of the one that left was dropped.
        let next = stage.run(|| 7).await.unwrap();
        assert_eq!(next, 7);
        assert_eq!(Arc::strong_count(&ran), 1, "the queued job was dropped");
        assert_eq!(ran.load(Ordering::SeqCst), 0);
    }

    #[tokio::test]
    async fn a_panicking_job_is_an_error_and_the_stage_carries_on() {
        let stage = ComputeStage::new(1);
        let panicked = stage.run(|| -> u32 { panic!("a bug") }).await;
        assert!(matches!(panicked, Err(JobPanicked)));
        assert_eq!(stage.run(|| 3).await.unwrap(), 3);
    }

    #[tokio::test]
    async fn a_running_job_sees_its_caller_leave() {
        let stage = ComputeStage::new(1);
        let (started, running) = mpsc::channel::<()>();
        let (stopped, seen) = mpsc::channel::<std::time::Duration>();
        let mut call = Box::pin(stage.run_cancellable(move |cancel| {
            started.send(()).unwrap();
            while !cancel.is_cancelled() {
                std::thread::yield_now();
            }
            let after = cancel.cancelled_at().unwrap().elapsed();
            stopped.send(after).unwrap();
        }));
        assert!(futures::poll!(&mut call).is_pending());
        running.recv().unwrap();
        drop(call);
        let after = seen.recv().unwrap();
        assert!(after < std::time::Duration::from_secs(1), "{after:?}");
        // The token of a call that is still waited for stays clear.
        assert!(!stage.run_cancellable(|c| c.is_cancelled()).await.unwrap());
    }

    #[tokio::test]
    async fn a_submitted_job_runs_and_a_panic_spares_the_thread() {
        let stage = ComputeStage::new(1);
        let (done, ran) = mpsc::channel();
        stage.submit(|| panic!("a bug"));
        stage.submit(move || done.send(5).unwrap());
        assert_eq!(ran.recv().unwrap(), 5);
        assert_eq!(stage.run(|| 6).await.unwrap(), 6);
    }
}
