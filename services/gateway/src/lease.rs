//! The control lease: one pilot commands a robot at a time.
//!
//! A lease has a holder (a name shown to others), a token (put on every command) and a
//! time to live; every accepted command renews it. Time is injected (`now`), so the rules
//! are tested without sleeping.

use std::sync::LazyLock;
use std::time::Duration;

use rumbo_kit::metrics::LabeledCounter;
use tokio::time::Instant;

/// `rumbo_gateway_lease_changes_total{change="acquire"|"release"|"expire"}`.
static CHANGES: LazyLock<LabeledCounter> = LazyLock::new(|| {
    LabeledCounter::new(
        "rumbo_gateway_lease_changes",
        "Control leases taken, given back and lapsed, over all robots",
        "change",
        &["acquire", "release", "expire"],
    )
});

/// Registers the lease metrics (so that they are listed before the first change).
pub fn init_metrics() {
    LazyLock::force(&CHANGES);
}

/// A granted lease.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Lease {
    /// Who holds it (the name the acquirer gave).
    pub holder: String,
    /// The token that proves it.
    pub token: String,
    /// How long it lasts unless renewed.
    pub ttl: Duration,
    /// When it lapses unless renewed.
    pub expires: Instant,
}

/// Why a lease operation was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LeaseError {
    /// Someone else holds the robot.
    #[error("the robot is leased by {holder:?}")]
    Held {
        /// Who holds it.
        holder: String,
    },
    /// No lease is held (never taken, released, or expired).
    #[error("the robot has no lease: acquire one with AcquireLease")]
    Free,
    /// The token is not the current lease's.
    #[error("the lease token is not the current one; the robot is leased by {holder:?}")]
    WrongToken {
        /// Who holds the robot.
        holder: String,
    },
}

/// The lease of one robot.
#[derive(Debug, Default)]
pub struct LeaseSlot {
    current: Option<Lease>,
}

impl LeaseSlot {
    /// The current lease, unless it has lapsed by `now` (a lapsed lease is still returned
    /// by [`LeaseSlot::expire`], which the caller uses to stop the robot).
    pub fn current(&self, now: Instant) -> Option<&Lease> {
        self.current.as_ref().filter(|l| l.expires > now)
    }

    /// The holder's name, empty when free.
    pub fn holder(&self, now: Instant) -> String {
        self.current(now)
            .map(|l| l.holder.clone())
            .unwrap_or_default()
    }

    /// Takes the lease for `holder` with `token`. Refused while another lease is live.
    pub fn acquire(
        &mut self,
        now: Instant,
        holder: &str,
        ttl: Duration,
        token: String,
    ) -> Result<Lease, LeaseError> {
        if let Some(live) = self.current(now) {
            return Err(LeaseError::Held {
                holder: live.holder.clone(),
            });
        }
        let lease = Lease {
            holder: holder.to_owned(),
            token,
            ttl,
            expires: now + ttl,
        };
        self.current = Some(lease.clone());
        CHANGES.inc("acquire");
        Ok(lease)
    }

    /// Checks `token` against the live lease and renews it.
    pub fn renew(&mut self, now: Instant, token: &str) -> Result<(), LeaseError> {
        let lease = self.check(now, token)?;
        lease.expires = now + lease.ttl;
        Ok(())
    }

    /// Gives the lease back.
    pub fn release(&mut self, now: Instant, token: &str) -> Result<Lease, LeaseError> {
        self.check(now, token)?;
        CHANGES.inc("release");
        Ok(self.current.take().expect("checked"))
    }

    /// Removes a lease that has lapsed by `now`, returning it.
    pub fn expire(&mut self, now: Instant) -> Option<Lease> {
        if self.current.as_ref().is_some_and(|l| l.expires <= now) {
            CHANGES.inc("expire");
            self.current.take()
        } else {
            None
        }
    }

    /// When the live lease lapses.
    pub fn deadline(&self) -> Option<Instant> {
        self.current.as_ref().map(|l| l.expires)
    }

    /// Whether `token` is the live lease's.
    pub fn is_current(&self, now: Instant, token: &str) -> bool {
        self.current(now)
            .is_some_and(|l| constant_time_eq(l.token.as_bytes(), token.as_bytes()))
    }

    fn check(&mut self, now: Instant, token: &str) -> Result<&mut Lease, LeaseError> {
        match self.current.as_mut().filter(|l| l.expires > now) {
            None => Err(LeaseError::Free),
            Some(lease) if constant_time_eq(lease.token.as_bytes(), token.as_bytes()) => Ok(lease),
            Some(lease) => Err(LeaseError::WrongToken {
                holder: lease.holder.clone(),
            }),
        }
    }
}

/// Compares secrets without an early exit on the first differing byte.
pub fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// A fresh random token: 128 bits from the operating system, as hex.
pub fn new_token() -> String {
    use std::io::Read;
    let mut bytes = [0u8; 16];
    let from_os = std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .is_ok();
    if !from_os {
        // Fallback: std's randomly keyed SipHash over time and a counter.
        use std::hash::{BuildHasher, Hasher};
        static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        for half in bytes.chunks_mut(8) {
            let mut h = std::collections::hash_map::RandomState::new().build_hasher();
            h.write_u128(
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .unwrap_or_default()
                    .as_nanos(),
            );
            h.write_u64(COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed));
            half.copy_from_slice(&h.finish().to_le_bytes());
        }
    }
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const TTL: Duration = Duration::from_secs(5);

    #[test]
    fn one_holder_at_a_time() {
        let t0 = Instant::now();
        let mut slot = LeaseSlot::default();
        let lease = slot.acquire(t0, "alice", TTL, "a".into()).unwrap();
        assert_eq!(lease.holder, "alice");
        assert_eq!(
            slot.acquire(t0, "bob", TTL, "b".into()),
            Err(LeaseError::Held {
                holder: "alice".into()
            })
        );
        assert_eq!(slot.holder(t0), "alice");
        assert_eq!(
            slot.renew(t0, "b"),
            Err(LeaseError::WrongToken {
                holder: "alice".into()
            })
        );
        assert!(slot.renew(t0, "a").is_ok());
    }

    #[test]
    fn commands_renew_and_silence_expires() {
        let t0 = Instant::now();
        let mut slot = LeaseSlot::default();
        slot.acquire(t0, "alice", TTL, "a".into()).unwrap();
        // Renewed at 4 s: still live at 8 s, lapsed at 9 s.
        slot.renew(t0 + Duration::from_secs(4), "a").unwrap();
        assert!(slot.is_current(t0 + Duration::from_secs(8), "a"));
        assert_eq!(slot.expire(t0 + Duration::from_secs(8)), None);
        assert!(!slot.is_current(t0 + Duration::from_secs(9), "a"));
        assert_eq!(
            slot.renew(t0 + Duration::from_secs(9), "a"),
            Err(LeaseError::Free)
        );
        let lapsed = slot.expire(t0 + Duration::from_secs(9)).unwrap();
        assert_eq!(lapsed.holder, "alice");
        assert_eq!(
            slot.expire(t0 + Duration::from_secs(9)),
            None,
            "expires once"
        );
        // Free again: another pilot takes it.
        assert!(
            slot.acquire(t0 + Duration::from_secs(9), "bob", TTL, "b".into())
                .is_ok()
        );
    }

    #[test]
    fn a_lapsed_lease_can_be_taken_before_it_is_swept() {
        let t0 = Instant::now();
        let mut slot = LeaseSlot::default();
        slot.acquire(t0, "alice", TTL, "a".into()).unwrap();
        let later = t0 + TTL;
        assert!(slot.acquire(later, "bob", TTL, "b".into()).is_ok());
        assert_eq!(slot.holder(later), "bob");
    }

    #[test]
    fn release_needs_the_token() {
        let t0 = Instant::now();
        let mut slot = LeaseSlot::default();
        assert_eq!(slot.release(t0, "x"), Err(LeaseError::Free));
        slot.acquire(t0, "alice", TTL, "a".into()).unwrap();
        assert_eq!(
            slot.release(t0, "x"),
            Err(LeaseError::WrongToken {
                holder: "alice".into()
            })
        );
        assert_eq!(slot.release(t0, "a").unwrap().holder, "alice");
        assert_eq!(slot.holder(t0), "");
        assert_eq!(slot.deadline(), None);
    }

    #[test]
    fn tokens_are_fresh() {
        let a = new_token();
        let b = new_token();
        assert_eq!(a.len(), 32);
        assert_ne!(a, b);
        assert!(constant_time_eq(a.as_bytes(), a.clone().as_bytes()));
        assert!(!constant_time_eq(b"ab", b"abc"));
    }
}
