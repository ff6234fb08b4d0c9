//! The etcd store: a map is one key `<prefix><id>` whose value is its record (JSON), or,
//! for a map larger than one etcd request may carry, a manifest naming its chunks under
//! `<prefix>.chunks/<id>/<sha256>/`, written before the manifest. A map's version is the
//! revision of the put that wrote its key. Every replica loads the prefix, then watches it
//! from the next revision, reconnecting and resynchronising by itself. Design and
//! failure behaviour: docs/map-store.md.

use std::collections::HashMap;
use std::future::Future;
use std::sync::{Arc, LazyLock};
use std::time::{Duration, Instant};

use rumbo_etcd::etcdserverpb::{
    DeleteRangeRequest, PutRequest, RangeRequest, WatchCreateRequest, WatchRequest,
    watch_request::RequestUnion,
};
use rumbo_etcd::mvccpb::{KeyValue, event::EventType};
use rumbo_etcd::{KvClient, WatchClient, prefix_end};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use tonic::transport::Channel;

use super::view::View;
use super::{MapRecord, StoreError, check_id};
use crate::settings::StoreSettings;

/// The most bytes of a map's JSON in one key: etcd refuses requests over 1.5 MiB by
/// default (`--max-request-bytes`).
const CHUNK_BYTES: usize = 1_000_000;
/// What a map key's value says it is.
const FORMAT: &str = "rumbo.map/1";
/// Replies may hold many maps (a load, a watch batch): well beyond tonic's 4 MiB default.
const MAX_REPLY_BYTES: usize = 1 << 30;
/// How many times a request that reached no member is sent (see `Client::call`).
const ATTEMPTS: usize = 4;
/// Chunks seen on the watch before their manifest are kept up to this many bytes.
const MAX_PENDING_BYTES: usize = 64 << 20;

static STORE_UP: LazyLock<rumbo_kit::metrics::Gauge> = LazyLock::new(|| {
    rumbo_kit::metrics::gauge(
        "rumbo_planner_store_up",
        "Whether the planner's map store answers (1) or not (0); files and memory: always 1",
    )
});

/// A map key's value.
#[derive(Debug, Serialize, Deserialize)]
struct Head {
    /// [`FORMAT`].
    format: String,
    /// The map itself (its `version` is not read: the key's revision is).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    map: Option<MapRecord>,
    /// Or where its JSON is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    chunks: Option<Chunks>,
}

/// A chunked map's JSON: `count` keys `<prefix>.chunks/<id>/<sha256>/<k>` (k = 000000…)
/// that together hold `bytes` bytes whose SHA-256 is `sha256`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Chunks {
    sha256: String,
    count: usize,
    bytes: usize,
}

/// What a key under the prefix is.
enum Key {
    /// A map's key.
    Map(String),
    /// A chunk of a map's JSON.
    Chunk,
    /// Anything else (logged and skipped).
    Foreign(String),
}

/// The keys of the store.
struct Layout {
    prefix: Vec<u8>,
}

impl Layout {
    fn map(&self, id: &str) -> Vec<u8> {
        [&self.prefix[..], id.as_bytes()].concat()
    }

    fn chunk_dir(&self, id: &str, sha256: &str) -> Vec<u8> {
        [
            &self.prefix[..],
            format!(".chunks/{id}/{sha256}/").as_bytes(),
        ]
        .concat()
    }

    fn chunk(&self, id: &str, sha256: &str, k: usize) -> Vec<u8> {
        [self.chunk_dir(id, sha256), format!("{k:06}").into_bytes()].concat()
    }

    fn classify(&self, key: &[u8]) -> Key {
        let rest = key.strip_prefix(&self.prefix[..]).unwrap_or(key);
        let text = String::from_utf8_lossy(rest);
        if rest.starts_with(b".chunks/") {
            Key::Chunk
        } else if check_id(&text).is_ok() {
            Key::Map(text.into_owned())
        } else {
            Key::Foreign(String::from_utf8_lossy(key).into_owned())
        }
    }
}

/// The requests to etcd, with the setting that names it in every error.
#[derive(Clone)]
struct Client {
    kv: KvClient<Channel>,
    layout: Arc<Layout>,
    timeout: Duration,
    name: Arc<str>,
}

/// The etcd backend of [`super::MapStore`].
pub(super) struct Etcd {
    client: Client,
    sync: tokio::task::AbortHandle,
}

impl Drop for Etcd {
    fn drop(&mut self) {
        self.sync.abort();
    }
}

impl Etcd {
    /// Connects, loads the maps into `view` and starts the watch (see
    /// [`super::MapStore::open_etcd`]).
    pub(super) async fn open(
        settings: &StoreSettings,
        view: Arc<View>,
    ) -> Result<(Self, tokio::sync::watch::Receiver<bool>), StoreError> {
        LazyLock::force(&STORE_UP);
        let name: Arc<str> = format!(
            "etcd at {} (planner.store.endpoints)",
            settings.endpoints.join(", ")
        )
        .into();
        let timeout = Duration::from_secs_f64(settings.timeout);
        let unavailable = |reason: String| StoreError::Unavailable {
            store: name.to_string(),
            reason,
        };
        let mut endpoints = Vec::new();
        for address in &settings.endpoints {
            let endpoint = rumbo_kit::client::endpoint_with(address, &settings.tls)
                .map_err(|e| unavailable(e.to_string()))?
                .connect_timeout(timeout)
                .tcp_nodelay(true)
                // A member that stops answering (not only one that closes) ends the watch.
                .http2_keep_alive_interval(Duration::from_secs(1))
                .keep_alive_timeout(timeout.min(Duration::from_secs(3)))
                .keep_alive_while_idle(true);
            endpoints.push(endpoint);
        }
        let channel = if endpoints.len() == 1 {
            endpoints.remove(0).connect_lazy()
        } else {
            Channel::balance_list(endpoints.into_iter())
        };
        let client = Client {
            kv: KvClient::new(channel.clone()).max_decoding_message_size(MAX_REPLY_BYTES),
            layout: Arc::new(Layout {
                prefix: settings.prefix.as_bytes().to_vec(),
            }),
            timeout,
            name,
        };
        let watch = WatchClient::new(channel).max_decoding_message_size(MAX_REPLY_BYTES);
        let (up, receiver) = tokio::sync::watch::channel(false);
        let loaded = match client.load(&view).await {
            Ok(revision) => {
                tracing::info!(store = %client.name, prefix = %settings.prefix, maps = view.len(), revision, "map store loaded");
                Some(revision)
            }
            Err(e) if settings.start_degraded => {
                tracing::warn!(error = %e, "the map store does not answer; starting with no maps (planner.store.start_degraded) and trying again");
                None
            }
            Err(e) => return Err(e),
        };
        let sync = tokio::spawn(sync(client.clone(), watch, view, up, loaded)).abort_handle();
        Ok((Self { client, sync }, receiver))
    }

    pub(super) fn describe(&self) -> String {
        self.client.name.to_string()
    }

    pub(super) async fn put(
        &self,
        view: &View,
        mut record: MapRecord,
    ) -> Result<Arc<MapRecord>, StoreError> {
        let client = &self.client;
        let id = record.id.clone();
        record.version = 0;
        let json = serde_json::to_vec(&record).expect("a map record always serialises");
        let head = if json.len() <= CHUNK_BYTES {
            Head {
                format: FORMAT.into(),
                map: Some(record.clone()),
                chunks: None,
            }
        } else {
            let chunks = Chunks {
                sha256: format!("{:x}", Sha256::digest(&json)),
                count: json.len().div_ceil(CHUNK_BYTES),
                bytes: json.len(),
            };
            let puts = json.chunks(CHUNK_BYTES).enumerate().map(|(k, part)| {
                let request = PutRequest {
                    key: client.layout.chunk(&id, &chunks.sha256, k),
                    value: part.to_vec(),
                    ..Default::default()
                };
                client.call("put a map chunk", move |mut kv| {
                    let request = request.clone();
                    async move { kv.put(request).await }
                })
            });
            futures::future::try_join_all(puts).await?;
            Head {
                format: FORMAT.into(),
                map: None,
                chunks: Some(chunks),
            }
        };
        let request = PutRequest {
            key: client.layout.map(&id),
            value: serde_json::to_vec(&head).expect("a map head always serialises"),
            prev_kv: true,
            ..Default::default()
        };
        let put = client
            .call("put a map", move |mut kv| {
                let request = request.clone();
                async move { kv.put(request).await }
            })
            .await?;
        let revision = revision(put.header.as_ref());
        client
            .collect_garbage(&id, put.prev_kv.as_ref(), head.chunks.as_ref())
            .await;
        client.caught_up(view, revision, "put").await;
        record.version = revision;
        Ok(view
            .get(&id)
            .filter(|held| held.version == revision)
            .unwrap_or_else(|| Arc::new(record)))
    }

    pub(super) async fn delete(&self, view: &View, id: &str) -> Result<(), StoreError> {
        let client = &self.client;
        let request = DeleteRangeRequest {
            key: client.layout.map(id),
            prev_kv: true,
            ..Default::default()
        };
        let deleted = client
            .call("delete a map", move |mut kv| {
                let request = request.clone();
                async move { kv.delete_range(request).await }
            })
            .await?;
        if deleted.deleted == 0 {
            return Err(StoreError::NotFound(id.to_owned()));
        }
        let revision = revision(deleted.header.as_ref());
        client
            .collect_garbage(id, deleted.prev_kvs.first(), None)
            .await;
        client.caught_up(view, revision, "delete").await;
        Ok(())
    }
}

fn revision(header: Option<&rumbo_etcd::etcdserverpb::ResponseHeader>) -> u64 {
    header.map_or(0, |h| h.revision.max(0) as u64)
}

impl Client {
    fn unavailable(&self, reason: String) -> StoreError {
        StoreError::Unavailable {
            store: self.name.to_string(),
            reason,
        }
    }

    /// One request, within the timeout; any failure is the store's (UNAVAILABLE). A
    /// request that could not reach a member (UNAVAILABLE: the member is down, or has no
    /// leader) is sent again, up to [`ATTEMPTS`] times, so that with several endpoints
    /// one member down fails no request.
    async fn call<T, F, Fut>(&self, what: &str, request: F) -> Result<T, StoreError>
    where
        F: Fn(KvClient<Channel>) -> Fut,
        Fut: Future<Output = Result<tonic::Response<T>, tonic::Status>>,
    {
        let attempts = async {
            let mut attempt = 1;
            loop {
                match request(self.kv.clone()).await {
                    Err(status)
                        if status.code() == tonic::Code::Unavailable && attempt < ATTEMPTS =>
                    {
                        tracing::debug!(what, attempt, %status, "a store request failed; sending it again");
                        tokio::time::sleep(Duration::from_millis(20 * attempt as u64)).await;
                        attempt += 1;
                    }
                    other => return other,
                }
            }
        };
        match tokio::time::timeout(self.timeout, attempts).await {
            Err(_) => Err(self.unavailable(format!(
                "{what}: no answer within {:.1} s (planner.store.timeout)",
                self.timeout.as_secs_f64()
            ))),
            Ok(Err(status)) => Err(self.unavailable(format!(
                "{what}: {} ({:?})",
                rumbo_kit::config::error_chain(&status),
                status.code()
            ))),
            Ok(Ok(reply)) => Ok(reply.into_inner()),
        }
    }

    /// Waits (at most the timeout) until `view` shows `revision`: a put's caller reads
    /// their own write from this replica at once.
    async fn caught_up(&self, view: &View, revision: u64, what: &str) {
        let mut seen = view.subscribe();
        let waited = tokio::time::timeout(self.timeout, seen.wait_for(|r| *r >= revision)).await;
        if !matches!(waited, Ok(Ok(_))) {
            tracing::warn!(
                revision,
                "the {what} is stored but this replica's view has not caught up yet (its watch is down); it will once the store answers again"
            );
        }
    }

    /// Deletes the chunks of the map key's previous value `prev` unless `kept` names them.
    async fn collect_garbage(&self, id: &str, prev: Option<&KeyValue>, kept: Option<&Chunks>) {
        let Some(old) = prev
            .and_then(|kv| serde_json::from_slice::<Head>(&kv.value).ok())
            .and_then(|head| head.chunks)
        else {
            return;
        };
        if kept == Some(&old) {
            return;
        }
        let dir = self.layout.chunk_dir(id, &old.sha256);
        let request = DeleteRangeRequest {
            range_end: prefix_end(&dir),
            key: dir,
            ..Default::default()
        };
        if let Err(e) = self
            .call("delete old map chunks", move |mut kv| {
                let request = request.clone();
                async move { kv.delete_range(request).await }
            })
            .await
        {
            tracing::warn!(map = %id, error = %e, "old chunks of a map are left in the store");
        }
    }

    /// Key `key` as of `revision` (`None`: it did not exist then).
    async fn read_at(
        &self,
        what: &str,
        key: Vec<u8>,
        revision: u64,
    ) -> Result<Option<KeyValue>, StoreError> {
        let read = self
            .call(what, move |mut kv| {
                let request = RangeRequest {
                    key: key.clone(),
                    revision: revision as i64,
                    ..Default::default()
                };
                async move { kv.range(request).await }
            })
            .await?;
        Ok(read.kvs.into_iter().next())
    }

    /// Reads every map under the prefix, as of one revision, into `view`; that revision.
    async fn load(&self, view: &View) -> Result<u64, StoreError> {
        let prefix = self.layout.prefix.clone();
        let listing = self
            .call("list the maps", move |mut kv| {
                let request = RangeRequest {
                    range_end: prefix_end(&prefix),
                    key: prefix.clone(),
                    keys_only: true,
                    ..Default::default()
                };
                async move { kv.range(request).await }
            })
            .await?;
        let revision = revision(listing.header.as_ref());
        let mut maps = Vec::new();
        for kv in &listing.kvs {
            match self.layout.classify(&kv.key) {
                Key::Map(id) => {
                    let read = self.read_at("read a map", kv.key.clone(), revision).await?;
                    if let Some(kv) = read
                        && let Some(record) = self.decode(&id, &kv, &mut Pending::default()).await?
                    {
                        maps.push(record);
                    }
                }
                Key::Chunk => {}
                Key::Foreign(key) => foreign(&key),
            }
        }
        view.replace(maps, revision);
        Ok(revision)
    }

    /// The map a map key's value holds (chunks from `pending` or read as of the key's
    /// revision), or `None` (logged) for a value that does not decode.
    async fn decode(
        &self,
        id: &str,
        kv: &KeyValue,
        pending: &mut Pending,
    ) -> Result<Option<MapRecord>, StoreError> {
        let revision = kv.mod_revision.max(0) as u64;
        let skip = |reason: String| {
            tracing::warn!(map = %id, revision, %reason, "a map key under the store's prefix does not decode; skipped");
            Ok(None)
        };
        let head: Head = match serde_json::from_slice(&kv.value) {
            Ok(head) => head,
            Err(e) => return skip(e.to_string()),
        };
        if head.format != FORMAT {
            return skip(format!("format {:?}, not {FORMAT:?}", head.format));
        }
        let mut record = match (head.map, head.chunks) {
            (Some(record), None) => record,
            (None, Some(chunks)) => {
                let Some(json) = self.chunks(id, &chunks, revision, pending).await? else {
                    return skip(format!("chunks {} are missing", chunks.sha256));
                };
                if json.len() != chunks.bytes
                    || format!("{:x}", Sha256::digest(&json)) != chunks.sha256
                {
                    return skip(format!(
                        "chunks {} do not match their digest",
                        chunks.sha256
                    ));
                }
                match serde_json::from_slice(&json) {
                    Ok(record) => record,
                    Err(e) => return skip(e.to_string()),
                }
            }
            _ => return skip("neither a map nor chunks".into()),
        };
        if record.id != id {
            return skip(format!("holds map {:?}", record.id));
        }
        record.version = revision;
        Ok(Some(record))
    }

    /// A chunked map's JSON, as of `revision`; `None` if a chunk is missing.
    async fn chunks(
        &self,
        id: &str,
        chunks: &Chunks,
        revision: u64,
        pending: &mut Pending,
    ) -> Result<Option<Vec<u8>>, StoreError> {
        let mut json = Vec::with_capacity(chunks.bytes);
        for k in 0..chunks.count {
            let key = self.layout.chunk(id, &chunks.sha256, k);
            if let Some(part) = pending.take(&key) {
                json.extend_from_slice(&part);
                continue;
            }
            let Some(part) = self.read_at("read a map chunk", key, revision).await? else {
                return Ok(None);
            };
            json.extend_from_slice(&part.value);
        }
        Ok(Some(json))
    }

    /// Follows the watch from `revision` + 1, applying every event to `view` in order,
    /// until it fails; why it stopped.
    async fn follow(&self, watch: &WatchClient<Channel>, view: &View, revision: u64) -> String {
        let (requests, stream) = tokio::sync::mpsc::channel(1);
        let prefix = self.layout.prefix.clone();
        let create = WatchRequest {
            request_union: Some(RequestUnion::CreateRequest(WatchCreateRequest {
                range_end: prefix_end(&prefix),
                key: prefix,
                start_revision: revision as i64 + 1,
                progress_notify: true,
                ..Default::default()
            })),
        };
        requests
            .send(create)
            .await
            .expect("the request stream is open");
        let mut events = match watch
            .clone()
            .watch(tokio_stream::wrappers::ReceiverStream::new(stream))
            .await
        {
            Ok(reply) => reply.into_inner(),
            Err(status) => return format!("the watch failed: {status}"),
        };
        let mut pending = Pending::default();
        loop {
            let message = match events.message().await {
                Ok(Some(message)) => message,
                Ok(None) => return "the watch stream ended".into(),
                Err(status) => {
                    return format!(
                        "the watch failed: {}",
                        rumbo_kit::config::error_chain(&status)
                    );
                }
            };
            if message.canceled {
                return format!(
                    "etcd cancelled the watch: {} (compacted to revision {})",
                    message.cancel_reason, message.compact_revision
                );
            }
            for event in message.events {
                let Some(kv) = event.kv else { continue };
                let revision = kv.mod_revision.max(0) as u64;
                let put = event.r#type == EventType::Put as i32;
                match self.layout.classify(&kv.key) {
                    Key::Map(id) if put => {
                        match self.decode(&id, &kv, &mut pending).await {
                            Ok(Some(record)) => {
                                view.put(record);
                            }
                            Ok(None) => view.advance(revision),
                            Err(e) => return e.to_string(),
                        }
                        pending.forget_map(&self.layout, &id);
                    }
                    Key::Map(id) => {
                        view.remove(&id, revision);
                    }
                    Key::Chunk if put => pending.keep(kv.key, kv.value),
                    Key::Chunk => pending.forget(&kv.key),
                    Key::Foreign(key) => foreign(&key),
                }
            }
        }
    }
}

fn foreign(key: &str) {
    tracing::warn!(%key, "a key under the store's prefix is not a map's; skipped");
}

/// Chunks seen on the watch, waiting for the manifest that names them (written after
/// them, so it comes later on the same watch): the replica need not read them again.
#[derive(Default)]
struct Pending {
    chunks: HashMap<Vec<u8>, Vec<u8>>,
    bytes: usize,
}

impl Pending {
    fn keep(&mut self, key: Vec<u8>, value: Vec<u8>) {
        if self.bytes + value.len() > MAX_PENDING_BYTES {
            // Orphans of writers that died before their manifest: read again if needed.
            self.chunks.clear();
            self.bytes = 0;
        }
        self.bytes += value.len();
        if let Some(old) = self.chunks.insert(key, value) {
            self.bytes -= old.len();
        }
    }

    fn take(&mut self, key: &[u8]) -> Option<Vec<u8>> {
        let value = self.chunks.remove(key)?;
        self.bytes -= value.len();
        Some(value)
    }

    fn forget(&mut self, key: &[u8]) {
        self.take(key);
    }

    /// Drops every chunk of map `id` (its manifest has come).
    fn forget_map(&mut self, layout: &Layout, id: &str) {
        let dir = [&layout.prefix[..], format!(".chunks/{id}/").as_bytes()].concat();
        let bytes = &mut self.bytes;
        self.chunks.retain(|key, value| {
            let keep = !key.starts_with(&dir);
            if !keep {
                *bytes -= value.len();
            }
            keep
        });
    }
}

/// The replica's side of the store: load, watch, and on any failure mark the store down,
/// wait, load everything again (a resynchronisation) and watch on.
async fn sync(
    client: Client,
    watch: WatchClient<Channel>,
    view: Arc<View>,
    up: tokio::sync::watch::Sender<bool>,
    mut loaded: Option<u64>,
) {
    const FIRST_RETRY: Duration = Duration::from_millis(100);
    const LAST_RETRY: Duration = Duration::from_secs(2);
    let mut retry = FIRST_RETRY;
    loop {
        let revision = match loaded.take() {
            Some(revision) => revision,
            None => match client.load(&view).await {
                Ok(revision) => {
                    tracing::info!(store = %client.name, maps = view.len(), revision, "map store answers again: maps resynchronised");
                    revision
                }
                Err(e) => {
                    mark(&up, false, &e.to_string());
                    tokio::time::sleep(retry).await;
                    retry = (retry * 2).min(LAST_RETRY);
                    continue;
                }
            },
        };
        mark(&up, true, "");
        let started = Instant::now();
        let stopped = client.follow(&watch, &view, revision).await;
        mark(&up, false, &stopped);
        if started.elapsed() > LAST_RETRY {
            retry = FIRST_RETRY;
        }
        tokio::time::sleep(retry).await;
        retry = (retry * 2).min(LAST_RETRY);
    }
}

fn mark(up: &tokio::sync::watch::Sender<bool>, now: bool, reason: &str) {
    STORE_UP.set(i64::from(now));
    let changed = up.send_if_modified(|was| std::mem::replace(was, now) != now);
    if changed && !now {
        tracing::warn!(%reason, "the map store does not answer: plans on the maps loaded go on; PutMap and DeleteMap answer UNAVAILABLE until it does");
    } else if !now {
        tracing::debug!(%reason, "the map store still does not answer");
    }
}
