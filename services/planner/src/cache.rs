//! A bounded cache of configuration spaces, keyed by (map id, map version, footprint), so
//! that a repeated plan on a stored map only connects start and goal.

use std::num::NonZeroUsize;
use std::sync::{Arc, LazyLock, Mutex};

use lru::LruCache;
use rumbo_geometry::{Footprint, FootprintShape};

use crate::space::Space;
use rumbo_kit::metrics::LabeledCounter;

/// `rumbo_planner_cache_lookups_total{result="hit"|"miss"}`.
static LOOKUPS: LazyLock<LabeledCounter> = LazyLock::new(|| {
    LabeledCounter::new(
        "rumbo_planner_cache_lookups",
        "Configuration-space cache lookups of stored maps, by result",
        "result",
        &["hit", "miss"],
    )
});

/// Registers the cache's metrics (so that they are listed before the first lookup).
pub fn init_metrics() {
    LazyLock::force(&LOOKUPS);
}

/// The exact identity of a footprint: every number by its bit pattern.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct FootprintKey(Vec<u64>);

impl From<&Footprint> for FootprintKey {
    fn from(f: &Footprint) -> Self {
        let mut bits = vec![f.margin.to_bits(), f.max_circle_error.to_bits()];
        match &f.shape {
            FootprintShape::Radius(r) => {
                bits.push(0);
                bits.push(r.to_bits());
            }
            FootprintShape::Polygon(p) => {
                bits.push(1);
                for v in p.vertices() {
                    bits.push(v.x.to_bits());
                    bits.push(v.y.to_bits());
                }
            }
        }
        FootprintKey(bits)
    }
}

/// Cache key.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct SpaceKey {
    /// The stored map's id.
    pub map_id: String,
    /// The map's version: a put makes earlier entries unreachable.
    pub version: u64,
    /// The footprint the obstacles were grown by, bit for bit.
    pub footprint: FootprintKey,
}

/// Least-recently-used cache of shared configuration spaces.
pub struct SpaceCache {
    inner: Mutex<LruCache<SpaceKey, Arc<Space>>>,
    /// The most bytes its spaces may hold together ([`Space::memory_bytes`], checked when
    /// a space is inserted); the newest space stays whatever its size.
    max_bytes: usize,
}

impl SpaceCache {
    /// An empty cache of at most `capacity` spaces (0 is taken as 1), of any size.
    pub fn new(capacity: usize) -> Self {
        let capacity = NonZeroUsize::new(capacity).unwrap_or(NonZeroUsize::MIN);
        Self {
            inner: Mutex::new(LruCache::new(capacity)),
            max_bytes: usize::MAX,
        }
    }

    /// The same cache holding at most `max_bytes` of spaces together: inserting a space
    /// evicts the least recently used others until they fit.
    pub fn with_max_bytes(mut self, max_bytes: usize) -> Self {
        self.max_bytes = max_bytes;
        self
    }

    /// How many spaces it holds at most.
    pub fn capacity(&self) -> usize {
        self.inner.lock().expect("cache lock").cap().get()
    }

    /// The space cached under `key`, marked most recently used; counts a hit or a miss.
    pub fn get(&self, key: &SpaceKey) -> Option<Arc<Space>> {
        let found = self.inner.lock().expect("cache lock").get(key).cloned();
        LOOKUPS.inc(if found.is_some() { "hit" } else { "miss" });
        found
    }

    /// Caches `space` under `key`, evicting the least recently used entry when full, and
    /// more while the spaces together hold more than the cache's bytes.
    pub fn insert(&self, key: SpaceKey, space: Arc<Space>) {
        let mut inner = self.inner.lock().expect("cache lock");
        inner.put(key, space);
        let mut bytes: usize = inner.iter().map(|(_, s)| s.memory_bytes()).sum();
        while bytes > self.max_bytes && inner.len() > 1 {
            let (_, evicted) = inner.pop_lru().expect("more than one entry");
            bytes -= evicted.memory_bytes();
        }
    }

    /// Drops every entry of a map (all versions), e.g. when it is deleted.
    pub fn forget_map(&self, map_id: &str) {
        let mut inner = self.inner.lock().expect("cache lock");
        let stale: Vec<SpaceKey> = inner
            .iter()
            .filter(|(k, _)| k.map_id == map_id)
            .map(|(k, _)| k.clone())
            .collect();
        for key in stale {
            inner.pop(&key);
        }
    }

    /// How many spaces it holds now.
    pub fn len(&self) -> usize {
        self.inner.lock().expect("cache lock").len()
    }

    /// Whether it holds no space.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}
