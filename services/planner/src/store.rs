//! The planner's map store: maps by id, each with a version that changes on every put
//! (never reused), one JSON file `<data_dir>/<id>.json` each, written atomically (temporary
//! file, sync, rename, directory sync). See docs/planner.md, "Maps".

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::RwLock;

use serde::{Deserialize, Serialize};

/// A stored map, as it is written to disk: already validated and normalised (vertices
/// counter-clockwise, no repeated or collinear ones).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapRecord {
    /// The map's id (also its file name).
    pub id: String,
    /// The version the store gave it at its last put; never reused.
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
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> StoreError + '_ {
    move |source| StoreError::Io {
        path: path.to_owned(),
        source,
    }
}

/// Checks a map id, the request field `map.id` ([`rumbo_edge::check::map_id`]: 1-128
/// characters of `[A-Za-z0-9._-]`, not starting with a dot, as it names a file).
pub fn check_id(id: &str) -> Result<(), rumbo_edge::FieldError> {
    rumbo_edge::check::map_id("map.id", id)
}

struct Inner {
    maps: BTreeMap<String, MapRecord>,
    next_version: u64,
}

/// The store. Reads are concurrent; writes are serialised.
pub struct MapStore {
    dir: Option<PathBuf>,
    inner: RwLock<Inner>,
}

impl MapStore {
    /// A store that keeps maps in memory only.
    pub fn in_memory() -> Self {
        Self {
            dir: None,
            inner: RwLock::new(Inner {
                maps: BTreeMap::new(),
                next_version: 1,
            }),
        }
    }

    /// Opens (creating if needed) a store in `dir` and loads every map in it.
    pub fn open(dir: &Path) -> Result<Self, StoreError> {
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
        let mut maps = BTreeMap::new();
        let mut next_version = 1;
        for entry in std::fs::read_dir(dir).map_err(io_error(dir))? {
            let entry = entry.map_err(io_error(dir))?;
            let path = entry.path();
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.starts_with(".tmp-") {
                // An interrupted write: the rename never happened, so the old map stands.
                let _ = std::fs::remove_file(&path);
                continue;
            }
            let Some(id) = name.strip_suffix(".json") else {
                continue;
            };
            let bytes = std::fs::read(&path).map_err(io_error(&path))?;
            let record: MapRecord =
                serde_json::from_slice(&bytes).map_err(|e| StoreError::Corrupt {
                    path: path.clone(),
                    reason: e.to_string(),
                })?;
            if record.id != id {
                return Err(StoreError::Corrupt {
                    path,
                    reason: format!("holds map {:?}, not {id:?}", record.id),
                });
            }
            next_version = next_version.max(record.version + 1);
            maps.insert(record.id.clone(), record);
        }
        Ok(Self {
            dir: Some(dir.to_owned()),
            inner: RwLock::new(Inner { maps, next_version }),
        })
    }

    /// Stores `record` under its id with a new version, replacing any earlier map, and
    /// returns the stored record.
    pub fn put(&self, mut record: MapRecord) -> Result<MapRecord, StoreError> {
        let mut inner = self.inner.write().expect("map store lock");
        record.version = inner.next_version;
        if let Some(dir) = &self.dir {
            write_atomically(dir, &record)?;
        }
        inner.next_version += 1;
        inner.maps.insert(record.id.clone(), record.clone());
        Ok(record)
    }

    /// The map with this id.
    pub fn get(&self, id: &str) -> Result<MapRecord, StoreError> {
        let inner = self.inner.read().expect("map store lock");
        inner
            .maps
            .get(id)
            .cloned()
            .ok_or_else(|| StoreError::NotFound(id.to_owned()))
    }

    /// Every map, ordered by id.
    pub fn list(&self) -> Vec<MapRecord> {
        self.inner
            .read()
            .expect("map store lock")
            .maps
            .values()
            .cloned()
            .collect()
    }

    /// Removes the map with this id.
    pub fn delete(&self, id: &str) -> Result<(), StoreError> {
        let mut inner = self.inner.write().expect("map store lock");
        if !inner.maps.contains_key(id) {
            return Err(StoreError::NotFound(id.to_owned()));
        }
        if let Some(dir) = &self.dir {
            let path = dir.join(format!("{id}.json"));
            std::fs::remove_file(&path).map_err(io_error(&path))?;
            sync_dir(dir)?;
        }
        inner.maps.remove(id);
        Ok(())
    }
}

fn write_atomically(dir: &Path, record: &MapRecord) -> Result<(), StoreError> {
    let bytes = serde_json::to_vec(record).expect("a map record always serialises");
    let final_path = dir.join(format!("{}.json", record.id));
    let tmp_path = dir.join(format!(".tmp-{}-{}", record.id, record.version));
    {
        let mut file = std::fs::File::create(&tmp_path).map_err(io_error(&tmp_path))?;
        file.write_all(&bytes).map_err(io_error(&tmp_path))?;
        file.sync_all().map_err(io_error(&tmp_path))?;
    }
    std::fs::rename(&tmp_path, &final_path).map_err(io_error(&final_path))?;
    sync_dir(dir)
}

fn sync_dir(dir: &Path) -> Result<(), StoreError> {
    std::fs::File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(io_error(dir))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(id: &str) -> MapRecord {
        MapRecord {
            id: id.into(),
            version: 0,
            bounds: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
            obstacles: vec![ObstacleRecord {
                id: "a".into(),
                points: vec![[0.2, 0.2], [0.4, 0.2], [0.3, 0.4]],
            }],
        }
    }

    #[test]
    fn versions_increase_on_every_put_and_survive_reopen() {
        let dir = tempfile::tempdir().unwrap();
        let store = MapStore::open(dir.path()).unwrap();
        let v1 = store.put(record("lab")).unwrap().version;
        let v2 = store.put(record("lab")).unwrap().version;
        assert!(v2 > v1);
        store.put(record("other")).unwrap();
        store.delete("other").unwrap();
        drop(store);

        let reopened = MapStore::open(dir.path()).unwrap();
        assert_eq!(reopened.get("lab").unwrap().version, v2);
        assert!(matches!(
            reopened.get("other"),
            Err(StoreError::NotFound(_))
        ));
        let v3 = reopened.put(record("other")).unwrap().version;
        assert!(v3 > v2, "a version is never reused");
        assert_eq!(reopened.list().len(), 2);
    }

    #[test]
    fn an_interrupted_write_leaves_the_old_map() {
        let dir = tempfile::tempdir().unwrap();
        let store = MapStore::open(dir.path()).unwrap();
        let old = store.put(record("lab")).unwrap();
        drop(store);
        // A crash after writing part of the temporary file, before the rename.
        std::fs::write(dir.path().join(".tmp-lab-99"), b"{\"id\":\"lab\",\"vers").unwrap();
        let reopened = MapStore::open(dir.path()).unwrap();
        assert_eq!(reopened.get("lab").unwrap(), old);
        assert!(!dir.path().join(".tmp-lab-99").exists());
    }

    #[test]
    fn a_corrupt_file_is_reported_not_ignored() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("bad.json"), b"not json").unwrap();
        assert!(matches!(
            MapStore::open(dir.path()),
            Err(StoreError::Corrupt { .. })
        ));
    }

    #[test]
    fn ids_are_checked() {
        assert!(check_id("lab-1.v2_x").is_ok());
        for bad in ["", ".hidden", "a/b", "a b", &"x".repeat(129)] {
            assert!(check_id(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn unknown_ids_are_not_found() {
        let store = MapStore::in_memory();
        assert!(matches!(store.get("x"), Err(StoreError::NotFound(_))));
        assert!(matches!(store.delete("x"), Err(StoreError::NotFound(_))));
    }
}
