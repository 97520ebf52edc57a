//! The `robot_jobs` table: a clinic's executions on named robots and its recordings
//! (`migrations/postgres/0002_robot_jobs.sql`). Every function runs inside a clinic
//! transaction ([`super::tx`]) and names the clinic in its own queries as well.

use crate::storage::robot_jobs::{marks_from_column, marks_to_column, JobKind, RobotJob};
use crate::storage::{Result, StorageError};
use sqlx::postgres::PgRow;
use sqlx::{PgConnection, Row};
use uuid::Uuid;

const COLUMNS: &str =
    "id, kind, robot, patient_id, task, request, state, stop_requested, progress, \
     tracking_error, tracking_error_max, missed_cycles, krc_missed_answers, reason, detail, \
     demonstration_id, created_at, updated_at, trace, began_at, marks";

fn corrupt(what: &str) -> StorageError {
    StorageError::Internal(format!("the database holds a malformed robot job ({what})"))
}

fn count(v: u64, what: &str) -> Result<i64> {
    i64::try_from(v).map_err(|_| StorageError::Internal(format!("{what} {v} is out of range")))
}

fn from_row(r: &PgRow) -> Result<RobotJob> {
    let kind = match r.get::<&str, _>(1) {
        "execution" => JobKind::Execution,
        "recording" => JobKind::Recording,
        _ => return Err(corrupt("kind")),
    };
    let request: &str = r.get(5);
    Ok(RobotJob {
        id: r.get(0),
        kind,
        robot: r.get(2),
        patient_id: r.get(3),
        task: r.get(4),
        request: serde_json::from_str(request).map_err(|_| corrupt("request"))?,
        state: r.get(6),
        stop_requested: r.get(7),
        progress: r.get(8),
        tracking_error: r.get(9),
        tracking_error_max: r.get(10),
        missed_cycles: r.get::<i64, _>(11).max(0) as u64,
        krc_missed_answers: r.get::<i64, _>(12).max(0) as u64,
        reason: r.get(13),
        detail: r.get(14),
        demonstration_id: r.get(15),
        created_at: r.get(16),
        updated_at: r.get(17),
        trace: r.get(18),
        began_at: r.get(19),
        marks: marks_from_column(r.get(20)).ok_or_else(|| corrupt("marks"))?,
    })
}

/// Insert a job of `clinic`. A patient that is not (or no longer) there is `NotFound`.
pub async fn insert(conn: &mut PgConnection, clinic: Uuid, j: &RobotJob) -> Result<()> {
    let inserted = sqlx::query(&format!(
        "INSERT INTO robot_jobs (clinic_id, {COLUMNS}) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16, $17, $18, $19, $20, $21, $22)"
    ))
    .bind(clinic)
    .bind(j.id)
    .bind(j.kind.as_str())
    .bind(&j.robot)
    .bind(j.patient_id)
    .bind(&j.task)
    .bind(j.request.to_string())
    .bind(&j.state)
    .bind(j.stop_requested)
    .bind(j.progress)
    .bind(j.tracking_error)
    .bind(j.tracking_error_max)
    .bind(count(j.missed_cycles, "missed_cycles")?)
    .bind(count(j.krc_missed_answers, "krc_missed_answers")?)
    .bind(j.reason.as_deref())
    .bind(j.detail.as_deref())
    .bind(j.demonstration_id)
    .bind(&j.created_at)
    .bind(&j.updated_at)
    .bind(j.trace.as_deref())
    .bind(j.began_at.as_deref())
    .bind(marks_to_column(&j.marks))
    .execute(conn)
    .await;
    match inserted {
        Err(sqlx::Error::Database(d)) if d.is_foreign_key_violation() => {
            Err(StorageError::NotFound("patient"))
        }
        Err(sqlx::Error::Database(d)) if d.is_unique_violation() => Err(StorageError::Conflict(
            format!("robot job {} exists already", j.id),
        )),
        other => other.map(|_| ()).map_err(Into::into),
    }
}

/// The job `id` of `clinic`, if there is one; with `for_update`, locked until the
/// transaction ends.
pub async fn get(
    conn: &mut PgConnection,
    clinic: Uuid,
    id: Uuid,
    for_update: bool,
) -> Result<Option<RobotJob>> {
    let lock = if for_update { " FOR UPDATE" } else { "" };
    let row = sqlx::query(&format!(
        "SELECT {COLUMNS} FROM robot_jobs WHERE clinic_id = $1 AND id = $2{lock}"
    ))
    .bind(clinic)
    .bind(id)
    .fetch_optional(conn)
    .await?;
    row.as_ref().map(from_row).transpose()
}

/// The patient a job is for (which never changes), without locking the job.
pub async fn patient_of(conn: &mut PgConnection, clinic: Uuid, id: Uuid) -> Result<Option<Uuid>> {
    Ok(
        sqlx::query_scalar("SELECT patient_id FROM robot_jobs WHERE clinic_id = $1 AND id = $2")
            .bind(clinic)
            .bind(id)
            .fetch_optional(conn)
            .await?,
    )
}

/// Jobs of `robot` whose state is not one of `terminal`, oldest first.
pub async fn active_for(
    conn: &mut PgConnection,
    clinic: Uuid,
    robot: &str,
    terminal: &[&str],
) -> Result<Vec<RobotJob>> {
    let rows = sqlx::query(&format!(
        "SELECT {COLUMNS} FROM robot_jobs \
         WHERE clinic_id = $1 AND robot = $2 AND NOT (state = ANY($3)) ORDER BY created_at, ord"
    ))
    .bind(clinic)
    .bind(robot)
    .bind(terminal)
    .fetch_all(conn)
    .await?;
    rows.iter().map(from_row).collect()
}

/// Every job of the clinic, in the order they were created (for `dmp-planner migrate`).
pub async fn all(conn: &mut PgConnection, clinic: Uuid) -> Result<Vec<RobotJob>> {
    let rows = sqlx::query(&format!(
        "SELECT {COLUMNS} FROM robot_jobs WHERE clinic_id = $1 ORDER BY ord"
    ))
    .bind(clinic)
    .fetch_all(conn)
    .await?;
    rows.iter().map(from_row).collect()
}

/// Write what may change of a job (everything but what the job is).
pub async fn update(conn: &mut PgConnection, clinic: Uuid, j: &RobotJob) -> Result<()> {
    sqlx::query(
        "UPDATE robot_jobs SET state = $1, stop_requested = $2, progress = $3, tracking_error = $4, \
         tracking_error_max = $5, missed_cycles = $6, krc_missed_answers = $7, reason = $8, \
         detail = $9, demonstration_id = $10, updated_at = $11, trace = $12, began_at = $13, \
         marks = $14 WHERE clinic_id = $15 AND id = $16",
    )
    .bind(&j.state)
    .bind(j.stop_requested)
    .bind(j.progress)
    .bind(j.tracking_error)
    .bind(j.tracking_error_max)
    .bind(count(j.missed_cycles, "missed_cycles")?)
    .bind(count(j.krc_missed_answers, "krc_missed_answers")?)
    .bind(j.reason.as_deref())
    .bind(j.detail.as_deref())
    .bind(j.demonstration_id)
    .bind(&j.updated_at)
    .bind(j.trace.as_deref())
    .bind(j.began_at.as_deref())
    .bind(marks_to_column(&j.marks))
    .bind(clinic)
    .bind(j.id)
    .execute(conn)
    .await?;
    Ok(())
}
