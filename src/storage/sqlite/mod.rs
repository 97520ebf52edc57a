//! The SQLite backend. Files under the data directory:
//!
//! ```text
//! deployment.db                          clinics, admin keys, operators' audit log
//! clinics/<clinic>/catalog.db            the clinic's keys, patients, audit log
//! clinics/<clinic>/patients/<patient>.db one patient's demonstrations and primitives
//! tmp/                                   export snapshots while they are downloaded
//! ```
//!
//! Writes that change patient data touch two files: the patient's database (the change) and
//! the clinic catalog (its audit row). Both transactions are open (`BEGIN IMMEDIATE`) before
//! either commits, the catalog commits first, then the patient file. Any error before the
//! commits rolls both back; a crash between the two commits can leave an audit row for a change
//! that did not land, never a change without its audit row. (SQLite in WAL mode cannot commit
//! attached databases atomically, so this ordering is the guarantee on offer.)

mod activities;
pub mod audit;
mod catalogs;
mod db;
mod glue;
mod keys;
mod patient;
mod read_audit;
pub mod records;
mod robot_jobs;
mod robot_links;

use crate::storage::cache::{unrevoked, KeyCache, ModelCache, ModelSet};
use crate::storage::resources;
use crate::storage::robot_jobs::{JobUpdate, RobotJob};
use crate::storage::robot_links::StoredLink;
use crate::storage::rows::{self, Value, PATIENT_COLUMNS};
use crate::storage::statements::{self, insert_admin_key};
use crate::storage::*;
use async_trait::async_trait;
use catalogs::Catalogs;
use db::{Db, DEPLOYMENT, PATIENT};
use read_audit::ReadAudit;
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use tokio::sync::{Mutex, RwLock};
use uuid::Uuid;

/// How the backend is laid out and bounded.
#[derive(Debug, Clone)]
pub struct SqliteConfig {
    pub data_dir: PathBuf,
    /// Patient databases kept open at once; idle ones beyond this are closed.
    pub max_open_patients: usize,
}

struct PatientHandle {
    db: Db,
    /// `true` while the patient exists. Every use holds it shared; erasure holds it
    /// exclusively, so erasure waits for requests in flight and later ones see `false`.
    alive: Arc<RwLock<bool>>,
}

impl PatientHandle {
    fn new(db: Db) -> PatientHandle {
        PatientHandle {
            db,
            alive: Arc::new(RwLock::new(true)),
        }
    }
}

/// A patient handle that is known to be alive for as long as this is held.
struct LivePatient {
    handle: Arc<PatientHandle>,
    _alive: tokio::sync::OwnedRwLockReadGuard<bool>,
}

impl std::ops::Deref for LivePatient {
    type Target = PatientHandle;
    fn deref(&self) -> &PatientHandle {
        &self.handle
    }
}

pub struct SqliteStorage {
    root: PathBuf,
    deployment: Db,
    catalogs: Arc<Catalogs>,
    reads: ReadAudit,
    /// Verified keys, dropped on revocation (one process: nothing else revokes them).
    keys: KeyCache,
    /// Models of tasks, dropped on every write of the task and on erasure of the patient.
    models: ModelCache,
    patients: Mutex<HashMap<PatientRef, Arc<PatientHandle>>>,
    max_open_patients: usize,
    closed: AtomicBool,
}

/// Verified keys kept in memory; beyond this the cache starts over.
const KEY_CACHE_ENTRIES: usize = 4096;

/// Models of tasks kept in memory (of each kind); beyond this the cache starts over.
const MODEL_CACHE_ENTRIES: usize = 4096;

impl SqliteStorage {
    /// Open the data directory, creating and migrating what is missing.
    pub async fn open(config: SqliteConfig) -> Result<SqliteStorage> {
        let root = config.data_dir;
        tokio::fs::create_dir_all(root.join("clinics")).await?;
        tokio::fs::create_dir_all(root.join("tmp")).await?;
        let deployment = Db::open(&root.join("deployment.db"), true, &DEPLOYMENT, 4).await?;
        audit::seal(&deployment.pool).await?;
        let ids: Vec<String> = sqlx::query_scalar("SELECT id FROM clinics")
            .fetch_all(&deployment.pool)
            .await?;
        let known: HashSet<Uuid> = ids.iter().filter_map(|s| Uuid::parse_str(s).ok()).collect();
        // Left-over export snapshots of a previous run.
        if let Ok(mut dir) = tokio::fs::read_dir(root.join("tmp")).await {
            while let Ok(Some(entry)) = dir.next_entry().await {
                let _ = tokio::fs::remove_file(entry.path()).await;
            }
        }
        let catalogs = Arc::new(Catalogs::new(root.clone(), known));
        Ok(SqliteStorage {
            root,
            deployment,
            reads: ReadAudit::start(catalogs.clone(), crate::storage::read_audit::LINGER),
            catalogs,
            keys: KeyCache::new(KEY_CACHE_ENTRIES),
            models: ModelCache::new(MODEL_CACHE_ENTRIES),
            patients: Mutex::new(HashMap::new()),
            max_open_patients: config.max_open_patients.max(1),
            closed: AtomicBool::new(false),
        })
    }

    fn check_open(&self) -> Result<()> {
        if self.closed.load(Ordering::Acquire) {
            return Err(StorageError::Unavailable("shutting down".into()));
        }
        Ok(())
    }

    fn patient_path(&self, p: PatientRef) -> PathBuf {
        self.catalogs
            .clinic_dir(p.clinic)
            .join("patients")
            .join(format!("{}.db", p.id))
    }

    async fn catalog(&self, clinic: Uuid) -> Result<Arc<Db>> {
        self.check_open()?;
        self.catalogs.get(clinic).await
    }

    /// The open handle of an existing patient.
    async fn patient(&self, p: PatientRef) -> Result<Arc<PatientHandle>> {
        let catalog = self.catalog(p.clinic).await?;
        let mut map = self.patients.lock().await;
        if let Some(h) = map.get(&p) {
            return Ok(h.clone());
        }
        let exists: Option<i64> = sqlx::query_scalar("SELECT 1 FROM patients WHERE id = ?")
            .bind(p.id.to_string())
            .fetch_optional(&catalog.pool)
            .await?;
        if exists.is_none() {
            return Err(StorageError::NotFound(Missing::Patient));
        }
        // A row without its file is a patient being erased (the row goes when the erasure
        // commits, just after the file): not found, like the erased patient it is.
        let db = match Db::open(&self.patient_path(p), false, &PATIENT, 4).await {
            Err(StorageError::NotFound(_)) => return Err(StorageError::NotFound(Missing::Patient)),
            other => other?,
        };
        let handle = Arc::new(PatientHandle::new(db));
        self.evict_idle(&mut map);
        map.insert(p, handle.clone());
        Ok(handle)
    }

    /// The handle of an existing patient, held shared until dropped: erasure waits for it.
    async fn live_patient(&self, p: PatientRef) -> Result<LivePatient> {
        let handle = self.patient(p).await?;
        let guard = handle.alive.clone().read_owned().await;
        if !*guard {
            return Err(StorageError::NotFound(Missing::Patient));
        }
        Ok(LivePatient {
            handle,
            _alive: guard,
        })
    }

    /// Close idle patient databases while more than the configured number are open.
    fn evict_idle(&self, map: &mut HashMap<PatientRef, Arc<PatientHandle>>) {
        while map.len() >= self.max_open_patients {
            let Some(key) = map
                .iter()
                .find(|(_, h)| Arc::strong_count(h) == 1)
                .map(|(k, _)| *k)
            else {
                return;
            };
            if let Some(h) = map.remove(&key) {
                tokio::spawn(async move { h.db.close().await });
            }
        }
    }

    /// The audit row of an export of patient `p`, in the clinic's catalog.
    async fn audit_export(&self, actor: &Actor, p: PatientRef) -> Result<()> {
        let catalog = self.catalog(p.clinic).await?;
        let mut tx = catalog.begin_write().await?;
        let resource = resources::patient(p.id);
        audit::append(&mut tx.tx, actor, "export", &resource, None).await?;
        tx.commit().await
    }
}

async fn remove_db_files(path: &Path) -> std::io::Result<()> {
    for suffix in ["", "-wal", "-shm"] {
        let mut p = path.as_os_str().to_owned();
        p.push(suffix);
        match tokio::fs::remove_file(PathBuf::from(p)).await {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

#[async_trait]
impl Operators for SqliteStorage {
    async fn admin_key_count(&self) -> Result<u64> {
        statements::admin_key_count(&self.deployment.pool).await
    }

    async fn ensure_admin_key(&self, key_id: &str, hash: &[u8], label: &str) -> Result<bool> {
        let mut tx = self.deployment.begin_write().await?;
        let key = KeyWrite {
            id: key_id,
            hash,
            role: Role::Admin,
            label,
        };
        let inserted = insert_admin_key(&mut *tx.tx, &key.stored()).await?;
        if inserted {
            let (system, resource) = (Actor::bootstrap(), resources::admin_key(key_id));
            audit::append(&mut tx.tx, &system, "create", &resource, None).await?;
        }
        tx.commit().await?;
        Ok(inserted)
    }

    async fn find_admin_key(&self, key_id: &str) -> Result<Option<StoredKey>> {
        self.check_open()?;
        let load = statements::find_admin_key(&self.deployment.pool, key_id);
        self.keys
            .get_or_load((None, key_id.to_string()), true, unrevoked, load)
            .await
    }

    async fn create_clinic(&self, actor: &Actor, name: &str) -> Result<Clinic> {
        self.check_open()?;
        let clinic = Clinic::new(name);
        let mut tx = self.deployment.begin_write().await?;
        statements::insert_clinic(&mut *tx.tx, &clinic).await?;
        let resource = resources::clinic(clinic.id);
        audit::append(&mut tx.tx, actor, "create", &resource, Some(name)).await?;
        // Create the catalog before the clinic becomes visible, so a half-made clinic never is.
        self.catalogs.add(clinic.id);
        if let Err(e) = self.catalog(clinic.id).await {
            self.catalogs.forget(clinic.id);
            return Err(e);
        }
        tx.commit().await?;
        Ok(clinic)
    }

    async fn list_clinics(&self) -> Result<Vec<Clinic>> {
        self.check_open()?;
        statements::list_clinics(&self.deployment.pool).await
    }

    async fn clinic_exists(&self, clinic: Uuid) -> Result<bool> {
        Ok(self.catalogs.knows(clinic))
    }

    async fn create_key(&self, actor: &Actor, clinic: Uuid, w: KeyWrite<'_>) -> Result<KeyRecord> {
        let catalog = self.catalog(clinic).await?;
        let key = w.stored();
        let mut tx = catalog.begin_write().await?;
        keys::insert_clinic(&mut tx.tx, &key).await?;
        let (resource, role) = (resources::key(w.id), w.role.as_str());
        audit::append(&mut tx.tx, actor, "create", &resource, Some(role)).await?;
        tx.commit().await?;
        Ok(key.record)
    }

    async fn list_keys(&self, clinic: Uuid) -> Result<Vec<KeyRecord>> {
        let catalog = self.catalog(clinic).await?;
        keys::list_clinic(&catalog.pool).await
    }

    async fn revoke_key(&self, actor: &Actor, clinic: Uuid, key_id: &str) -> Result<()> {
        let catalog = self.catalog(clinic).await?;
        let mut tx = catalog.begin_write().await?;
        let sql = "UPDATE keys SET revoked_at = ? WHERE id = ? AND revoked_at IS NULL";
        let values = vec![Value::Text(now().into()), Value::Text(key_id.into())];
        statements::change_one(&mut *tx.tx, sql, values, Missing::Key).await?;
        audit::append(&mut tx.tx, actor, "revoke", &resources::key(key_id), None).await?;
        tx.commit().await?;
        self.keys.remove(&(Some(clinic), key_id.to_string()));
        Ok(())
    }

    async fn find_clinic_key(&self, clinic: Uuid, key_id: &str) -> Result<Option<StoredKey>> {
        let load = async {
            match self.catalog(clinic).await {
                Ok(catalog) => keys::find_clinic(&catalog.pool, key_id).await,
                Err(StorageError::NotFound(_)) => Ok(None),
                Err(e) => Err(e),
            }
        };
        self.keys
            .get_or_load((Some(clinic), key_id.to_string()), true, unrevoked, load)
            .await
    }

    async fn list_audit(&self, clinic: Uuid, after: i64, limit: u32) -> Result<Vec<AuditEntry>> {
        let catalog = self.catalog(clinic).await?;
        self.reads.flush().await?;
        audit::list(&catalog.pool, after, limit).await
    }
}

#[async_trait]
impl Patients for SqliteStorage {
    async fn create_patient(&self, actor: &Actor, clinic: Uuid, label: &str) -> Result<Patient> {
        let catalog = self.catalog(clinic).await?;
        let p = Patient::new(label);
        let key = PatientRef::new(clinic, p.id);
        let path = self.patient_path(key);
        // The file first (migrated), then the catalog row that makes it visible.
        let db = Db::open(&path, true, &PATIENT, 4).await?;
        let result = async {
            let mut tx = catalog.begin_write().await?;
            let sql = glue::insert("patients", PATIENT_COLUMNS);
            statements::execute(&mut *tx.tx, &sql, rows::patient_values(&p)).await?;
            let resource = resources::patient(p.id);
            audit::append(&mut tx.tx, actor, "create", &resource, None).await?;
            tx.commit().await
        }
        .await;
        if let Err(e) = result {
            db.close().await;
            let _ = remove_db_files(&path).await;
            return Err(e);
        }
        let mut map = self.patients.lock().await;
        self.evict_idle(&mut map);
        map.insert(key, Arc::new(PatientHandle::new(db)));
        Ok(p)
    }

    async fn list_patients(&self, clinic: Uuid) -> Result<Vec<Patient>> {
        let catalog = self.catalog(clinic).await?;
        records::patients(&catalog.pool).await
    }

    async fn get_patient(&self, p: PatientRef) -> Result<Patient> {
        let catalog = self.catalog(p.clinic).await?;
        let sql = format!("SELECT {PATIENT_COLUMNS} FROM patients WHERE id = ?");
        statements::one(&catalog.pool, &sql, vec![Value::Id(p.id)], rows::patient)
            .await?
            .ok_or(StorageError::NotFound(Missing::Patient))
    }

    async fn patient_file_bytes(&self, p: PatientRef) -> Result<u64> {
        let h = self.live_patient(p).await?;
        // page_count * page_size is the database's size as exported (WAL frames included).
        let pages: i64 = sqlx::query_scalar("PRAGMA page_count")
            .fetch_one(&h.db.pool)
            .await?;
        let size: i64 = sqlx::query_scalar("PRAGMA page_size")
            .fetch_one(&h.db.pool)
            .await?;
        Ok((pages * size) as u64)
    }

    async fn delete_patient(&self, actor: &Actor, p: PatientRef) -> Result<()> {
        let catalog = self.catalog(p.clinic).await?;
        let h = self.patient(p).await?;
        let mut alive = h.alive.write().await;
        if !*alive {
            return Err(StorageError::NotFound(Missing::Patient));
        }
        let mut tx = catalog.begin_write().await?;
        sqlx::query("DELETE FROM patients WHERE id = ?")
            .bind(p.id.to_string())
            .execute(&mut *tx.tx)
            .await?;
        robot_jobs::delete_patient(&mut tx.tx, p.id).await?;
        let resource = resources::patient(p.id);
        audit::append(&mut tx.tx, actor, "erase", &resource, None).await?;
        // Past this point the handle is unusable whatever happens: close it and forget it.
        *alive = false;
        h.db.close().await;
        self.patients.lock().await.remove(&p);
        self.models.patient_erased(p.clinic, p.id);
        remove_db_files(&h.db.path).await?;
        tx.commit().await
    }

    async fn export_patient(&self, actor: &Actor, p: PatientRef) -> Result<PathBuf> {
        let h = self.live_patient(p).await?;
        let tmp = self.root.join("tmp").join(format!("{}.db", Uuid::new_v4()));
        let tmp_str = tmp
            .to_str()
            .ok_or_else(|| StorageError::Internal("data directory path is not UTF-8".into()))?
            .to_string();
        sqlx::query("VACUUM INTO ?")
            .bind(tmp_str)
            .execute(&h.db.pool)
            .await?;
        audited_export(tmp, self.audit_export(actor, p)).await
    }
}

#[async_trait]
impl Demonstrations for SqliteStorage {
    /// Write the model (and, for an upload, its demonstration) to the patient's database and
    /// append the audit row to the catalog, committing catalog first, then the patient file
    /// (see the module docs).
    async fn store_model(&self, actor: &Actor, w: ModelWrite<'_>) -> Result<StoredModel> {
        let catalog = self.catalog(w.patient.clinic).await?;
        let h = self.live_patient(w.patient).await?;
        if let LearnedFrom::Stored(id) = w.from {
            w.check_source(patient::demonstration_task(&h.db.pool, id).await?)?;
        }
        let mut ptx = h.db.begin_write().await?;
        if let LearnedFrom::Upload(d) = w.from {
            patient::insert_demonstration(&mut ptx.tx, d).await?;
        }
        let (primitive_id, created_at) =
            patient::insert_model(&mut ptx.tx, w.task, w.demonstration_id(), w.model).await?;
        let mut ctx = catalog.begin_write().await?;
        let (resource, detail) = w.audited(primitive_id);
        audit::append(&mut ctx.tx, actor, w.action(), &resource, Some(&detail)).await?;
        ctx.commit().await?;
        ptx.commit().await?;
        let stored = w.stored(primitive_id, created_at);
        let cached = Some(Arc::new(stored.clone()));
        self.models.task_changed(&w.task().key(), cached);
        Ok(stored)
    }

    async fn latest_demonstration(&self, t: TaskRef<'_>) -> Result<Demonstration> {
        let h = self.live_patient(t.patient).await?;
        patient::latest_demonstration(&h.db.pool, t.task).await
    }

    async fn list_tasks(&self, p: PatientRef) -> Result<Vec<TaskListing>> {
        let h = self.live_patient(p).await?;
        patient::list_tasks(&h.db.pool).await
    }

    async fn current_model(&self, t: TaskRef<'_>) -> Result<Arc<StoredModel>> {
        let h = self.live_patient(t.patient).await?;
        let load = patient::current_model(&h.db.pool, t.task);
        self.models.current(t.key(), true, load).await
    }

    async fn task_models(&self, t: TaskRef<'_>) -> Result<ModelSet> {
        let h = self.live_patient(t.patient).await?;
        let load = patient::task_models(&h.db.pool, t.task);
        self.models.set(t.key(), true, load).await
    }
}

#[async_trait]
impl Activities for SqliteStorage {
    async fn put_activity(
        &self,
        actor: &Actor,
        a: ActivityWrite,
    ) -> Result<(ActivityRecord, bool)> {
        let catalog = self.catalog(a.clinic).await?;
        activities::put(&catalog, actor, &a).await
    }

    async fn get_activity(&self, clinic: Uuid, name: &str) -> Result<ActivityRecord> {
        let catalog = self.catalog(clinic).await?;
        activities::get(&catalog, name).await
    }

    async fn list_activities(&self, clinic: Uuid) -> Result<Vec<ActivityRecord>> {
        let catalog = self.catalog(clinic).await?;
        activities::list(&catalog).await
    }
}

#[async_trait]
impl Executions for SqliteStorage {
    async fn audit_read(&self, actor: &Actor, clinic: Uuid, read: AuditedRead<'_>) -> Result<()> {
        self.check_open()?;
        if !self.catalogs.knows(clinic) {
            return Err(StorageError::NotFound(Missing::Clinic));
        }
        self.reads.record(clinic, actor, read.action, read.resource)
    }

    async fn record_execution(&self, actor: &Actor, r: ExecutionReport<'_>) -> Result<Execution> {
        let primitive_id = self.current_model(r.task).await?.primitive_id;
        let catalog = self.catalog(r.task.patient.clinic).await?;
        let h = self.live_patient(r.task.patient).await?;
        let e = r.execution(primitive_id);
        let mut ptx = h.db.begin_write().await?;
        patient::insert_execution(&mut ptx.tx, &e).await?;
        let mut ctx = catalog.begin_write().await?;
        let (resource, detail) = r.audited(&e);
        audit::append(&mut ctx.tx, actor, "create", &resource, Some(detail)).await?;
        ctx.commit().await?;
        ptx.commit().await?;
        Ok(e)
    }

    async fn list_executions(&self, t: TaskRef<'_>) -> Result<Vec<Execution>> {
        let h = self.live_patient(t.patient).await?;
        patient::list_executions(&h.db.pool, t.task).await
    }
}

#[async_trait]
impl RobotJobs for SqliteStorage {
    async fn create_robot_job(&self, actor: &Actor, clinic: Uuid, job: &RobotJob) -> Result<()> {
        let catalog = self.catalog(clinic).await?;
        let mut tx = catalog.begin_write().await?;
        robot_jobs::insert(&mut tx.tx, job).await?;
        let (resource, detail) = (resources::robot_job(job), resources::robot_job_detail(job));
        audit::append(&mut tx.tx, actor, "create", &resource, Some(&detail)).await?;
        tx.commit().await
    }

    async fn get_robot_job(&self, clinic: Uuid, id: Uuid) -> Result<RobotJob> {
        let catalog = self.catalog(clinic).await?;
        robot_jobs::get(&catalog.pool, id).await
    }

    async fn robot_work(&self, clinic: Uuid, robot: &str) -> Result<Vec<RobotJob>> {
        let catalog = self.catalog(clinic).await?;
        robot_jobs::active_for(&catalog.pool, robot).await
    }

    async fn update_robot_job(&self, actor: &Actor, u: JobUpdate<'_>) -> Result<RobotJob> {
        let catalog = self.catalog(u.clinic).await?;
        let mut ctx = catalog.begin_write().await?;
        let mut job = robot_jobs::get_in(&mut ctx.tx, u.id)
            .await?
            .ok_or(StorageError::NotFound(Missing::Execution))?;
        let change = u.patch.apply_checked(&mut job, u.check)?;
        robot_jobs::update(&mut ctx.tx, &job).await?;
        if let Some(change) = change {
            let resource = resources::robot_job(&job);
            audit::append(&mut ctx.tx, actor, "update", &resource, Some(&change)).await?;
        }
        match u.history {
            None => ctx.commit().await?,
            Some((outcome, notes)) => {
                let p = PatientRef::new(u.clinic, job.patient_id);
                let primitive_id = self
                    .current_model(p.task(&job.task))
                    .await
                    .ok()
                    .map(|m| m.primitive_id);
                let h = self.patient(p).await?;
                let alive = h.alive.read().await;
                if !*alive {
                    return Err(StorageError::NotFound(Missing::Patient));
                }
                let e = Execution::new(u.id, &job.task, primitive_id, outcome, notes);
                let mut ptx = h.db.begin_write().await?;
                patient::insert_execution(&mut ptx.tx, &e).await?;
                ctx.commit().await?;
                ptx.commit().await?;
            }
        }
        Ok(job)
    }
}

#[async_trait]
impl RobotLinks for SqliteStorage {
    async fn put_robot_link(&self, clinic: Uuid, robot: &str, link: &StoredLink) -> Result<()> {
        let catalog = self.catalog(clinic).await?;
        let mut tx = catalog.begin_write().await?;
        robot_links::put(&mut tx.tx, robot, link).await?;
        tx.commit().await
    }

    async fn get_robot_link(&self, clinic: Uuid, robot: &str) -> Result<Option<StoredLink>> {
        let catalog = self.catalog(clinic).await?;
        robot_links::get(&catalog.pool, robot).await
    }
}

#[async_trait]
impl Storage for SqliteStorage {
    async fn ready(&self) -> Result<()> {
        self.check_open()?;
        let _: i64 = sqlx::query_scalar("SELECT 1")
            .fetch_one(&self.deployment.pool)
            .await?;
        Ok(())
    }

    async fn close(&self) {
        self.closed.store(true, Ordering::Release);
        let patients: Vec<_> = self.patients.lock().await.drain().map(|(_, h)| h).collect();
        for h in patients {
            let _alive = h.alive.write().await;
            h.db.close().await;
        }
        self.reads.close().await;
        self.catalogs.close().await;
        self.deployment.close().await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn actor() -> Actor {
        Actor {
            key_id: "k".into(),
            role: Role::Admin,
            request_id: None,
        }
    }

    fn config(dir: &Path, max_open_patients: usize) -> SqliteConfig {
        SqliteConfig {
            data_dir: dir.into(),
            max_open_patients,
        }
    }

    async fn open(config: SqliteConfig) -> SqliteStorage {
        SqliteStorage::open(config).await.unwrap()
    }

    /// A storage in `dir` with one clinic and one patient, for whom a demonstration of task
    /// "t" without trials and a model without subtasks are stored: what the storage keeps of
    /// an upload, with nothing learned.
    struct Uploaded {
        s: SqliteStorage,
        patient: PatientRef,
        demo: Demonstration,
        model: LearnedModel,
        stored: StoredModel,
    }

    async fn uploaded(dir: &Path) -> Uploaded {
        let s = open(config(dir, 4)).await;
        let clinic = s.create_clinic(&actor(), "C").await.unwrap();
        let p = s.create_patient(&actor(), clinic.id, "p").await.unwrap();
        let patient = PatientRef::new(clinic.id, p.id);
        let demo = Demonstration {
            id: Uuid::new_v4(),
            task: "t".into(),
            created_at: now(),
            boundaries: None,
            objects: None,
            trials: Vec::new(),
        };
        let model = LearnedModel {
            options: serde_json::json!({}),
            subtasks: Vec::new(),
            activity: None,
        };
        let w = ModelWrite::upload(patient, &demo, &model);
        let stored = s.store_model(&actor(), w).await.unwrap();
        Uploaded {
            s,
            patient,
            demo,
            model,
            stored,
        }
    }

    #[tokio::test]
    async fn audit_logs_refuse_update_and_delete() {
        let dir = tempfile::tempdir().unwrap();
        let s = open(config(dir.path(), 4)).await;
        let clinic = s.create_clinic(&actor(), "C").await.unwrap();
        s.create_patient(&actor(), clinic.id, "p").await.unwrap();
        let catalog = s.catalog(clinic.id).await.unwrap();
        for db in [&catalog.pool, &s.deployment.pool] {
            let n: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM audit")
                .fetch_one(db)
                .await
                .unwrap();
            assert!(n >= 1);
            let upd = sqlx::query("UPDATE audit SET actor = 'someone else'")
                .execute(db)
                .await;
            assert!(upd.unwrap_err().to_string().contains("append-only"));
            let del = sqlx::query("DELETE FROM audit").execute(db).await;
            assert!(del.unwrap_err().to_string().contains("append-only"));
        }
        s.close().await;
    }

    #[tokio::test]
    async fn reopening_keeps_clinics_and_patients() {
        let dir = tempfile::tempdir().unwrap();
        let config = config(dir.path(), 1);
        let s = open(config.clone()).await;
        let clinic = s.create_clinic(&actor(), "C").await.unwrap();
        let a = s.create_patient(&actor(), clinic.id, "a").await.unwrap();
        let b = s.create_patient(&actor(), clinic.id, "b").await.unwrap();
        // With one open patient database allowed, touching both evicts one.
        let (a, b) = (
            PatientRef::new(clinic.id, a.id),
            PatientRef::new(clinic.id, b.id),
        );
        s.list_tasks(a).await.unwrap();
        s.list_tasks(b).await.unwrap();
        s.close().await;
        let s = open(config).await;
        assert!(s.clinic_exists(clinic.id).await.unwrap());
        assert_eq!(s.list_patients(clinic.id).await.unwrap().len(), 2);
        assert!(s.list_tasks(a).await.unwrap().is_empty());
        s.close().await;
    }

    #[tokio::test]
    async fn erasure_drops_the_patients_cached_models() {
        let dir = tempfile::tempdir().unwrap();
        let Uploaded {
            s, patient, stored, ..
        } = uploaded(dir.path()).await;
        let (clinic, p) = (patient.clinic, patient.id);
        let current = s.current_model(patient.task("t")).await.unwrap();
        assert_eq!(current.primitive_id, stored.primitive_id);
        s.task_models(patient.task("t")).await.unwrap();
        assert!(s.models.holds_patient(clinic, p));
        s.delete_patient(&actor(), patient).await.unwrap();
        assert!(!s.models.holds_patient(clinic, p), "erasure kept models");
        assert!(matches!(
            s.current_model(patient.task("t")).await,
            Err(StorageError::NotFound(Missing::Patient))
        ));
        s.close().await;
    }

    #[tokio::test]
    async fn a_relearn_from_another_tasks_demonstration_is_refused_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let Uploaded {
            s,
            patient,
            demo,
            model,
            stored: first,
        } = uploaded(dir.path()).await;
        // Task "t"'s demonstration named for task "u", and a demonstration the patient lacks.
        for (task, from) in [("u", demo.id), ("t", Uuid::new_v4())] {
            let w = ModelWrite::relearn(patient.task(task), from, &model);
            assert!(matches!(
                s.store_model(&actor(), w).await,
                Err(StorageError::NotFound(Missing::Demonstration))
            ));
        }
        let current = s.current_model(patient.task("t")).await.unwrap();
        assert_eq!(current.primitive_id, first.primitive_id);
        assert_eq!(s.list_tasks(patient).await.unwrap().len(), 1);
        s.close().await;
    }
}
