//! Storage: the deployment's clinics, each clinic's catalog (keys, patients, audit log) and
//! each patient's own database of demonstrations and learned primitives.
//!
//! Handlers only see the [`Storage`] trait. Two backends implement it: [`sqlite`] (one machine,
//! one file per patient) and [`postgres`] (central hosting: one database, clinics isolated by
//! row-level security). [`migrate`] copies a SQLite data directory into PostgreSQL. The types
//! here are plain data: they know nothing of HTTP and nothing of the DMP core (the service's
//! `learning` module converts between the core and [`LearnedModel`]).

pub mod audit_chain;
pub mod blob;
pub mod cache;
pub mod dialect;
pub mod migrate;
pub mod migrations;
pub mod postgres;
pub mod read_audit;
pub mod records;
pub mod resources;
pub mod robot_jobs;
pub mod robot_links;
pub mod rows;
pub mod sqlite;
pub mod statements;

use async_trait::async_trait;
use robot_jobs::{JobUpdate, RobotJob};
use robot_links::StoredLink;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use uuid::Uuid;

/// Who may do what. Operators (admin) manage clinics and keys but never see patient data;
/// clinicians manage patients, demonstrations and plans; the robot bridge only plans and
/// reports executions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    Admin,
    Clinician,
    Bridge,
}

impl Role {
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Admin => "admin",
            Role::Clinician => "clinician",
            Role::Bridge => "bridge",
        }
    }

    pub fn parse(s: &str) -> Option<Role> {
        match s {
            "admin" => Some(Role::Admin),
            "clinician" => Some(Role::Clinician),
            "bridge" => Some(Role::Bridge),
            _ => None,
        }
    }
}

/// The authenticated caller of a request, written into every audit row.
#[derive(Debug, Clone)]
pub struct Actor {
    pub key_id: String,
    pub role: Role,
    pub request_id: Option<String>,
}

impl Actor {
    /// The service itself, creating the first admin key at start (no request, no key yet).
    pub fn bootstrap() -> Actor {
        Actor {
            key_id: "bootstrap".into(),
            role: Role::Admin,
            request_id: None,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Clinic {
    pub id: Uuid,
    pub name: String,
    pub created_at: String,
}

impl Clinic {
    /// A new clinic, with a new id, created now.
    pub fn new(name: &str) -> Clinic {
        Clinic {
            id: Uuid::new_v4(),
            name: name.to_string(),
            created_at: now(),
        }
    }

    /// Why a clinic cannot be named `name`: names are unique.
    pub fn name_taken(name: &str) -> StorageError {
        StorageError::Conflict(format!("a clinic named {name:?} already exists"))
    }
}

/// A key as listed (never its secret or hash).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KeyRecord {
    pub id: String,
    pub role: Role,
    pub label: String,
    pub created_at: String,
    pub revoked_at: Option<String>,
}

/// A key with the SHA-256 of its secret, for verification.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredKey {
    pub record: KeyRecord,
    pub hash: Vec<u8>,
}

/// A key to store: its id, the SHA-256 of its secret, its role and label. One value, so
/// that creating a key ([`Operators::create_key`]) names four things that belong together
/// once, rather than as four arguments of which two are strings easily swapped.
#[derive(Debug, Clone, Copy)]
pub struct KeyWrite<'a> {
    pub id: &'a str,
    pub hash: &'a [u8],
    pub role: Role,
    pub label: &'a str,
}

impl KeyWrite<'_> {
    /// The key as stored: created now and not revoked.
    pub fn stored(self) -> StoredKey {
        StoredKey {
            record: KeyRecord {
                id: self.id.to_string(),
                role: self.role,
                label: self.label.to_string(),
                created_at: now(),
                revoked_at: None,
            },
            hash: self.hash.to_vec(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Patient {
    pub id: Uuid,
    pub label: String,
    pub created_at: String,
}

impl Patient {
    /// A new patient, with a new id, created now.
    pub fn new(label: &str) -> Patient {
        Patient {
            id: Uuid::new_v4(),
            label: label.to_string(),
            created_at: now(),
        }
    }
}

/// Which patient of which clinic. A patient's id means nothing without its clinic (an id of
/// another clinic is `NotFound`), so every patient-scoped storage call takes the two as one
/// value instead of two `Uuid`s that could be passed in the wrong order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PatientRef {
    pub clinic: Uuid,
    pub id: Uuid,
}

impl PatientRef {
    pub fn new(clinic: Uuid, id: Uuid) -> PatientRef {
        PatientRef { clinic, id }
    }

    /// The patient's task `task`.
    pub fn task(self, task: &str) -> TaskRef<'_> {
        TaskRef {
            patient: self,
            task,
        }
    }
}

/// Which task of which patient of which clinic: what the calls about one task's
/// demonstrations, models and executions name, as one value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TaskRef<'a> {
    pub patient: PatientRef,
    pub task: &'a str,
}

impl<'a> TaskRef<'a> {
    pub fn new(clinic: Uuid, patient: Uuid, task: &'a str) -> TaskRef<'a> {
        PatientRef::new(clinic, patient).task(task)
    }

    /// What the backends' model caches know the task by.
    pub fn key(&self) -> cache::TaskKey {
        (self.patient.clinic, self.patient.id, self.task.to_string())
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AuditEntry {
    pub seq: i64,
    pub at: String,
    pub actor: String,
    pub role: String,
    pub action: String,
    pub resource: String,
    pub request_id: Option<String>,
    pub detail: Option<String>,
    /// The row's link in the log's hash chain, hex ([`audit_chain`]); `None` for a row written
    /// without one behind the service's back.
    pub hash: Option<String>,
}

pub use dmp_planning::model::{
    Boundaries, Demonstration, DimensionModel, LearnedModel, RawTrial, Space, SpaceModel,
    StoredModel, SubtaskModel,
};

/// What a model to store was learned from.
#[derive(Debug, Clone, Copy)]
pub enum LearnedFrom<'a> {
    /// A demonstration uploaded with it, stored in the same write.
    Upload(&'a Demonstration),
    /// A demonstration stored before, of the same task (a relearn).
    Stored(Uuid),
}

/// A model to store as the newest primitive of `task` of `patient`
/// ([`Demonstrations::store_model`]).
#[derive(Debug, Clone, Copy)]
pub struct ModelWrite<'a> {
    pub patient: PatientRef,
    pub task: &'a str,
    pub from: LearnedFrom<'a>,
    pub model: &'a LearnedModel,
}

impl<'a> ModelWrite<'a> {
    /// A model learned from `demo`, uploaded with it.
    pub fn upload(
        patient: PatientRef,
        demo: &'a Demonstration,
        model: &'a LearnedModel,
    ) -> ModelWrite<'a> {
        ModelWrite {
            patient,
            task: &demo.task,
            from: LearnedFrom::Upload(demo),
            model,
        }
    }

    /// A model learned again from `demonstration`, stored before for `task`.
    pub fn relearn(
        task: TaskRef<'a>,
        demonstration: Uuid,
        model: &'a LearnedModel,
    ) -> ModelWrite<'a> {
        ModelWrite {
            patient: task.patient,
            task: task.task,
            from: LearnedFrom::Stored(demonstration),
            model,
        }
    }

    /// The task the model is stored for.
    pub fn task(&self) -> TaskRef<'a> {
        TaskRef {
            patient: self.patient,
            task: self.task,
        }
    }

    /// A relearn learns from one of its own task's demonstrations: `found` is the task the
    /// stored demonstration belongs to (`None`: the patient has no such demonstration).
    pub fn check_source(&self, found: Option<String>) -> Result<()> {
        match found {
            Some(t) if t == self.task => Ok(()),
            _ => Err(StorageError::NotFound(Missing::Demonstration)),
        }
    }

    pub fn demonstration_id(&self) -> Uuid {
        match self.from {
            LearnedFrom::Upload(d) => d.id,
            LearnedFrom::Stored(id) => id,
        }
    }

    /// The audit row's action: `create` for an upload, `relearn` for a relearn.
    pub fn action(&self) -> &'static str {
        match self.from {
            LearnedFrom::Upload(_) => "create",
            LearnedFrom::Stored(_) => "relearn",
        }
    }

    /// The audit row's resource and detail once the model is primitive `primitive`.
    pub fn audited(&self, primitive: Uuid) -> (String, String) {
        let detail = resources::model_detail(primitive, self.demonstration_id(), self.model);
        (resources::task(self.patient.id, self.task), detail)
    }

    /// The model as stored, primitive `primitive_id` created at `created_at`.
    pub fn stored(&self, primitive_id: Uuid, created_at: String) -> StoredModel {
        StoredModel {
            primitive_id,
            demonstration_id: self.demonstration_id(),
            task: self.task.to_string(),
            created_at,
            model: self.model.clone(),
            derived: Default::default(),
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct TaskListing {
    pub task: String,
    pub primitive_id: Uuid,
    pub demonstration_id: Uuid,
    pub learned_at: String,
    pub subtasks: usize,
    pub parameter_bytes: u64,
}

/// A clinic's own activity definition, as stored (the service checks and interprets it).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActivityRecord {
    pub name: String,
    pub definition: serde_json::Value,
    pub created_at: String,
    pub updated_at: String,
}

/// An activity definition to store as `name` in `clinic`'s catalog
/// ([`Activities::put_activity`]): what a write of one is about, as one value.
#[derive(Debug, Clone)]
pub struct ActivityWrite {
    pub clinic: Uuid,
    pub name: String,
    pub definition: serde_json::Value,
}

impl ActivityWrite {
    /// What the write at `at` leaves: a new record, or the one that `existed` since then,
    /// updated; with whether it was created.
    pub fn written(&self, existed: Option<String>, at: String) -> (ActivityRecord, bool) {
        let created = existed.is_none();
        let record = ActivityRecord {
            name: self.name.clone(),
            definition: self.definition.clone(),
            created_at: existed.unwrap_or_else(|| at.clone()),
            updated_at: at,
        };
        (record, created)
    }

    /// The audit row's action and resource, given whether the write created the record.
    pub fn audited(&self, created: bool) -> (&'static str, String) {
        let action = if created { "create" } else { "update" };
        (action, resources::activity(&self.name))
    }
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    Succeeded,
    Failed,
    Aborted,
}

impl Outcome {
    pub fn as_str(&self) -> &'static str {
        match self {
            Outcome::Succeeded => "succeeded",
            Outcome::Failed => "failed",
            Outcome::Aborted => "aborted",
        }
    }

    pub fn parse(s: &str) -> Option<Outcome> {
        match s {
            "succeeded" => Some(Outcome::Succeeded),
            "failed" => Some(Outcome::Failed),
            "aborted" => Some(Outcome::Aborted),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Execution {
    pub id: Uuid,
    pub task: String,
    pub primitive_id: Option<Uuid>,
    pub created_at: String,
    pub outcome: Outcome,
    pub notes: Option<String>,
}

impl Execution {
    /// Execution `id` of `task` with `primitive_id` (the task's current primitive, if it has
    /// one), reported now.
    pub fn new(
        id: Uuid,
        task: &str,
        primitive_id: Option<Uuid>,
        outcome: Outcome,
        notes: Option<String>,
    ) -> Execution {
        Execution {
            id,
            task: task.to_string(),
            primitive_id,
            created_at: now(),
            outcome,
            notes,
        }
    }
}

/// An execution of a task reported by its outcome, with the operator's notes
/// ([`Executions::record_execution`]): which task, and how it went, as one value.
#[derive(Debug, Clone)]
pub struct ExecutionReport<'a> {
    pub task: TaskRef<'a>,
    pub outcome: Outcome,
    pub notes: Option<String>,
}

impl ExecutionReport<'_> {
    /// The execution to record, with a new id, of the task's current primitive.
    pub fn execution(&self, primitive_id: Uuid) -> Execution {
        let (id, task, notes) = (Uuid::new_v4(), self.task.task, self.notes.clone());
        Execution::new(id, task, Some(primitive_id), self.outcome, notes)
    }

    /// The audit row's resource and detail of execution `e` as recorded.
    pub fn audited(&self, e: &Execution) -> (String, &'static str) {
        let resource = resources::execution(self.task.patient.id, self.task.task, e.id);
        (resource, self.outcome.as_str())
    }
}

/// What a lookup did not find.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Missing {
    Patient,
    Task,
    Clinic,
    Key,
    Demonstration,
    Activity,
    /// A robot job (an execution or a recording).
    Execution,
    DataDirectory,
    DatabaseFile,
}

impl Missing {
    pub fn as_str(self) -> &'static str {
        match self {
            Missing::Patient => "patient",
            Missing::Task => "task",
            Missing::Clinic => "clinic",
            Missing::Key => "key",
            Missing::Demonstration => "demonstration",
            Missing::Activity => "activity",
            Missing::Execution => "execution",
            Missing::DataDirectory => "data directory",
            Missing::DatabaseFile => "database file",
        }
    }
}

impl std::fmt::Display for Missing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum StorageError {
    /// The thing does not exist, or belongs to another clinic (indistinguishable on purpose).
    #[error("{0} not found")]
    NotFound(Missing),
    #[error("{0}")]
    Conflict(String),
    /// A value the database refuses to store (PostgreSQL's data exceptions, SQLSTATE class
    /// 22: a NUL in text, a number out of range). The service checks its fields first
    /// (`service::fields`), so this only catches what a check missed, as a 422 not a 500.
    #[error("{0}")]
    Invalid(String),
    /// Shutting down, or the database cannot be reached.
    #[error("storage unavailable: {0}")]
    Unavailable(String),
    #[error("storage error: {0}")]
    Internal(String),
}

/// PostgreSQL conditions that are the server's or the network's, not the request's: the
/// client may retry (connection lost or refused, server shutting down or full, a transaction
/// chosen as a serialisation or deadlock victim).
fn retryable_sqlstate(code: &str) -> bool {
    code.starts_with("08")
        || matches!(
            code,
            "57P01" | "57P02" | "57P03" | "53300" | "40001" | "40P01"
        )
}

impl From<sqlx::Error> for StorageError {
    fn from(e: sqlx::Error) -> Self {
        match e {
            sqlx::Error::PoolClosed | sqlx::Error::PoolTimedOut | sqlx::Error::Io(_) => {
                StorageError::Unavailable(e.to_string())
            }
            sqlx::Error::Database(ref d) if d.code().is_some_and(|c| retryable_sqlstate(&c)) => {
                StorageError::Unavailable(e.to_string())
            }
            sqlx::Error::Database(ref d) if d.code().is_some_and(|c| c.starts_with("22")) => {
                StorageError::Invalid(d.message().to_string())
            }
            other => StorageError::Internal(other.to_string()),
        }
    }
}

impl From<sqlx::migrate::MigrateError> for StorageError {
    fn from(e: sqlx::migrate::MigrateError) -> Self {
        StorageError::Internal(format!("migration failed: {e}"))
    }
}

impl From<std::io::Error> for StorageError {
    fn from(e: std::io::Error) -> Self {
        StorageError::Internal(format!("file system: {e}"))
    }
}

pub type Result<T> = std::result::Result<T, StorageError>;

/// A read of patient data to audit ([`Executions::audit_read`]): what was done (`read`,
/// `plan`, ...) to which resource. Named, because as two adjacent strings of an audit row
/// they are easily passed the wrong way round.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AuditedRead<'a> {
    pub action: &'a str,
    pub resource: &'a str,
}

/// Everything the service stores, as one object: the traits by concern below, plus readiness
/// and closing. Every method that changes something also appends the audit row for it;
/// methods that read patient data take the actor so the read is audited. Clinic-scoped
/// methods take the caller's clinic (in a [`PatientRef`] or [`TaskRef`] for what is a
/// patient's, in the parameter struct for some writes): an id from another clinic is
/// `NotFound`. Callers name the concerns they use (`use crate::storage::prelude::*` names
/// them all).
#[async_trait]
pub trait Storage:
    Operators + Patients + Demonstrations + Activities + Executions + RobotJobs + RobotLinks
{
    /// Can the deployment database answer a query?
    async fn ready(&self) -> Result<()>;

    /// Finish writes in flight and close every database.
    async fn close(&self);
}

/// What operators manage: admin keys, clinics, clinic keys, the clinic audit log.
#[async_trait]
pub trait Operators: Send + Sync + 'static {
    async fn admin_key_count(&self) -> Result<u64>;

    /// Insert an admin key unless one with this id exists (bootstrap is idempotent).
    async fn ensure_admin_key(&self, key_id: &str, hash: &[u8], label: &str) -> Result<bool>;

    async fn find_admin_key(&self, key_id: &str) -> Result<Option<StoredKey>>;

    async fn create_clinic(&self, actor: &Actor, name: &str) -> Result<Clinic>;

    async fn list_clinics(&self) -> Result<Vec<Clinic>>;

    async fn clinic_exists(&self, clinic: Uuid) -> Result<bool>;

    async fn create_key(&self, actor: &Actor, clinic: Uuid, key: KeyWrite<'_>)
        -> Result<KeyRecord>;

    async fn list_keys(&self, clinic: Uuid) -> Result<Vec<KeyRecord>>;

    async fn revoke_key(&self, actor: &Actor, clinic: Uuid, key_id: &str) -> Result<()>;

    async fn find_clinic_key(&self, clinic: Uuid, key_id: &str) -> Result<Option<StoredKey>>;

    async fn list_audit(&self, clinic: Uuid, after: i64, limit: u32) -> Result<Vec<AuditEntry>>;
}

/// A clinic's patients, each with a database (or schema rows) of its own: create, list, erase, export.
#[async_trait]
pub trait Patients: Send + Sync + 'static {
    async fn create_patient(&self, actor: &Actor, clinic: Uuid, label: &str) -> Result<Patient>;

    async fn list_patients(&self, clinic: Uuid) -> Result<Vec<Patient>>;

    async fn get_patient(&self, patient: PatientRef) -> Result<Patient>;

    /// Size of the patient's database file in bytes.
    async fn patient_file_bytes(&self, patient: PatientRef) -> Result<u64>;

    /// Erasure: delete the patient's database file and catalog row.
    async fn delete_patient(&self, actor: &Actor, patient: PatientRef) -> Result<()>;

    /// A consistent snapshot of the patient's database file, written to a temporary file
    /// whose path is returned (the caller streams and removes it).
    async fn export_patient(&self, actor: &Actor, patient: PatientRef) -> Result<PathBuf>;
}

/// Demonstrations and the primitives learned from them.
#[async_trait]
pub trait Demonstrations: Send + Sync + 'static {
    /// Store a model as the newest primitive of its task, with its audit row: for an upload,
    /// with the demonstration (raw trials) it was learned from, in one transaction; for a
    /// relearn, only if the demonstration it names is one of the task's
    /// (`NotFound(Missing::Demonstration)` otherwise).
    async fn store_model(&self, actor: &Actor, write: ModelWrite<'_>) -> Result<StoredModel>;

    /// The newest demonstration of a task, with its trials.
    async fn latest_demonstration(&self, task: TaskRef<'_>) -> Result<Demonstration>;

    async fn list_tasks(&self, patient: PatientRef) -> Result<Vec<TaskListing>>;

    /// The current model of a task (served from memory after the first read).
    async fn current_model(&self, task: TaskRef<'_>) -> Result<std::sync::Arc<StoredModel>>;

    /// The newest model of every demonstration of a task, newest first: the lookup table of
    /// demonstrations recorded at several object positions (served from memory after the
    /// first read). `NotFound(Missing::Task)` when the task has none.
    async fn task_models(&self, task: TaskRef<'_>) -> Result<cache::ModelSet>;
}

/// The clinic's own activity definitions.
#[async_trait]
pub trait Activities: Send + Sync + 'static {
    /// Create or replace an activity definition (audited); `true` when it was created.
    async fn put_activity(&self, actor: &Actor, a: ActivityWrite)
        -> Result<(ActivityRecord, bool)>;

    /// One activity definition; `NotFound(Missing::Activity)` if the clinic has none by that name.
    async fn get_activity(&self, clinic: Uuid, name: &str) -> Result<ActivityRecord>;

    async fn list_activities(&self, clinic: Uuid) -> Result<Vec<ActivityRecord>>;
}

/// Audited reads, and executions recorded by their outcome.
#[async_trait]
pub trait Executions: Send + Sync + 'static {
    /// Record that patient data was read (plans, summaries).
    async fn audit_read(&self, actor: &Actor, clinic: Uuid, read: AuditedRead<'_>) -> Result<()>;

    /// Record an execution of the task's current primitive, with its audit row
    /// (`NotFound(Missing::Task)` when the task has no model).
    async fn record_execution(&self, actor: &Actor, e: ExecutionReport<'_>) -> Result<Execution>;

    async fn list_executions(&self, task: TaskRef<'_>) -> Result<Vec<Execution>>;
}

/// Work for a clinic's robots: executions on a named robot and recordings.
#[async_trait]
pub trait RobotJobs: Send + Sync + 'static {
    /// Store a new job (and its audit row).
    async fn create_robot_job(&self, actor: &Actor, clinic: Uuid, job: &RobotJob) -> Result<()>;

    /// A job of the clinic (`NotFound(Missing::Execution)` for any other id).
    async fn get_robot_job(&self, clinic: Uuid, id: Uuid) -> Result<RobotJob>;

    /// The jobs of `robot` not yet over ([`robot_jobs::JobState::is_terminal`]), oldest first.
    async fn robot_work(&self, clinic: Uuid, robot: &str) -> Result<Vec<RobotJob>>;

    /// Applies the update's patch to its job if its check accepts the job as it is (checked
    /// inside the write transaction, so two concurrent reports cannot both pass; a refusal
    /// is a `Conflict`). State changes are audited, progress is not. With a history, the
    /// finished execution is also written to the patient's own database.
    async fn update_robot_job(&self, actor: &Actor, update: JobUpdate<'_>) -> Result<RobotJob>;
}

/// Each robot's FRI link, as its bridge last reported it.
#[async_trait]
pub trait RobotLinks: Send + Sync + 'static {
    /// Replaces robot `robot`'s link report. Telemetry of a device: not audited.
    async fn put_robot_link(&self, clinic: Uuid, robot: &str, link: &StoredLink) -> Result<()>;

    /// The newest report of `robot`'s link, if its bridge ever sent one.
    async fn get_robot_link(&self, clinic: Uuid, robot: &str) -> Result<Option<StoredLink>>;
}

/// Every storage trait, for callers that use several.
pub mod prelude {
    pub use super::{
        Activities, Demonstrations, Executions, Operators, Patients, RobotJobs, RobotLinks, Storage,
    };
}

/// An export snapshot written at `path`, handed out once `audited` has written the export's
/// audit row: without its row the file is removed and the export fails, so no patient's data
/// leaves unaudited.
pub(crate) async fn audited_export(
    path: PathBuf,
    audited: impl std::future::Future<Output = Result<()>>,
) -> Result<PathBuf> {
    if let Err(e) = audited.await {
        let _ = tokio::fs::remove_file(&path).await;
        return Err(e);
    }
    Ok(path)
}

/// RFC 3339 timestamp of now, UTC.
pub fn now() -> String {
    time::OffsetDateTime::now_utc()
        .format(&time::format_description::well_known::Rfc3339)
        .unwrap_or_else(|_| "1970-01-01T00:00:00Z".into())
}
