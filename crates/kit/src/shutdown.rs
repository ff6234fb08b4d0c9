//! The shutdown signal shared by a server and its handlers.

use tokio_util::sync::CancellationToken;

/// A cloneable shutdown signal. [`serve`](crate::serve) triggers it when the server starts
/// draining; the global layer then ends every open response stream with UNAVAILABLE, and
/// handlers that hold background work (robot connections, control loops) can watch it too.
#[derive(Clone, Debug, Default)]
pub struct Shutdown(CancellationToken);

impl Shutdown {
    /// A signal that has not fired.
    pub fn new() -> Self {
        Self::default()
    }

    /// Fires the signal (idempotent).
    pub fn trigger(&self) {
        self.0.cancel();
    }

    /// Whether the signal has fired.
    pub fn is_triggered(&self) -> bool {
        self.0.is_cancelled()
    }

    /// Completes when the signal fires.
    pub async fn wait(&self) {
        self.0.cancelled().await
    }

    /// An owned future that completes when the signal fires.
    pub fn wait_owned(&self) -> tokio_util::sync::WaitForCancellationFutureOwned {
        self.0.clone().cancelled_owned()
    }
}

/// SIGTERM and SIGINT (Ctrl-C), watched from the moment [`TerminationSignal::install`]
/// returns: a signal that arrives before anyone awaits [`TerminationSignal::wait`] is kept,
/// not lost (and does not kill the process with the default action).
pub struct TerminationSignal {
    #[cfg(unix)]
    term: tokio::signal::unix::Signal,
    #[cfg(unix)]
    int: tokio::signal::unix::Signal,
}

impl TerminationSignal {
    /// Registers the handlers now. Must be called inside a tokio runtime.
    pub fn install() -> std::io::Result<Self> {
        #[cfg(unix)]
        {
            use tokio::signal::unix::{SignalKind, signal};
            Ok(Self {
                term: signal(SignalKind::terminate())?,
                int: signal(SignalKind::interrupt())?,
            })
        }
        #[cfg(not(unix))]
        {
            Ok(Self {})
        }
    }

    /// Completes when SIGTERM or SIGINT arrives (or has arrived since `install`).
    pub async fn wait(&mut self) {
        #[cfg(unix)]
        tokio::select! {
            _ = self.int.recv() => tracing::info!("received SIGINT"),
            _ = self.term.recv() => tracing::info!("received SIGTERM"),
        }
        #[cfg(not(unix))]
        {
            let _ = &mut self;
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}

/// Completes on SIGTERM or SIGINT (Ctrl-C), watching from the first poll.
pub async fn termination_signal() {
    match TerminationSignal::install() {
        Ok(mut signal) => signal.wait().await,
        Err(err) => {
            tracing::warn!(%err, "cannot watch SIGTERM/SIGINT; only Ctrl-C stops this process");
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}
