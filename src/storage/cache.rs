//! What a backend keeps in memory between requests: verified keys, and on PostgreSQL the
//! current models of tasks. Both backends use this one cache type.
//!
//! A value read from the database is kept only if nothing was invalidated while it was being
//! read: the cache counts its invalidations (its *generation*), a reader takes the count
//! before it reads ([`Cache::get_or_load`]) and its value is dropped if the count moved. So a
//! revocation or relearn that commits while a reader is on its way can never be undone by
//! that reader's stale fill. Invalidations are rare (a revocation, a relearn, an erasure), so
//! one count for the whole cache costs nothing.
//!
//! A cache holds at most `capacity` entries; a fill beyond that empties it first (the working
//! set of a deployment is its active patients' tasks, far fewer).

use crate::storage::{Result, StoredKey};
use std::collections::HashMap;
use std::future::Future;
use std::hash::Hash;
use std::sync::RwLock;
use uuid::Uuid;

struct Inner<K, V> {
    map: HashMap<K, V>,
    generation: u64,
}

pub struct Cache<K, V> {
    inner: RwLock<Inner<K, V>>,
    capacity: usize,
}

/// Verified keys by (clinic, key id); `None` is the deployment's admin keys. Only found,
/// unrevoked keys are kept, so made-up tokens cannot grow it.
pub type KeyCache = Cache<(Option<Uuid>, String), StoredKey>;

/// Which loaded keys a [`KeyCache`] keeps: a revoked key is refused whatever a cache says,
/// so it is read again each time rather than kept.
pub fn unrevoked(k: &StoredKey) -> bool {
    k.record.revoked_at.is_none()
}

impl<K: Hash + Eq, V: Clone> Cache<K, V> {
    pub fn new(capacity: usize) -> Self {
        Cache {
            inner: RwLock::new(Inner {
                map: HashMap::new(),
                generation: 0,
            }),
            capacity: capacity.max(1),
        }
    }

    pub fn get(&self, key: &K) -> Option<V> {
        self.inner.read().expect("lock").map.get(key).cloned()
    }

    /// The cached value of `key` if `usable`, else `load`ed from the database. What was
    /// loaded is kept if it is `Some`, `keep` accepts it, the cache was `usable` when the
    /// load began and nothing was invalidated since.
    pub async fn get_or_load<F>(
        &self,
        key: K,
        usable: bool,
        keep: impl FnOnce(&V) -> bool,
        load: F,
    ) -> Result<Option<V>>
    where
        F: Future<Output = Result<Option<V>>>,
    {
        let generation = {
            let inner = self.inner.read().expect("lock");
            if usable {
                if let Some(v) = inner.map.get(&key) {
                    return Ok(Some(v.clone()));
                }
            }
            inner.generation
        };
        let loaded = load.await?;
        if let Some(v) = &loaded {
            if usable && keep(v) {
                let mut inner = self.inner.write().expect("lock");
                if inner.generation == generation {
                    if inner.map.len() >= self.capacity {
                        inner.map.clear();
                    }
                    inner.map.insert(key, v.clone());
                }
            }
        }
        Ok(loaded)
    }

    /// Put a value in directly (a write that knows what it just stored).
    pub fn insert(&self, key: K, value: V) {
        let mut inner = self.inner.write().expect("lock");
        if inner.map.len() >= self.capacity {
            inner.map.clear();
        }
        inner.map.insert(key, value);
    }

    /// Drop `key`; loads in flight will not keep what they read.
    pub fn remove(&self, key: &K) {
        let mut inner = self.inner.write().expect("lock");
        inner.generation += 1;
        inner.map.remove(key);
    }

    /// Drop every entry `drop` names; loads in flight will not keep what they read.
    pub fn remove_where(&self, drop: impl Fn(&K) -> bool) {
        let mut inner = self.inner.write().expect("lock");
        inner.generation += 1;
        inner.map.retain(|k, _| !drop(k));
    }

    /// Drop everything; loads in flight will not keep what they read.
    pub fn clear(&self) {
        let mut inner = self.inner.write().expect("lock");
        inner.generation += 1;
        inner.map.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cache() -> Cache<&'static str, u32> {
        Cache::new(2)
    }

    #[tokio::test]
    async fn a_load_is_kept_and_served_until_invalidated() {
        let c = cache();
        let v = c.get_or_load("a", true, |_| true, async { Ok(Some(1)) });
        assert_eq!(v.await.unwrap(), Some(1));
        let again = c.get_or_load("a", true, |_| true, async { Ok(Some(2)) });
        assert_eq!(again.await.unwrap(), Some(1), "served from the cache");
        c.remove(&"a");
        let after = c.get_or_load("a", true, |_| true, async { Ok(Some(3)) });
        assert_eq!(after.await.unwrap(), Some(3));
        // Not usable: always loaded, never kept.
        let bypass = c.get_or_load("a", false, |_| true, async { Ok(Some(4)) });
        assert_eq!(bypass.await.unwrap(), Some(4));
        assert_eq!(c.get(&"a"), Some(3));
    }

    #[tokio::test]
    async fn a_load_overtaken_by_an_invalidation_is_not_kept() {
        let c = cache();
        let load = c.get_or_load("a", true, |_| true, async {
            // The write commits and invalidates while this read is on its way.
            c.remove_where(|_| true);
            Ok(Some(1))
        });
        assert_eq!(load.await.unwrap(), Some(1));
        assert_eq!(c.get(&"a"), None, "a stale fill was kept");
        let refused = c.get_or_load("b", true, |v| *v > 5, async { Ok(Some(1)) });
        refused.await.unwrap();
        assert_eq!(c.get(&"b"), None, "kept although keep refused it");
    }

    #[tokio::test]
    async fn a_full_cache_starts_over() {
        let c = cache();
        for (k, v) in [("a", 1), ("b", 2), ("c", 3)] {
            c.get_or_load(k, true, |_| true, async move { Ok(Some(v)) })
                .await
                .unwrap();
        }
        assert_eq!(c.get(&"c"), Some(3));
        assert_eq!(c.get(&"a"), None);
    }
}
