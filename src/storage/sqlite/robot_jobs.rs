//! The `robot_jobs` table of a clinic catalog.

use crate::storage::robot_jobs::{marks_from_column, marks_to_column, JobKind, RobotJob};
use crate::storage::{Result, StorageError};
use sqlx::sqlite::SqliteRow;
use sqlx::{Row, SqliteConnection, SqlitePool};
use uuid::Uuid;

const COLUMNS: &str =
    "id, kind, robot, patient_id, task, request, state, stop_requested, progress, \
     tracking_error, tracking_error_max, missed_cycles, krc_missed_answers, reason, detail, \
     demonstration_id, created_at, updated_at, trace, began_at, marks";

fn corrupt(what: &str) -> StorageError {
    StorageError::Internal(format!("corrupt robot job: {what}"))
}

fn uuid(s: &str) -> Result<Uuid> {
    Uuid::parse_str(s).map_err(|_| corrupt("id"))
}

fn from_row(r: &SqliteRow) -> Result<RobotJob> {
    let kind = match r.get::<&str, _>(1) {
        "execution" => JobKind::Execution,
        "recording" => JobKind::Recording,
        _ => return Err(corrupt("kind")),
    };
    let request: String = r.get(5);
    let demo: Option<String> = r.get(15);
    Ok(RobotJob {
        id: uuid(r.get(0))?,
        kind,
        robot: r.get(2),
        patient_id: uuid(r.get(3))?,
        task: r.get(4),
        request: serde_json::from_str(&request).map_err(|_| corrupt("request"))?,
        state: r.get(6),
        stop_requested: r.get::<i64, _>(7) != 0,
        progress: r.get(8),
        tracking_error: r.get(9),
        tracking_error_max: r.get(10),
        missed_cycles: r.get::<i64, _>(11).max(0) as u64,
        krc_missed_answers: r.get::<i64, _>(12).max(0) as u64,
        reason: r.get(13),
        detail: r.get(14),
        demonstration_id: demo.as_deref().map(uuid).transpose()?,
        created_at: r.get(16),
        updated_at: r.get(17),
        trace: r.get(18),
        began_at: r.get(19),
        marks: marks_from_column(r.get(20)).ok_or_else(|| corrupt("marks"))?,
    })
}

pub async fn insert(conn: &mut SqliteConnection, j: &RobotJob) -> Result<()> {
    sqlx::query(&format!(
        "INSERT INTO robot_jobs ({COLUMNS}) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"
    ))
    .bind(j.id.to_string())
    .bind(j.kind.as_str())
    .bind(&j.robot)
    .bind(j.patient_id.to_string())
    .bind(&j.task)
    .bind(j.request.to_string())
    .bind(&j.state)
    .bind(i64::from(j.stop_requested))
    .bind(j.progress)
    .bind(j.tracking_error)
    .bind(j.tracking_error_max)
    .bind(j.missed_cycles as i64)
    .bind(j.krc_missed_answers as i64)
    .bind(j.reason.as_deref())
    .bind(j.detail.as_deref())
    .bind(j.demonstration_id.map(|d| d.to_string()))
    .bind(&j.created_at)
    .bind(&j.updated_at)
    .bind(j.trace.as_deref())
    .bind(j.began_at.as_deref())
    .bind(marks_to_column(&j.marks))
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn get(pool: &SqlitePool, id: Uuid) -> Result<RobotJob> {
    let row = sqlx::query(&format!("SELECT {COLUMNS} FROM robot_jobs WHERE id = ?"))
        .bind(id.to_string())
        .fetch_optional(pool)
        .await?
        .ok_or(StorageError::NotFound("execution"))?;
    from_row(&row)
}

pub async fn get_in(conn: &mut SqliteConnection, id: Uuid) -> Result<Option<RobotJob>> {
    let row = sqlx::query(&format!("SELECT {COLUMNS} FROM robot_jobs WHERE id = ?"))
        .bind(id.to_string())
        .fetch_optional(conn)
        .await?;
    row.as_ref().map(from_row).transpose()
}

/// Jobs of `robot` whose state is not one of `terminal`, oldest first.
pub async fn active_for(
    pool: &SqlitePool,
    robot: &str,
    terminal: &[&str],
) -> Result<Vec<RobotJob>> {
    let rows = sqlx::query(&format!(
        "SELECT {COLUMNS} FROM robot_jobs WHERE robot = ? ORDER BY created_at, rowid"
    ))
    .bind(robot)
    .fetch_all(pool)
    .await?;
    let mut out = Vec::new();
    for r in &rows {
        let j = from_row(r)?;
        if !terminal.contains(&j.state.as_str()) {
            out.push(j);
        }
    }
    Ok(out)
}

/// Every job of the clinic, in the order they were created (for `dmp-planner migrate`).
pub async fn all(pool: &SqlitePool) -> Result<Vec<RobotJob>> {
    let rows = sqlx::query(&format!("SELECT {COLUMNS} FROM robot_jobs ORDER BY rowid"))
        .fetch_all(pool)
        .await?;
    rows.iter().map(from_row).collect()
}

pub async fn update(conn: &mut SqliteConnection, j: &RobotJob) -> Result<()> {
    sqlx::query(
        "UPDATE robot_jobs SET state = ?, stop_requested = ?, progress = ?, tracking_error = ?, \
         tracking_error_max = ?, missed_cycles = ?, krc_missed_answers = ?, reason = ?, detail = ?, \
         demonstration_id = ?, updated_at = ?, trace = ?, began_at = ?, marks = ? WHERE id = ?",
    )
    .bind(&j.state)
    .bind(i64::from(j.stop_requested))
    .bind(j.progress)
    .bind(j.tracking_error)
    .bind(j.tracking_error_max)
    .bind(j.missed_cycles as i64)
    .bind(j.krc_missed_answers as i64)
    .bind(j.reason.as_deref())
    .bind(j.detail.as_deref())
    .bind(j.demonstration_id.map(|d| d.to_string()))
    .bind(&j.updated_at)
    .bind(j.trace.as_deref())
    .bind(j.began_at.as_deref())
    .bind(marks_to_column(&j.marks))
    .bind(j.id.to_string())
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn delete_patient(conn: &mut SqliteConnection, patient: Uuid) -> Result<()> {
    sqlx::query("DELETE FROM robot_jobs WHERE patient_id = ?")
        .bind(patient.to_string())
        .execute(conn)
        .await?;
    Ok(())
}
