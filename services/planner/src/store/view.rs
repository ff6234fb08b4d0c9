//! The replica's own view of the stored maps: every read of the planner is served from
//! it (no store round trip), and its revision wakes whoever waits for a change.

use std::collections::BTreeMap;
use std::sync::{Arc, RwLock};

use super::MapRecord;

/// Maps by id, as of a revision of the store.
pub(super) struct View {
    maps: RwLock<BTreeMap<String, Arc<MapRecord>>>,
    /// The store's revision the view reflects: the newest version given (files, memory) or
    /// the last etcd event or resynchronisation applied.
    revision: tokio::sync::watch::Sender<u64>,
}

impl View {
    pub(super) fn new(maps: Vec<MapRecord>, revision: u64) -> Self {
        let view = Self {
            maps: RwLock::new(BTreeMap::new()),
            revision: tokio::sync::watch::channel(0).0,
        };
        view.replace(maps, revision);
        view
    }

    pub(super) fn get(&self, id: &str) -> Option<Arc<MapRecord>> {
        self.maps.read().expect("view lock").get(id).cloned()
    }

    pub(super) fn version(&self, id: &str) -> Option<u64> {
        self.maps
            .read()
            .expect("view lock")
            .get(id)
            .map(|r| r.version)
    }

    pub(super) fn list(&self) -> Vec<Arc<MapRecord>> {
        self.maps
            .read()
            .expect("view lock")
            .values()
            .cloned()
            .collect()
    }

    pub(super) fn len(&self) -> usize {
        self.maps.read().expect("view lock").len()
    }

    pub(super) fn subscribe(&self) -> tokio::sync::watch::Receiver<u64> {
        self.revision.subscribe()
    }

    /// Stores `record` (whose version is its revision) unless the view already holds that
    /// map at this version or a newer one; returns the record the view holds.
    pub(super) fn put(&self, record: MapRecord) -> Arc<MapRecord> {
        let revision = record.version;
        let held = {
            let mut maps = self.maps.write().expect("view lock");
            match maps.get(&record.id) {
                Some(held) if held.version >= revision => held.clone(),
                _ => {
                    let record = Arc::new(record);
                    maps.insert(record.id.clone(), record.clone());
                    record
                }
            }
        };
        self.advance(revision);
        held
    }

    /// Removes map `id` as of `revision` (unless the view holds a newer version of it);
    /// whether it was there.
    pub(super) fn remove(&self, id: &str, revision: u64) -> bool {
        let removed = {
            let mut maps = self.maps.write().expect("view lock");
            match maps.get(id) {
                Some(held) if held.version < revision => maps.remove(id).is_some(),
                _ => false,
            }
        };
        self.advance(revision);
        removed
    }

    /// Every map at once, as of `revision` (a load or a resynchronisation).
    pub(super) fn replace(&self, maps: Vec<MapRecord>, revision: u64) {
        let maps = maps
            .into_iter()
            .map(|r| (r.id.clone(), Arc::new(r)))
            .collect();
        *self.maps.write().expect("view lock") = maps;
        self.revision.send_replace(revision);
    }

    /// Marks the view as of `revision` (never backwards), waking the waiters.
    pub(super) fn advance(&self, revision: u64) {
        self.revision.send_if_modified(|r| {
            let newer = revision > *r;
            if newer {
                *r = revision;
            }
            newer
        });
    }
}
