//! The PostgreSQL backend, for central hosting: one database for every clinic, any number of
//! stateless service replicas in front of it.
//!
//! Clinics are isolated by the database, not by the handlers: clinic tables carry row-level
//! security policies keyed on the transaction-local setting `app.clinic` (see
//! `migrations/postgres/0001_init.sql` and [`tx`]), forced on the tables' owner too, and the
//! service's connections run as `dmp_app`, which owns nothing and bypasses nothing
//! ([`connect::verify_isolation`] refuses to start otherwise). A query that forgets the clinic
//! sees no rows rather than another clinic's.
//!
//! Differences from the SQLite backend, each because several replicas share the database:
//! - A change and its audit row commit in one transaction (one database, so no ordering rule
//!   is needed).
//! - Writes to one patient are serialised by a lock in the database (not an in-process
//!   mutex), so they queue correctly whichever replica they reach; erasure waits for them.
//! - Each replica caches verified keys and the current model of each task, so a plan reads
//!   nothing from the database; a revocation, a stored model or an erasure reaches every
//!   replica's caches through LISTEN/NOTIFY, and the write returns once every live replica has
//!   dropped what it changed ([`changes`]). A replica whose listener does not answer stops
//!   using its caches. A read that misses is one transaction with the clinic set.
//! - The per-patient export is built from the rows into a new SQLite file with the SQLite
//!   patient schema, so an export is the same kind of file from either backend.
//! - `database_bytes` is the size of the patient's rows as PostgreSQL stores them.

pub mod activities;
pub mod audit;
pub mod changes;
pub mod connect;
mod glue;
mod keys;
pub mod patient;
pub mod records;
mod robot_jobs;
mod robot_links;
pub mod tx;

use crate::storage::cache::{unrevoked, KeyCache, ModelCache, ModelSet};
use crate::storage::read_audit::ReadAudit;
use crate::storage::records::{ClinicRecords, OperatorRecords, PatientRecords};
use crate::storage::resources;
use crate::storage::robot_jobs::{JobUpdate, RobotJob};
use crate::storage::robot_links::StoredLink;
use crate::storage::rows::{self, Value, PATIENT_COLUMNS};
use crate::storage::sqlite::records::write_patient_file;
use crate::storage::statements::{self, insert_admin_key};
use crate::storage::*;
use async_trait::async_trait;
use audit::Log;
use changes::{Change, Changes, Invalidate};
use sqlx::postgres::PgConnectOptions;
use sqlx::PgPool;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use tx::Mode;
use uuid::Uuid;

/// How to reach the database.
#[derive(Debug, Clone)]
pub struct PostgresConfig {
    /// The serving connections (`--database-url`). Their user must be `dmp_app` or a member
    /// of it; each connection switches to `dmp_app` before use.
    pub connect: PgConnectOptions,
    /// Who applies the migrations on open.
    pub migrations: Migrations,
    /// Connections of this replica's pool.
    pub max_connections: u32,
    /// Where export snapshots are written while they are downloaded.
    pub export_dir: PathBuf,
}

/// Who applies the schema migrations when the storage opens. Never the serving login: a
/// login that owns the tables is refused ([`connect::check_login`]).
#[derive(Debug, Clone)]
pub enum Migrations {
    /// The owning role (`--database-owner-url`); `connect` only serves.
    Owner(Box<PgConnectOptions>),
    /// Nobody: `dmp-planner schema` applied them (replicas whose login may not).
    Skip,
}

/// How long opening waits for the change listener's first heartbeat.
const LISTENER_START: std::time::Duration = std::time::Duration::from_secs(5);

/// Entries of each cache per replica; beyond this a cache starts over.
const CACHE_ENTRIES: usize = 4096;

/// What a replica keeps in memory; [`changes`] drops what changes.
struct Caches {
    keys: KeyCache,
    models: ModelCache,
}

impl Invalidate for Caches {
    fn apply(&self, change: &Change) {
        match change {
            Change::Key { clinic, id } => self.keys.remove(&(*clinic, id.clone())),
            Change::Model {
                clinic,
                patient,
                task,
            } => {
                let key = (*clinic, *patient, task.clone());
                self.models.task_changed(&key, None);
            }
            Change::Patient { clinic, patient } => self.models.patient_erased(*clinic, *patient),
        }
    }

    fn clear(&self) {
        self.keys.clear();
        self.models.clear();
    }
}

pub struct PostgresStorage {
    pool: PgPool,
    reads: ReadAudit,
    caches: Arc<Caches>,
    changes: Arc<Changes>,
    export_dir: PathBuf,
    closed: AtomicBool,
}

impl PostgresStorage {
    /// Migrate the schema, connect the pool and check that isolation holds.
    pub async fn open(config: PostgresConfig) -> Result<PostgresStorage> {
        connect::check_login(&config.connect).await?;
        match &config.migrations {
            Migrations::Owner(owner) => connect::migrate(owner).await?,
            Migrations::Skip => {}
        }
        let pool = connect::pool(&config).await?;
        tokio::fs::create_dir_all(&config.export_dir).await?;
        let caches = Arc::new(Caches {
            keys: KeyCache::new(CACHE_ENTRIES),
            models: ModelCache::new(CACHE_ENTRIES),
        });
        let changes = Changes::start(&config.connect, caches.clone());
        if !changes.ready(LISTENER_START).await {
            tracing::warn!(
                "the change listener is not answering yet: this replica reads the database on every request until it does"
            );
        }
        Ok(PostgresStorage {
            reads: ReadAudit::start(
                Arc::new(audit::ReadWriter { pool: pool.clone() }),
                crate::storage::read_audit::LINGER,
            ),
            pool,
            changes,
            caches,
            export_dir: config.export_dir,
            closed: AtomicBool::new(false),
        })
    }

    fn check_open(&self) -> Result<()> {
        if self.closed.load(Ordering::Acquire) {
            return Err(StorageError::Unavailable("shutting down".into()));
        }
        Ok(())
    }

    async fn begin(&self, clinic: Uuid, mode: Mode) -> Result<tx::Tx> {
        self.check_open()?;
        tx::begin(&self.pool, clinic, mode).await
    }

    /// A write of `clinic` that changes what replicas cache: registered with [`changes`]
    /// first, so that [`Self::changed`] can wait for every replica to drop it.
    async fn begin_change(&self, clinic: Uuid) -> Result<(tx::Tx, changes::Pending)> {
        self.check_open()?;
        let pending = self.changes.expect();
        let tx = tx::begin_change(&self.pool, clinic, pending.token()).await?;
        Ok((tx, pending))
    }

    /// After the commit of a [`Self::begin_change`] write: drop the change from this
    /// replica's caches at once, then wait for the others'.
    async fn changed(&self, pending: changes::Pending, change: Change) {
        self.caches.apply(&change);
        pending.wait().await;
    }

    async fn clinic_known(conn: &mut sqlx::PgConnection, clinic: Uuid) -> Result<()> {
        let found: Option<i32> = sqlx::query_scalar("SELECT 1 FROM clinics WHERE id = $1")
            .bind(clinic)
            .fetch_optional(conn)
            .await?;
        found
            .map(|_| ())
            .ok_or(StorageError::NotFound(Missing::Clinic))
    }

    /// The audit row of an export of patient `s`.
    async fn audit_export(&self, actor: &Actor, s: PatientRef) -> Result<()> {
        let mut tx = self.begin(s.clinic, Mode::Write).await?;
        let (log, resource) = (Log::Clinic(s.clinic), resources::patient(s.id));
        audit::append(&mut tx, log, actor, "export", &resource, None).await?;
        Ok(tx.commit().await?)
    }

    // --- whole records, for `dmp-planner migrate` and its checks --------------------------

    pub async fn read_operators(&self) -> Result<OperatorRecords> {
        let mut tx = tx::begin_deployment(&self.pool).await?;
        records::read_operators(&mut tx).await
    }

    pub async fn write_operators(&self, r: &OperatorRecords) -> Result<()> {
        let mut tx = tx::begin_deployment(&self.pool).await?;
        records::write_operators(&mut tx, r).await?;
        Ok(tx.commit().await?)
    }

    pub async fn read_clinic(&self, clinic: Uuid) -> Result<ClinicRecords> {
        let mut tx = self.begin(clinic, Mode::Read).await?;
        records::read_clinic(&mut tx, clinic).await
    }

    pub async fn read_patient(&self, clinic: Uuid, patient: Uuid) -> Result<PatientRecords> {
        let mut tx = self.begin(clinic, Mode::Read).await?;
        records::read_patient(&mut tx, PatientRef::new(clinic, patient)).await
    }

    /// Begin a write transaction of `clinic`, for copying a clinic in whole: the caller
    /// writes with [`records::write_clinic`] and [`records::write_patient`] and commits once.
    pub async fn begin_clinic_write(&self, clinic: Uuid) -> Result<tx::Tx> {
        self.begin(clinic, Mode::Write).await
    }
}

#[async_trait]
impl Operators for PostgresStorage {
    async fn admin_key_count(&self) -> Result<u64> {
        statements::admin_key_count(&self.pool).await
    }

    async fn ensure_admin_key(&self, key_id: &str, hash: &[u8], label: &str) -> Result<bool> {
        let mut tx = tx::begin_deployment(&self.pool).await?;
        let key = KeyWrite {
            id: key_id,
            hash,
            role: Role::Admin,
            label,
        };
        let inserted = insert_admin_key(&mut *tx, &key.stored()).await?;
        if inserted {
            let (system, resource) = (Actor::bootstrap(), resources::admin_key(key_id));
            audit::append(&mut tx, Log::Operators, &system, "create", &resource, None).await?;
        }
        tx.commit().await?;
        Ok(inserted)
    }

    async fn find_admin_key(&self, key_id: &str) -> Result<Option<StoredKey>> {
        self.check_open()?;
        let load = statements::find_admin_key(&self.pool, key_id);
        let key = (None, key_id.to_string());
        self.caches
            .keys
            .get_or_load(key, self.changes.fresh(), unrevoked, load)
            .await
    }

    async fn create_clinic(&self, actor: &Actor, name: &str) -> Result<Clinic> {
        self.check_open()?;
        let clinic = Clinic::new(name);
        let mut tx = tx::begin_deployment(&self.pool).await?;
        statements::insert_clinic(&mut *tx, &clinic).await?;
        audit::append(
            &mut tx,
            Log::Operators,
            actor,
            "create",
            &resources::clinic(clinic.id),
            Some(name),
        )
        .await?;
        tx.commit().await?;
        Ok(clinic)
    }

    async fn list_clinics(&self) -> Result<Vec<Clinic>> {
        self.check_open()?;
        statements::list_clinics(&self.pool).await
    }

    async fn clinic_exists(&self, clinic: Uuid) -> Result<bool> {
        self.check_open()?;
        let mut conn = self.pool.acquire().await?;
        match Self::clinic_known(&mut conn, clinic).await {
            Ok(()) => Ok(true),
            Err(StorageError::NotFound(_)) => Ok(false),
            Err(e) => Err(e),
        }
    }

    async fn create_key(&self, actor: &Actor, clinic: Uuid, w: KeyWrite<'_>) -> Result<KeyRecord> {
        let key = w.stored();
        let mut tx = self.begin(clinic, Mode::Write).await?;
        Self::clinic_known(&mut tx, clinic).await?;
        keys::insert_clinic(&mut tx, clinic, &key).await?;
        let (log, resource) = (Log::Clinic(clinic), resources::key(w.id));
        let role = w.role.as_str();
        audit::append(&mut tx, log, actor, "create", &resource, Some(role)).await?;
        tx.commit().await?;
        Ok(key.record)
    }

    async fn list_keys(&self, clinic: Uuid) -> Result<Vec<KeyRecord>> {
        let mut tx = self.begin(clinic, Mode::Read).await?;
        Self::clinic_known(&mut tx, clinic).await?;
        Ok(keys::all_clinic(&mut tx, clinic)
            .await?
            .into_iter()
            .map(|k| k.record)
            .collect())
    }

    async fn revoke_key(&self, actor: &Actor, clinic: Uuid, key_id: &str) -> Result<()> {
        let (mut tx, pending) = self.begin_change(clinic).await?;
        Self::clinic_known(&mut tx, clinic).await?;
        let sql =
            "UPDATE keys SET revoked_at = $1 WHERE clinic_id = $2 AND id = $3 AND revoked_at IS NULL";
        let values = vec![
            Value::Text(now().into()),
            Value::Id(clinic),
            Value::Text(key_id.into()),
        ];
        statements::change_one(&mut *tx, sql, values, Missing::Key).await?;
        let (log, resource) = (Log::Clinic(clinic), resources::key(key_id));
        audit::append(&mut tx, log, actor, "revoke", &resource, None).await?;
        tx.commit().await?;
        let change = Change::Key {
            clinic: Some(clinic),
            id: key_id.to_string(),
        };
        self.changed(pending, change).await;
        Ok(())
    }

    async fn find_clinic_key(&self, clinic: Uuid, key_id: &str) -> Result<Option<StoredKey>> {
        let load = async {
            let mut tx = self.begin(clinic, Mode::Read).await?;
            keys::find_clinic(&mut tx, clinic, key_id).await
        };
        let key = (Some(clinic), key_id.to_string());
        self.caches
            .keys
            .get_or_load(key, self.changes.fresh(), unrevoked, load)
            .await
    }

    async fn list_audit(&self, clinic: Uuid, after: i64, limit: u32) -> Result<Vec<AuditEntry>> {
        self.check_open()?;
        self.reads.flush().await?;
        let mut tx = self.begin(clinic, Mode::Read).await?;
        Self::clinic_known(&mut tx, clinic).await?;
        audit::list(&mut tx, Log::Clinic(clinic), after, limit).await
    }
}

#[async_trait]
impl Patients for PostgresStorage {
    async fn create_patient(&self, actor: &Actor, clinic: Uuid, label: &str) -> Result<Patient> {
        let p = Patient::new(label);
        let mut tx = self.begin(clinic, Mode::Write).await?;
        let sql = glue::insert("patients", &format!("clinic_id, {PATIENT_COLUMNS}"));
        let inserted = glue::bind(sqlx::query(&sql).bind(clinic), rows::patient_values(&p))
            .execute(&mut *tx)
            .await;
        match inserted {
            Err(sqlx::Error::Database(d)) if d.is_foreign_key_violation() => {
                return Err(StorageError::NotFound(Missing::Clinic))
            }
            other => other?,
        };
        let (log, resource) = (Log::Clinic(clinic), resources::patient(p.id));
        audit::append(&mut tx, log, actor, "create", &resource, None).await?;
        tx.commit().await?;
        Ok(p)
    }

    async fn list_patients(&self, clinic: Uuid) -> Result<Vec<Patient>> {
        let mut tx = self.begin(clinic, Mode::Read).await?;
        records::patients(&mut tx, clinic).await
    }

    async fn get_patient(&self, s: PatientRef) -> Result<Patient> {
        let mut tx = self.begin(s.clinic, Mode::Read).await?;
        let sql =
            format!("SELECT {PATIENT_COLUMNS} FROM patients WHERE clinic_id = $1 AND id = $2");
        let values = vec![Value::Id(s.clinic), Value::Id(s.id)];
        statements::one(&mut *tx, &sql, values, rows::patient)
            .await?
            .ok_or(StorageError::NotFound(Missing::Patient))
    }

    async fn patient_file_bytes(&self, s: PatientRef) -> Result<u64> {
        let mut tx = self.begin(s.clinic, Mode::Read).await?;
        if !patient::exists(&mut tx, s).await? {
            return Err(StorageError::NotFound(Missing::Patient));
        }
        patient::stored_bytes(&mut tx, s).await
    }

    async fn delete_patient(&self, actor: &Actor, s: PatientRef) -> Result<()> {
        let (mut tx, pending) = self.begin_change(s.clinic).await?;
        // Waits for the writes to this patient in flight.
        patient::lock_only(&mut tx, s).await?;
        let sql = "DELETE FROM patients WHERE clinic_id = $1 AND id = $2";
        let values = vec![Value::Id(s.clinic), Value::Id(s.id)];
        statements::change_one(&mut *tx, sql, values, Missing::Patient).await?;
        let (log, resource) = (Log::Clinic(s.clinic), resources::patient(s.id));
        audit::append(&mut tx, log, actor, "erase", &resource, None).await?;
        tx.commit().await?;
        let change = Change::Patient {
            clinic: s.clinic,
            patient: s.id,
        };
        self.changed(pending, change).await;
        Ok(())
    }

    async fn export_patient(&self, actor: &Actor, s: PatientRef) -> Result<PathBuf> {
        // One read-only transaction: the snapshot is of one moment.
        let records = {
            let mut tx = self.begin(s.clinic, Mode::Read).await?;
            if !patient::exists(&mut tx, s).await? {
                return Err(StorageError::NotFound(Missing::Patient));
            }
            records::read_patient(&mut tx, s).await?
        };
        let path = self.export_dir.join(format!("{}.db", Uuid::new_v4()));
        write_patient_file(&path, &records).await?;
        audited_export(path, self.audit_export(actor, s)).await
    }
}

#[async_trait]
impl Demonstrations for PostgresStorage {
    /// Store a model (and, for an upload, its demonstration) with its audit row, under the
    /// patient's write lock.
    async fn store_model(&self, actor: &Actor, w: ModelWrite<'_>) -> Result<StoredModel> {
        let s = w.patient;
        let (mut tx, pending) = self.begin_change(s.clinic).await?;
        patient::lock(&mut tx, s).await?;
        match w.from {
            LearnedFrom::Upload(d) => patient::insert_demonstration(&mut tx, s, d).await?,
            LearnedFrom::Stored(id) => {
                w.check_source(patient::demonstration_task(&mut tx, s, id).await?)?
            }
        }
        let (primitive_id, created_at) =
            patient::insert_model(&mut tx, s, w.task, w.demonstration_id(), w.model).await?;
        let (resource, detail) = w.audited(primitive_id);
        let log = Log::Clinic(s.clinic);
        audit::append(&mut tx, log, actor, w.action(), &resource, Some(&detail)).await?;
        tx.commit().await?;
        let change = Change::Model {
            clinic: s.clinic,
            patient: s.id,
            task: w.task.to_string(),
        };
        self.changed(pending, change).await;
        Ok(w.stored(primitive_id, created_at))
    }

    async fn latest_demonstration(&self, t: TaskRef<'_>) -> Result<Demonstration> {
        let s = t.patient;
        let mut tx = self.begin(s.clinic, Mode::Read).await?;
        if !patient::exists(&mut tx, s).await? {
            return Err(StorageError::NotFound(Missing::Patient));
        }
        patient::latest_demonstration(&mut tx, s, t.task).await
    }

    async fn list_tasks(&self, s: PatientRef) -> Result<Vec<TaskListing>> {
        let mut tx = self.begin(s.clinic, Mode::Read).await?;
        if !patient::exists(&mut tx, s).await? {
            return Err(StorageError::NotFound(Missing::Patient));
        }
        patient::list_tasks(&mut tx, s).await
    }

    async fn current_model(&self, t: TaskRef<'_>) -> Result<Arc<StoredModel>> {
        let load = async {
            let s = t.patient;
            let mut tx = self.begin(s.clinic, Mode::Read).await?;
            let id = patient::current_primitive_id(&mut tx, s, t.task).await?;
            Ok(patient::primitive_by_id(&mut tx, s, id).await?.stored)
        };
        let fresh = self.changes.fresh();
        self.caches.models.current(t.key(), fresh, load).await
    }

    async fn task_models(&self, t: TaskRef<'_>) -> Result<ModelSet> {
        let load = async {
            let s = t.patient;
            let mut tx = self.begin(s.clinic, Mode::Read).await?;
            if !patient::exists(&mut tx, s).await? {
                return Err(StorageError::NotFound(Missing::Patient));
            }
            patient::task_models(&mut tx, s, t.task).await
        };
        let fresh = self.changes.fresh();
        self.caches.models.set(t.key(), fresh, load).await
    }
}

#[async_trait]
impl Activities for PostgresStorage {
    async fn put_activity(
        &self,
        actor: &Actor,
        a: ActivityWrite,
    ) -> Result<(ActivityRecord, bool)> {
        let mut tx = self.begin(a.clinic, Mode::Write).await?;
        let put = activities::put(&mut tx, actor, &a).await?;
        tx.commit().await?;
        Ok(put)
    }

    async fn get_activity(&self, clinic: Uuid, name: &str) -> Result<ActivityRecord> {
        let mut tx = self.begin(clinic, Mode::Read).await?;
        activities::get(&mut tx, clinic, name).await
    }

    async fn list_activities(&self, clinic: Uuid) -> Result<Vec<ActivityRecord>> {
        let mut tx = self.begin(clinic, Mode::Read).await?;
        activities::list(&mut tx, clinic).await
    }
}

#[async_trait]
impl Executions for PostgresStorage {
    async fn audit_read(&self, actor: &Actor, clinic: Uuid, read: AuditedRead<'_>) -> Result<()> {
        self.check_open()?;
        self.reads.record(clinic, actor, read.action, read.resource)
    }

    async fn record_execution(&self, actor: &Actor, r: ExecutionReport<'_>) -> Result<Execution> {
        let s = r.task.patient;
        let mut tx = self.begin(s.clinic, Mode::Write).await?;
        patient::lock(&mut tx, s).await?;
        let primitive_id = patient::current_primitive_id(&mut tx, s, r.task.task).await?;
        let e = r.execution(primitive_id);
        patient::insert_execution(&mut tx, s, &e).await?;
        let (resource, detail) = r.audited(&e);
        let log = Log::Clinic(s.clinic);
        audit::append(&mut tx, log, actor, "create", &resource, Some(detail)).await?;
        tx.commit().await?;
        Ok(e)
    }

    async fn list_executions(&self, t: TaskRef<'_>) -> Result<Vec<Execution>> {
        let s = t.patient;
        let mut tx = self.begin(s.clinic, Mode::Read).await?;
        if !patient::exists(&mut tx, s).await? {
            return Err(StorageError::NotFound(Missing::Patient));
        }
        patient::list_executions(&mut tx, s, t.task).await
    }
}

#[async_trait]
impl RobotJobs for PostgresStorage {
    async fn create_robot_job(&self, actor: &Actor, clinic: Uuid, job: &RobotJob) -> Result<()> {
        let mut tx = self.begin(clinic, Mode::Write).await?;
        robot_jobs::insert(&mut tx, clinic, job).await?;
        let (resource, detail) = (resources::robot_job(job), resources::robot_job_detail(job));
        let log = Log::Clinic(clinic);
        audit::append(&mut tx, log, actor, "create", &resource, Some(&detail)).await?;
        Ok(tx.commit().await?)
    }

    async fn get_robot_job(&self, clinic: Uuid, id: Uuid) -> Result<RobotJob> {
        let mut tx = self.begin(clinic, Mode::Read).await?;
        robot_jobs::get(&mut tx, clinic, id, false)
            .await?
            .ok_or(StorageError::NotFound(Missing::Execution))
    }

    async fn robot_work(&self, clinic: Uuid, robot: &str) -> Result<Vec<RobotJob>> {
        let mut tx = self.begin(clinic, Mode::Read).await?;
        robot_jobs::active_for(&mut tx, clinic, robot).await
    }

    async fn update_robot_job(&self, actor: &Actor, u: JobUpdate<'_>) -> Result<RobotJob> {
        let (clinic, id) = (u.clinic, u.id);
        let mut tx = self.begin(clinic, Mode::Write).await?;
        // Writing the execution into the patient's history takes the patient's write lock,
        // and erasure takes that lock before its cascade locks the patient's jobs: so take it
        // before the job's row lock too, or the two could deadlock.
        if u.history.is_some() {
            let patient = robot_jobs::patient_of(&mut tx, clinic, id)
                .await?
                .ok_or(StorageError::NotFound(Missing::Execution))?;
            patient::lock(&mut tx, PatientRef::new(clinic, patient)).await?;
        }
        let mut job = robot_jobs::get(&mut tx, clinic, id, true)
            .await?
            .ok_or(StorageError::NotFound(Missing::Execution))?;
        let change = u.patch.apply_checked(&mut job, u.check)?;
        robot_jobs::update(&mut tx, clinic, &job).await?;
        if let Some(change) = change {
            let (log, resource) = (Log::Clinic(clinic), resources::robot_job(&job));
            audit::append(&mut tx, log, actor, "update", &resource, Some(&change)).await?;
        }
        if let Some((outcome, notes)) = u.history {
            let s = PatientRef::new(clinic, job.patient_id);
            let primitive_id = match patient::current_primitive_id(&mut tx, s, &job.task).await {
                Ok(p) => Some(p),
                Err(StorageError::NotFound(_)) => None,
                Err(e) => return Err(e),
            };
            let e = Execution::new(id, &job.task, primitive_id, outcome, notes);
            patient::insert_execution(&mut tx, s, &e).await?;
        }
        tx.commit().await?;
        Ok(job)
    }
}

#[async_trait]
impl RobotLinks for PostgresStorage {
    async fn put_robot_link(&self, clinic: Uuid, robot: &str, link: &StoredLink) -> Result<()> {
        let mut tx = self.begin(clinic, Mode::Write).await?;
        robot_links::put(&mut tx, clinic, robot, link).await?;
        Ok(tx.commit().await?)
    }

    async fn get_robot_link(&self, clinic: Uuid, robot: &str) -> Result<Option<StoredLink>> {
        let mut tx = self.begin(clinic, Mode::Read).await?;
        robot_links::get(&mut tx, clinic, robot).await
    }
}

#[async_trait]
impl Storage for PostgresStorage {
    async fn ready(&self) -> Result<()> {
        self.check_open()?;
        let _: i32 = sqlx::query_scalar("SELECT 1").fetch_one(&self.pool).await?;
        Ok(())
    }

    async fn close(&self) {
        self.closed.store(true, Ordering::Release);
        self.changes.close().await;
        self.reads.close().await;
        self.pool.close().await;
    }
}
