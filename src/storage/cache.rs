//! What a backend keeps in memory between requests: verified keys ([`KeyCache`]) and the
//! models of tasks ([`ModelCache`]). Both backends use these, and the service keeps what it
//! derives from a model (its rebuilt primitives) in the model itself ([`Derived`]), so there
//! is one place a model is cached and one place it is dropped: on a write of its task (an
//! upload, a relearn) and on the erasure of its patient.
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

use crate::storage::{Missing, Result, StorageError, StoredKey, StoredModel};
use std::collections::HashMap;
use std::future::Future;
use std::hash::Hash;
use std::sync::{Arc, RwLock};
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

/// A task of a patient of a clinic: what models are cached by.
pub type TaskKey = (Uuid, Uuid, String);

/// The newest model of every demonstration of a task, newest first.
pub type ModelSet = Arc<Vec<Arc<StoredModel>>>;

/// The models of tasks a backend serves from memory: the current model of a task
/// ([`crate::storage::Storage::current_model`]) and the newest model of each of its
/// demonstrations ([`crate::storage::Storage::task_models`]).
pub struct ModelCache {
    current: Cache<TaskKey, Arc<StoredModel>>,
    sets: Cache<TaskKey, ModelSet>,
}

impl ModelCache {
    pub fn new(capacity: usize) -> Self {
        ModelCache {
            current: Cache::new(capacity),
            sets: Cache::new(capacity),
        }
    }

    /// The current model of a task, cached or `load`ed ([`Cache::get_or_load`]); a task
    /// without one is the load's `NotFound`.
    pub async fn current(
        &self,
        key: TaskKey,
        usable: bool,
        load: impl Future<Output = Result<StoredModel>>,
    ) -> Result<Arc<StoredModel>> {
        let load = async { Ok(Some(Arc::new(load.await?))) };
        let found = self
            .current
            .get_or_load(key, usable, |_| true, load)
            .await?;
        found.ok_or(StorageError::NotFound(Missing::Task))
    }

    /// The models of every demonstration of a task, cached or `load`ed.
    pub async fn set(
        &self,
        key: TaskKey,
        usable: bool,
        load: impl Future<Output = Result<Vec<StoredModel>>>,
    ) -> Result<ModelSet> {
        let load = async {
            Ok(Some(Arc::new(
                load.await?.into_iter().map(Arc::new).collect(),
            )))
        };
        let found = self.sets.get_or_load(key, usable, |_| true, load).await?;
        found.ok_or(StorageError::NotFound(Missing::Task))
    }

    /// A model of the task was stored: drop what is cached of it, and keep `stored` as its
    /// current model if the writer knows it (loads in flight will not keep what they read).
    pub fn task_changed(&self, key: &TaskKey, stored: Option<Arc<StoredModel>>) {
        self.current.remove(key);
        self.sets.remove(key);
        if let Some(m) = stored {
            self.current.insert(key.clone(), m);
        }
    }

    /// The patient was erased: drop every model of theirs.
    pub fn patient_erased(&self, clinic: Uuid, patient: Uuid) {
        let of = |k: &TaskKey| k.0 == clinic && k.1 == patient;
        self.current.remove_where(of);
        self.sets.remove_where(of);
    }

    /// Drop everything (a replica that may have missed invalidations).
    pub fn clear(&self) {
        self.current.clear();
        self.sets.clear();
    }

    /// Is anything of this patient's cached? (For tests of erasure.)
    pub fn holds_patient(&self, clinic: Uuid, patient: Uuid) -> bool {
        let of = |k: &TaskKey| k.0 == clinic && k.1 == patient;
        self.current.any_key(of) || self.sets.any_key(of)
    }
}

impl<K: Hash + Eq, V: Clone> Cache<K, V> {
    fn any_key(&self, f: impl Fn(&K) -> bool) -> bool {
        self.inner.read().expect("lock").map.keys().any(f)
    }
}

pub use dmp_planning::model::Derived;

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
