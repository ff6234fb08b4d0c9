//! Cooperative cancellation of long builds: a flag the caller sets and the work checks every
//! few milliseconds, returning [`GeometryError::Cancelled`]. See docs/geometry.md,
//! "Cancellation".

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Instant;

use crate::config_space::GeometryError;

/// A cancellation token: clones share one flag. [`Cancel::new`] makes a token that
/// [`Cancel::cancel`] sets; [`Cancel::until`] one that is also cancelled once a deadline
/// has passed (a budget for work tried on a thread that must not wait long);
/// [`Cancel::never`] (also the default) is never cancelled and costs nothing to check.
#[derive(Debug, Clone, Default)]
pub struct Cancel(Option<Arc<Flag>>);

#[derive(Debug, Default)]
struct Flag {
    set: AtomicBool,
    at: OnceLock<Instant>,
    /// Cancelled from then on, as if [`Cancel::cancel`] had been called (checked, not
    /// recorded: [`Cancel::cancelled_at`] keeps only an explicit cancel's time).
    deadline: Option<Instant>,
}

impl Cancel {
    /// A token that is not cancelled yet.
    pub fn new() -> Self {
        Self(Some(Arc::default()))
    }

    /// A token that is not cancelled yet, and is from `deadline` on (each check then reads
    /// the clock).
    pub fn until(deadline: Instant) -> Self {
        Self(Some(Arc::new(Flag {
            deadline: Some(deadline),
            ..Flag::default()
        })))
    }

    /// A token that is never cancelled ([`Cancel::cancel`] does nothing to it).
    pub fn never() -> Self {
        Self(None)
    }

    /// Cancels every clone of this token (the first call's time is kept).
    pub fn cancel(&self) {
        if let Some(flag) = &self.0 {
            flag.at.get_or_init(Instant::now);
            flag.set.store(true, Ordering::Release);
        }
    }

    /// Whether the token has been cancelled.
    #[inline]
    pub fn is_cancelled(&self) -> bool {
        self.0.as_ref().is_some_and(|flag| {
            flag.set.load(Ordering::Relaxed)
                || flag
                    .deadline
                    .is_some_and(|deadline| Instant::now() >= deadline)
        })
    }

    /// When it was first cancelled, if it has been.
    pub fn cancelled_at(&self) -> Option<Instant> {
        self.0.as_ref().and_then(|flag| flag.at.get().copied())
    }

    /// `Err(Cancelled)` once cancelled.
    #[inline]
    pub(crate) fn check(&self) -> Result<(), GeometryError> {
        if self.is_cancelled() {
            Err(GeometryError::Cancelled)
        } else {
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clones_share_the_flag_and_never_is_never_cancelled() {
        let token = Cancel::new();
        let clone = token.clone();
        assert!(!clone.is_cancelled() && clone.cancelled_at().is_none());
        token.cancel();
        let first = clone.cancelled_at().unwrap();
        token.cancel();
        assert!(clone.is_cancelled());
        assert_eq!(clone.cancelled_at(), Some(first), "the first call's time");
        assert_eq!(clone.check(), Err(GeometryError::Cancelled));
        let never = Cancel::never();
        never.cancel();
        assert!(!never.is_cancelled() && never.check().is_ok());
        assert!(!Cancel::default().is_cancelled());
    }

    #[test]
    fn a_deadline_cancels_once_passed_and_cancel_still_works_before() {
        let now = Instant::now();
        let passed = Cancel::until(now);
        assert!(passed.is_cancelled() && passed.check().is_err());
        assert!(
            passed.cancelled_at().is_none(),
            "a deadline is not an explicit cancel"
        );
        let later = Cancel::until(now + std::time::Duration::from_secs(3600));
        assert!(!later.is_cancelled());
        later.clone().cancel();
        assert!(later.is_cancelled() && later.cancelled_at().is_some());
    }
}
