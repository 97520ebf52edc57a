//! Whole clinics and patients as plain records ([`crate::storage::records`]), read from and
//! written to the database with their ids, times and order as they are: the target side of
//! `dmp-planner migrate`, and the source of the per-patient export. Each function runs in the
//! caller's transaction (a clinic transaction for clinic data, [`super::tx`]).

use super::activities;
use super::audit::{self, Event, Log};
use super::glue::{bind, insert};
use super::keys;
use super::patient::{self, PrimitiveHead};
use super::robot_jobs;
use crate::storage::records::{ClinicRecords, OperatorRecords, PatientRecords};
use crate::storage::rows::{self, Value, CLINIC_COLUMNS, PATIENT_COLUMNS};
use crate::storage::statements::{self, insert_admin_key};
use crate::storage::{Actor, AuditEntry, Patient, Result, Role, StorageError};
use crate::storage::{Missing, PatientRef};
use sqlx::PgConnection;
use uuid::Uuid;

/// Append audit rows as they were (their `seq` is the target's own: a new number, same order).
async fn append_all(conn: &mut PgConnection, log: Log, entries: &[AuditEntry]) -> Result<()> {
    for e in entries {
        let actor = Actor {
            key_id: e.actor.clone(),
            role: Role::parse(&e.role).ok_or_else(|| {
                StorageError::Internal(format!("audit row {} names no known role", e.seq))
            })?,
            request_id: e.request_id.clone(),
        };
        let event = Event {
            at: &e.at,
            actor: &actor,
            action: &e.action,
            resource: &e.resource,
            detail: e.detail.as_deref(),
        };
        audit::append_event(conn, log, &event).await?;
    }
    Ok(())
}

pub async fn read_operators(conn: &mut PgConnection) -> Result<OperatorRecords> {
    Ok(OperatorRecords {
        admin_keys: statements::all_admin_keys(&mut *conn).await?,
        audit: audit::whole(conn, Log::Operators).await?,
    })
}

/// Admin keys already present are kept as they are; the audit rows are appended.
pub async fn write_operators(conn: &mut PgConnection, records: &OperatorRecords) -> Result<()> {
    for k in &records.admin_keys {
        insert_admin_key(&mut *conn, k).await?;
    }
    append_all(conn, Log::Operators, &records.audit).await
}

/// Every patient of the clinic, oldest first, as clinicians list them and copies keep them.
pub async fn patients(conn: &mut PgConnection, clinic: Uuid) -> Result<Vec<Patient>> {
    let sql = format!(
        "SELECT {PATIENT_COLUMNS} FROM patients WHERE clinic_id = $1 ORDER BY created_at, id"
    );
    statements::all(conn, &sql, vec![Value::Id(clinic)], rows::patient).await
}

/// A clinic with its keys, patients and audit log (in a transaction of that clinic).
pub async fn read_clinic(conn: &mut PgConnection, clinic: Uuid) -> Result<ClinicRecords> {
    let sql = format!("SELECT {CLINIC_COLUMNS} FROM clinics WHERE id = $1");
    let row = sqlx::query(&sql)
        .bind(clinic)
        .fetch_optional(&mut *conn)
        .await?
        .ok_or(StorageError::NotFound(Missing::Clinic))?;
    Ok(ClinicRecords {
        clinic: rows::clinic(&row)?,
        patients: patients(conn, clinic).await?,
        keys: keys::all_clinic(conn, clinic).await?,
        audit: audit::whole(conn, Log::Clinic(clinic)).await?,
        robot_jobs: robot_jobs::all(conn, clinic).await?,
        activities: activities::list(conn, clinic).await?,
    })
}

/// Create the clinic with everything in `records` (its robot jobs included) but its
/// patients' own rows (in a transaction of that clinic). A clinic with the same id or name
/// is a conflict.
pub async fn write_clinic(conn: &mut PgConnection, records: &ClinicRecords) -> Result<()> {
    let c = &records.clinic;
    let sql = insert("clinics", CLINIC_COLUMNS);
    let inserted = bind(sqlx::query(&sql), rows::clinic_values(c))
        .execute(&mut *conn)
        .await;
    match inserted {
        Err(sqlx::Error::Database(d)) if d.is_unique_violation() => {
            return Err(StorageError::Conflict(format!(
                "the target already has clinic {} or a clinic named {:?}",
                c.id, c.name
            )))
        }
        other => other?,
    };
    for k in &records.keys {
        keys::insert_clinic(conn, c.id, k).await?;
    }
    let sql = insert("patients", &format!("clinic_id, {PATIENT_COLUMNS}"));
    for p in &records.patients {
        bind(sqlx::query(&sql).bind(c.id), rows::patient_values(p))
            .execute(&mut *conn)
            .await?;
    }
    for j in &records.robot_jobs {
        robot_jobs::insert(conn, c.id, j).await?;
    }
    for a in &records.activities {
        activities::insert(conn, c.id, a).await?;
    }
    append_all(conn, Log::Clinic(c.id), &records.audit).await
}

pub async fn read_patient(conn: &mut PgConnection, s: PatientRef) -> Result<PatientRecords> {
    Ok(PatientRecords {
        demonstrations: patient::all_demonstrations(conn, s).await?,
        primitives: patient::all_primitives(conn, s).await?,
        executions: patient::all_executions(conn, s).await?,
    })
}

/// Write a patient's rows (the patient itself comes with [`write_clinic`]).
pub async fn write_patient(
    conn: &mut PgConnection,
    s: PatientRef,
    records: &PatientRecords,
) -> Result<()> {
    for d in &records.demonstrations {
        patient::insert_demonstration(conn, s, d).await?;
    }
    for p in &records.primitives {
        let st = &p.stored;
        let head = PrimitiveHead {
            id: st.primitive_id,
            task: &st.task,
            demonstration: st.demonstration_id,
            created_at: &st.created_at,
            seq: p.seq,
        };
        patient::insert_primitive(conn, s, &head, &st.model).await?;
    }
    for e in &records.executions {
        patient::insert_execution(conn, s, e).await?;
    }
    Ok(())
}
