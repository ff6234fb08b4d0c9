//! The planner's map store: maps by id, each with a version that changes on every put and
//! is never reused, kept where `[planner.store]` says: JSON files in `data_dir` (the
//! default), memory, or etcd shared and watched by every replica. Every read is served
//! from the replica's own view ([`MapStore::get`] never waits for the store); puts and
//! deletes go to the store and return once the view shows them. See docs/map-store.md.

mod etcd;
mod files;
mod view;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::settings::StoreSettings;
use files::Files;
use view::View;

/// A stored map: already validated and normalised (vertices counter-clockwise, no
/// repeated or collinear ones).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapRecord {
    /// The map's id (also its file name or key).
    pub id: String,
    /// The version the store gave it at its last put; never reused (files: a count;
    /// etcd: the revision of the put).
    pub version: u64,
    /// The convex bounds (m), counter-clockwise.
    pub bounds: Vec<[f64; 2]>,
    /// The obstacles, in the order given.
    pub obstacles: Vec<ObstacleRecord>,
}

/// An obstacle of a stored map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObstacleRecord {
    /// The obstacle's id, unique in its map.
    pub id: String,
    /// Vertices (m), counter-clockwise.
    pub points: Vec<[f64; 2]>,
}

impl MapRecord {
    /// How many obstacle vertices the map has (the bounds not counted).
    pub fn vertex_count(&self) -> usize {
        self.obstacles.iter().map(|o| o.points.len()).sum()
    }
}

/// Errors of the store.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// No map has this id.
    #[error("map {0:?} not found")]
    NotFound(String),
    /// Reading or writing the data directory failed.
    #[error("cannot use the data directory {path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A map file that does not parse, or holds another id than its name says.
    #[error("stored map {path} is unreadable: {reason}")]
    Corrupt {
        /// The map file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The shared store did not answer or refused (UNAVAILABLE); maps already loaded are
    /// still served.
    #[error("the map store ({store}) is unavailable: {reason}")]
    Unavailable {
        /// Which store, and the setting that names it.
        store: String,
        /// What went wrong.
        reason: String,
    },
}

/// Checks a map id, the request field `map.id` ([`rumbo_edge::check::map_id`]: 1-128
/// characters of `[A-Za-z0-9._-]`, not starting with a dot, as it names a file or key).
pub fn check_id(id: &str) -> Result<(), rumbo_edge::FieldError> {
    rumbo_edge::check::map_id("map.id", id)
}

enum Backend {
    Files(Files),
    Etcd(etcd::Etcd),
}

/// The store (see the module documentation).
pub struct MapStore {
    view: Arc<View>,
    backend: Backend,
    /// Whether the store answers (files and memory: always).
    up: tokio::sync::watch::Receiver<bool>,
}

impl MapStore {
    fn with(view: View, backend: Backend, up: tokio::sync::watch::Receiver<bool>) -> Self {
        Self {
            view: Arc::new(view),
            backend,
            up,
        }
    }

    /// A store that keeps maps in memory only.
    pub fn in_memory() -> Self {
        let (files, maps) = Files::memory();
        Self::with(View::new(maps, 0), Backend::Files(files), always_up())
    }

    /// Opens (creating if needed) a file store in `dir` and loads every map in it.
    pub fn open_files(dir: &Path) -> Result<Self, StoreError> {
        let (files, maps) = Files::open(dir)?;
        let revision = maps.iter().map(|m| m.version).max().unwrap_or(0);
        Ok(Self::with(
            View::new(maps, revision),
            Backend::Files(files),
            always_up(),
        ))
    }

    /// Connects to etcd, loads every map under the prefix and keeps watching it (from a
    /// task of the current runtime, reconnecting by itself). With
    /// `settings.start_degraded` a store that does not answer yet is not an error: the
    /// view starts empty and fills once it does.
    pub async fn open_etcd(settings: &StoreSettings) -> Result<Self, StoreError> {
        let view = Arc::new(View::new(Vec::new(), 0));
        let (etcd, up) = etcd::Etcd::open(settings, view.clone()).await?;
        Ok(Self {
            view,
            backend: Backend::Etcd(etcd),
            up,
        })
    }

    /// Where the maps are, for logs and errors (`files in /var/lib/…`, `etcd at …`).
    pub fn describe(&self) -> String {
        match &self.backend {
            Backend::Files(files) => files.describe(),
            Backend::Etcd(etcd) => etcd.describe(),
        }
    }

    /// Whether the store answers now, and every change of it (files and memory: always).
    pub fn up(&self) -> tokio::sync::watch::Receiver<bool> {
        self.up.clone()
    }

    /// Stores `record` under its id with a new version, replacing any earlier map, and
    /// returns the stored record once this replica's view holds it.
    pub async fn put(&self, record: MapRecord) -> Result<Arc<MapRecord>, StoreError> {
        match &self.backend {
            Backend::Files(files) => files.put(&self.view, record).await,
            Backend::Etcd(etcd) => etcd.put(&self.view, record).await,
        }
    }

    /// Removes the map with this id.
    pub async fn delete(&self, id: &str) -> Result<(), StoreError> {
        match &self.backend {
            Backend::Files(files) => files.delete(&self.view, id).await,
            Backend::Etcd(etcd) => etcd.delete(&self.view, id).await,
        }
    }

    /// The map with this id, from this replica's view.
    pub fn get(&self, id: &str) -> Result<Arc<MapRecord>, StoreError> {
        self.view
            .get(id)
            .ok_or_else(|| StoreError::NotFound(id.to_owned()))
    }

    /// The current version of map `id`, if there is one.
    pub fn version(&self, id: &str) -> Option<u64> {
        self.view.version(id)
    }

    /// Every map, ordered by id.
    pub fn list(&self) -> Vec<Arc<MapRecord>> {
        self.view.list()
    }

    /// How many maps the view holds.
    pub fn len(&self) -> usize {
        self.view.len()
    }

    /// Whether the view holds no map.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// A receiver that wakes on every change of the view (a put, a delete, a
    /// resynchronisation; its value: the store's revision); a mission then reads its own
    /// map's version.
    pub fn watch(&self) -> tokio::sync::watch::Receiver<u64> {
        self.view.subscribe()
    }
}

fn always_up() -> tokio::sync::watch::Receiver<bool> {
    let (up, receiver) = tokio::sync::watch::channel(true);
    // The sender is dropped: the value stays `true` and `changed()` ends at once.
    drop(up);
    receiver
}
