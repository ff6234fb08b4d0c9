//! Single flight: concurrent callers of one key share one build, which is cancelled when the
//! last of them goes away. See docs/planner.md, "Callers who leave".

use std::collections::HashMap;
use std::hash::Hash;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use rumbo_geometry::Cancel;
use tokio::sync::watch;

type Table<K, V> = Arc<Mutex<HashMap<K, Arc<Flight<V>>>>>;

/// The builds in flight, by key.
pub struct Flights<K, V> {
    table: Table<K, V>,
}

/// One build in flight.
struct Flight<V> {
    /// Live [`Waiter`]s; changed only under the table's lock.
    waiters: AtomicUsize,
    /// Set when the last waiter goes.
    cancel: Cancel,
    /// What a new waiter subscribes from.
    value: watch::Receiver<Option<V>>,
}

/// What [`Flights::join`] found.
pub enum Joined<K: Eq + Hash + Clone, V: Clone> {
    /// The lookup had the value: no flight.
    Ready(V),
    /// A build of the key was in flight; the caller waits for it.
    Waiting(Waiter<K, V>),
    /// No build was: the caller starts this one (and waits for it like the others).
    Leader(Build<K, V>, Waiter<K, V>),
}

impl<K: Eq + Hash + Clone, V: Clone> Default for Flights<K, V> {
    fn default() -> Self {
        Self {
            table: Arc::default(),
        }
    }
}

impl<K: Eq + Hash + Clone, V: Clone> Flights<K, V> {
    /// No build in flight.
    pub fn new() -> Self {
        Self::default()
    }

    /// Joins the build of `key` in flight; else, still under the table's lock, asks
    /// `lookup` (the cache, which a build fills before it finishes, so that no caller falls
    /// between the cache and the flight); else starts a flight that the caller builds.
    pub fn join(&self, key: &K, lookup: impl FnOnce() -> Option<V>) -> Joined<K, V> {
        let mut table = self.table.lock().expect("flights lock");
        if let Some(flight) = table.get(key) {
            flight.waiters.fetch_add(1, Ordering::Relaxed);
            return Joined::Waiting(Waiter {
                table: self.table.clone(),
                key: key.clone(),
                value: flight.value.clone(),
                flight: flight.clone(),
            });
        }
        if let Some(value) = lookup() {
            return Joined::Ready(value);
        }
        let (sender, value) = watch::channel(None);
        let flight = Arc::new(Flight {
            waiters: AtomicUsize::new(1),
            cancel: Cancel::new(),
            value: value.clone(),
        });
        table.insert(key.clone(), flight.clone());
        let build = Build {
            table: self.table.clone(),
            key: key.clone(),
            flight: flight.clone(),
            sender,
        };
        let waiter = Waiter {
            table: self.table.clone(),
            key: key.clone(),
            value,
            flight,
        };
        Joined::Leader(build, waiter)
    }

    /// How many builds are in flight.
    pub fn len(&self) -> usize {
        self.table.lock().expect("flights lock").len()
    }

    /// Whether no build is in flight.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The right and duty to run one flight's build: [`Build::finish`] hands every waiter the
/// value; dropped without it (a panic), the waiters learn that no value will come.
pub struct Build<K: Eq + Hash + Clone, V> {
    table: Table<K, V>,
    key: K,
    flight: Arc<Flight<V>>,
    sender: watch::Sender<Option<V>>,
}

impl<K: Eq + Hash + Clone, V> Build<K, V> {
    /// The key it builds.
    pub fn key(&self) -> &K {
        &self.key
    }

    /// Set once every waiter has gone: the build should stop.
    pub fn cancel(&self) -> &Cancel {
        &self.flight.cancel
    }

    /// Gives `value` to every waiter and ends the flight: later callers of the key start
    /// a new one unless their lookup finds the value (put it there first).
    pub fn finish(self, value: V) {
        self.sender.send_replace(Some(value));
        // Drop ends the flight.
    }
}

impl<K: Eq + Hash + Clone, V> Drop for Build<K, V> {
    fn drop(&mut self) {
        let mut table = self.table.lock().expect("flights lock");
        if table
            .get(&self.key)
            .is_some_and(|f| Arc::ptr_eq(f, &self.flight))
        {
            table.remove(&self.key);
        }
    }
}

/// One caller's wait for a flight; dropping it (the caller went away) counts the caller
/// out, and the last one out cancels the build.
pub struct Waiter<K: Eq + Hash + Clone, V> {
    table: Table<K, V>,
    key: K,
    value: watch::Receiver<Option<V>>,
    flight: Arc<Flight<V>>,
}

impl<K: Eq + Hash + Clone, V: Clone> Waiter<K, V> {
    /// The build's value; `None` when the build ended without one (it panicked).
    pub async fn wait(&mut self) -> Option<V> {
        let value = self.value.wait_for(Option::is_some).await.ok()?;
        value.clone()
    }

    /// The build's token (set once every waiter has gone).
    pub fn cancel(&self) -> &Cancel {
        &self.flight.cancel
    }
}

impl<K: Eq + Hash + Clone, V> Drop for Waiter<K, V> {
    fn drop(&mut self) {
        let mut table = self.table.lock().expect("flights lock");
        if self.flight.waiters.fetch_sub(1, Ordering::Relaxed) == 1 {
            // The last caller has gone: stop the build, and let a new caller start afresh
            // rather than join a build that is stopping.
            self.flight.cancel.cancel();
            if table
                .get(&self.key)
                .is_some_and(|f| Arc::ptr_eq(f, &self.flight))
            {
                table.remove(&self.key);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn leader(
        j: Joined<&'static str, u32>,
    ) -> (Build<&'static str, u32>, Waiter<&'static str, u32>) {
        match j {
            Joined::Leader(b, w) => (b, w),
            _ => panic!("expected to lead"),
        }
    }

    fn waiting(j: Joined<&'static str, u32>) -> Waiter<&'static str, u32> {
        match j {
            Joined::Waiting(w) => w,
            _ => panic!("expected to wait"),
        }
    }

    #[tokio::test]
    async fn callers_of_one_key_share_one_build() {
        let flights = Flights::new();
        let (build, mut first) = leader(flights.join(&"a", || None));
        let mut second = waiting(flights.join(&"a", || panic!("no lookup while in flight")));
        let (_other, _waits) = leader(flights.join(&"b", || None));
        assert_eq!(flights.len(), 2);
        build.finish(7);
        assert_eq!(first.wait().await, Some(7));
        assert_eq!(second.wait().await, Some(7));
        // Finished: the next caller asks the lookup (the cache) again.
        assert!(matches!(flights.join(&"a", || Some(8)), Joined::Ready(8)));
        assert_eq!(flights.len(), 1);
    }

    #[tokio::test]
    async fn the_last_caller_out_cancels_and_a_new_caller_starts_afresh() {
        let flights = Flights::new();
        let (build, first) = leader(flights.join(&"a", || None));
        let second = waiting(flights.join(&"a", || None));
        drop(first);
        assert!(!build.cancel().is_cancelled(), "one caller still waits");
        drop(second);
        assert!(build.cancel().is_cancelled());
        assert!(flights.is_empty(), "a cancelled build is not joined");
        let (fresh, _w) = leader(flights.join(&"a", || None));
        assert!(!fresh.cancel().is_cancelled());
        // The stopping build ends without touching the new flight.
        drop(build);
        assert_eq!(flights.len(), 1);
    }

    #[tokio::test]
    async fn a_build_that_ends_without_a_value_is_no_value() {
        let flights = Flights::new();
        let (build, mut first) = leader(flights.join(&"a", || None));
        drop(build);
        assert_eq!(first.wait().await, None);
        assert!(flights.is_empty());
    }
}
