//! A SQLite data directory as plain records ([`crate::storage::records`]): read whole, for
//! `dmp-planner migrate`, and a patient's records written into a new patient file, for the
//! PostgreSQL backend's export (the same schema, `migrations/patient`, as every patient file
//! here, so an export reads the same whichever backend made it).
//!
//! The directory is opened read-only and nothing is migrated: copy from a stopped service or
//! from a restored backup, so that what is read is one consistent state.

use super::db::PATIENT;
use super::{activities, audit, keys, patient, robot_jobs};
use crate::storage::records::{ClinicRecords, OperatorRecords, PatientRecords};
use crate::storage::rows::{self, CLINIC_COLUMNS, PATIENT_COLUMNS};
use crate::storage::statements;
use crate::storage::Missing;
use crate::storage::{Clinic, Patient, Result, StorageError};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions};
use std::path::{Path, PathBuf};
use uuid::Uuid;

/// Every patient of a catalog, oldest first, as clinicians list them and copies keep them.
pub(super) async fn patients(catalog: &SqlitePool) -> Result<Vec<Patient>> {
    let sql = format!("SELECT {PATIENT_COLUMNS} FROM patients ORDER BY created_at, id");
    statements::all(catalog, &sql, Vec::new(), rows::patient).await
}

pub(crate) async fn open_read_only(path: &Path) -> Result<SqlitePool> {
    if !path.exists() {
        return Err(StorageError::NotFound(Missing::DatabaseFile));
    }
    let options = SqliteConnectOptions::new().filename(path).read_only(true);
    Ok(SqlitePoolOptions::new()
        .max_connections(1)
        .connect_with(options)
        .await?)
}

/// A data directory opened for reading.
pub struct DataDir {
    root: PathBuf,
    deployment: SqlitePool,
}

impl DataDir {
    pub async fn open(root: &Path) -> Result<DataDir> {
        let deployment =
            open_read_only(&root.join("deployment.db"))
                .await
                .map_err(|e| match e {
                    StorageError::NotFound(_) => StorageError::NotFound(Missing::DataDirectory),
                    other => other,
                })?;
        Ok(DataDir {
            root: root.to_path_buf(),
            deployment,
        })
    }

    fn clinic_dir(&self, clinic: Uuid) -> PathBuf {
        self.root.join("clinics").join(clinic.to_string())
    }

    pub async fn clinics(&self) -> Result<Vec<Clinic>> {
        let sql = format!("SELECT {CLINIC_COLUMNS} FROM clinics ORDER BY created_at, id");
        let found = sqlx::query(&sql).fetch_all(&self.deployment).await?;
        found.iter().map(rows::clinic).collect()
    }

    pub async fn operators(&self) -> Result<OperatorRecords> {
        Ok(OperatorRecords {
            admin_keys: statements::all_admin_keys(&self.deployment).await?,
            audit: audit::whole(&self.deployment).await?,
        })
    }

    /// A clinic's catalog. A clinic created but never used has no catalog file yet: it is
    /// read as empty.
    pub async fn clinic(&self, clinic: &Clinic) -> Result<ClinicRecords> {
        let path = self.clinic_dir(clinic.id).join("catalog.db");
        let mut records = ClinicRecords {
            clinic: clinic.clone(),
            keys: Vec::new(),
            patients: Vec::new(),
            audit: Vec::new(),
            robot_jobs: Vec::new(),
            activities: Vec::new(),
        };
        if !path.exists() {
            return Ok(records);
        }
        let pool = open_read_only(&path).await?;
        let result = async {
            records.keys = keys::all_clinic(&pool).await?;
            records.patients = patients(&pool).await?;
            records.audit = audit::whole(&pool).await?;
            records.robot_jobs = robot_jobs::all(&pool).await?;
            records.activities = activities::all(&pool).await?;
            Ok(())
        }
        .await;
        pool.close().await;
        result.map(|()| records)
    }

    pub async fn patient(&self, clinic: Uuid, patient: Uuid) -> Result<PatientRecords> {
        let path = self
            .clinic_dir(clinic)
            .join("patients")
            .join(format!("{patient}.db"));
        let pool = open_read_only(&path).await.map_err(|e| match e {
            StorageError::NotFound(_) => {
                StorageError::Internal(format!("the database file of patient {patient} is missing"))
            }
            other => other,
        })?;
        let result = async {
            Ok(PatientRecords {
                demonstrations: patient::all_demonstrations(&pool).await?,
                primitives: patient::all_primitives(&pool).await?,
                executions: patient::all_executions(&pool).await?,
            })
        }
        .await;
        pool.close().await;
        result
    }

    pub async fn close(self) {
        self.deployment.close().await;
    }
}

/// Write `records` into a new patient file at `path` (which must not exist), in one
/// transaction, with a rollback journal so the result is one self-contained file.
pub async fn write_patient_file(path: &Path, records: &PatientRecords) -> Result<()> {
    if path.exists() {
        return Err(StorageError::Internal(format!(
            "{} exists already",
            path.display()
        )));
    }
    let options = SqliteConnectOptions::new()
        .filename(path)
        .create_if_missing(true)
        .journal_mode(SqliteJournalMode::Delete)
        .foreign_keys(true);
    // A pool of one (not a bare connection): the migrator and transactions take it by
    // reference, which keeps this future `Send` inside the storage trait's methods.
    let pool = SqlitePoolOptions::new()
        .max_connections(1)
        .connect_with(options)
        .await?;
    let result = fill_patient_file(&pool, records).await;
    pool.close().await;
    if result.is_err() {
        let _ = tokio::fs::remove_file(path).await;
    }
    result
}

async fn fill_patient_file(pool: &SqlitePool, records: &PatientRecords) -> Result<()> {
    PATIENT.run(pool).await?;
    let mut tx = pool.begin().await?;
    for d in &records.demonstrations {
        patient::insert_demonstration(&mut tx, d).await?;
    }
    for p in &records.primitives {
        let s = &p.stored;
        patient::insert_primitive(
            &mut tx,
            s.primitive_id,
            &s.task,
            s.demonstration_id,
            &s.created_at,
            p.seq,
            &s.model,
        )
        .await?;
    }
    for e in &records.executions {
        patient::insert_execution(&mut tx, e).await?;
    }
    tx.commit().await?;
    Ok(())
}
