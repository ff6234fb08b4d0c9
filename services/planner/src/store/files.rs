//! The file store: one JSON file `<data_dir>/<id>.json` per map, written atomically
//! (temporary file, sync, rename, directory sync); or memory only, when `data_dir` is
//! empty. Versions count up from 1 and are never reused. See docs/map-store.md.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::view::View;
use super::{MapRecord, StoreError};

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> StoreError + '_ {
    move |source| StoreError::Io {
        path: path.to_owned(),
        source,
    }
}

/// Files in a directory, or memory only.
pub(super) struct Files {
    dir: Option<PathBuf>,
    /// The next version to give; held while a write is under way, so writes are serialised.
    next_version: tokio::sync::Mutex<u64>,
}

impl Files {
    /// Maps kept in memory only.
    pub(super) fn memory() -> (Self, Vec<MapRecord>) {
        let files = Self {
            dir: None,
            next_version: tokio::sync::Mutex::new(1),
        };
        (files, Vec::new())
    }

    /// Opens (creating if needed) a store in `dir` and loads every map in it.
    pub(super) fn open(dir: &Path) -> Result<(Self, Vec<MapRecord>), StoreError> {
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
        let mut maps = Vec::new();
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
            maps.push(record);
        }
        let files = Self {
            dir: Some(dir.to_owned()),
            next_version: tokio::sync::Mutex::new(next_version),
        };
        Ok((files, maps))
    }

    /// Where the maps are, for logs and errors.
    pub(super) fn describe(&self) -> String {
        match &self.dir {
            Some(dir) => format!("files in {}", dir.display()),
            None => "memory".to_owned(),
        }
    }

    /// Stores `record` under its id with the next version, replacing any earlier map.
    pub(super) async fn put(
        &self,
        view: &View,
        mut record: MapRecord,
    ) -> Result<Arc<MapRecord>, StoreError> {
        let mut next_version = self.next_version.lock().await;
        record.version = *next_version;
        if let Some(dir) = &self.dir {
            let dir = dir.clone();
            let written = record.clone();
            tokio::task::spawn_blocking(move || write_atomically(&dir, &written))
                .await
                .expect("a map write does not panic")?;
        }
        *next_version += 1;
        Ok(view.put(record))
    }

    /// Removes map `id`.
    pub(super) async fn delete(&self, view: &View, id: &str) -> Result<(), StoreError> {
        let mut next_version = self.next_version.lock().await;
        if view.version(id).is_none() {
            return Err(StoreError::NotFound(id.to_owned()));
        }
        if let Some(dir) = &self.dir {
            let dir = dir.clone();
            let path = dir.join(format!("{id}.json"));
            tokio::task::spawn_blocking(move || {
                std::fs::remove_file(&path).map_err(io_error(&path))?;
                sync_dir(&dir)
            })
            .await
            .expect("a map removal does not panic")?;
        }
        // The removal takes a revision of its own (never a map's version).
        view.remove(id, *next_version);
        *next_version += 1;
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
    use crate::store::{MapStore, ObstacleRecord, check_id};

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

    #[tokio::test]
    async fn versions_increase_on_every_put_and_survive_reopen() {
        let dir = tempfile::tempdir().unwrap();
        let store = MapStore::open_files(dir.path()).unwrap();
        let v1 = store.put(record("lab")).await.unwrap().version;
        let v2 = store.put(record("lab")).await.unwrap().version;
        assert!(v2 > v1);
        store.put(record("other")).await.unwrap();
        store.delete("other").await.unwrap();
        drop(store);

        let reopened = MapStore::open_files(dir.path()).unwrap();
        assert_eq!(reopened.get("lab").unwrap().version, v2);
        assert!(matches!(
            reopened.get("other"),
            Err(StoreError::NotFound(_))
        ));
        let v3 = reopened.put(record("other")).await.unwrap().version;
        assert!(v3 > v2, "a version is never reused");
        assert_eq!(reopened.list().len(), 2);
    }

    #[tokio::test]
    async fn an_interrupted_write_leaves_the_old_map() {
        let dir = tempfile::tempdir().unwrap();
        let store = MapStore::open_files(dir.path()).unwrap();
        let old = store.put(record("lab")).await.unwrap();
        drop(store);
        // A crash after writing part of the temporary file, before the rename.
        std::fs::write(dir.path().join(".tmp-lab-99"), b"{\"id\":\"lab\",\"vers").unwrap();
        let reopened = MapStore::open_files(dir.path()).unwrap();
        assert_eq!(reopened.get("lab").unwrap(), old);
        assert!(!dir.path().join(".tmp-lab-99").exists());
    }

    #[test]
    fn a_corrupt_file_is_reported_not_ignored() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("bad.json"), b"not json").unwrap();
        assert!(matches!(
            MapStore::open_files(dir.path()),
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

    #[tokio::test]
    async fn unknown_ids_are_not_found() {
        let store = MapStore::in_memory();
        assert!(matches!(store.get("x"), Err(StoreError::NotFound(_))));
        assert!(matches!(
            store.delete("x").await,
            Err(StoreError::NotFound(_))
        ));
    }
}
