//! The clinic catalogs: which clinics exist (known at start, added on creation) and their
//! open databases. Shared with the read-audit writer, hence its own type.

use super::db::{Db, CATALOG};
use crate::storage::Missing;
use crate::storage::{Result, StorageError};
use std::collections::{HashMap, HashSet};
use std::path::PathBuf;
use std::sync::Arc;
use tokio::sync::Mutex;
use uuid::Uuid;

pub struct Catalogs {
    root: PathBuf,
    known: std::sync::RwLock<HashSet<Uuid>>,
    open: Mutex<HashMap<Uuid, Arc<Db>>>,
}

impl Catalogs {
    pub fn new(root: PathBuf, known: HashSet<Uuid>) -> Catalogs {
        Catalogs {
            root,
            known: std::sync::RwLock::new(known),
            open: Mutex::new(HashMap::new()),
        }
    }

    pub fn clinic_dir(&self, clinic: Uuid) -> PathBuf {
        self.root.join("clinics").join(clinic.to_string())
    }

    pub fn knows(&self, clinic: Uuid) -> bool {
        self.known.read().expect("lock").contains(&clinic)
    }

    pub fn add(&self, clinic: Uuid) {
        self.known.write().expect("lock").insert(clinic);
    }

    pub fn forget(&self, clinic: Uuid) {
        self.known.write().expect("lock").remove(&clinic);
    }

    /// The catalog of a known clinic, opened (created, migrated) on first use.
    pub async fn get(&self, clinic: Uuid) -> Result<Arc<Db>> {
        if !self.knows(clinic) {
            return Err(StorageError::NotFound(Missing::Clinic));
        }
        let mut map = self.open.lock().await;
        if let Some(db) = map.get(&clinic) {
            return Ok(db.clone());
        }
        let dir = self.clinic_dir(clinic);
        tokio::fs::create_dir_all(dir.join("patients")).await?;
        let db = Arc::new(Db::open(&dir.join("catalog.db"), true, &CATALOG, 8).await?);
        super::audit::seal(&db.pool).await?;
        map.insert(clinic, db.clone());
        Ok(db)
    }

    pub async fn close(&self) {
        let all: Vec<_> = self.open.lock().await.drain().map(|(_, c)| c).collect();
        for c in all {
            c.close().await;
        }
    }
}
