//! The `robot_jobs` table of a clinic catalog.

use super::glue;
use crate::storage::robot_jobs::RobotJob;
use crate::storage::rows::{self, Value, JOB_COLUMNS, JOB_UPDATE_COLUMNS};
use crate::storage::statements::{all as all_rows, execute, one};
use crate::storage::Missing;
use crate::storage::{Result, StorageError};
use sqlx::{SqliteConnection, SqlitePool};
use uuid::Uuid;

pub async fn insert(conn: &mut SqliteConnection, j: &RobotJob) -> Result<()> {
    let sql = glue::insert("robot_jobs", JOB_COLUMNS);
    execute(conn, &sql, rows::job_values(j)?).await
}

pub async fn get(pool: &SqlitePool, id: Uuid) -> Result<RobotJob> {
    get_in(&mut *pool.acquire().await?, id)
        .await?
        .ok_or(StorageError::NotFound(Missing::Execution))
}

/// The job `id`, read on `conn` (inside a write transaction: as it is until the commit).
pub async fn get_in(conn: &mut SqliteConnection, id: Uuid) -> Result<Option<RobotJob>> {
    let sql = format!("SELECT {JOB_COLUMNS} FROM robot_jobs WHERE id = ?");
    one(conn, &sql, vec![Value::Id(id)], rows::job).await
}

/// Jobs of `robot` not yet over, oldest first.
pub async fn active_for(pool: &SqlitePool, robot: &str) -> Result<Vec<RobotJob>> {
    let sql =
        format!("SELECT {JOB_COLUMNS} FROM robot_jobs WHERE robot = ? ORDER BY created_at, rowid");
    let mut jobs = all_rows(pool, &sql, vec![Value::Text(robot.into())], rows::job).await?;
    jobs.retain(|j| !j.state.is_terminal());
    Ok(jobs)
}

/// Every job of the clinic, in the order they were created (for `dmp-planner migrate`).
pub async fn all(pool: &SqlitePool) -> Result<Vec<RobotJob>> {
    let sql = format!("SELECT {JOB_COLUMNS} FROM robot_jobs ORDER BY rowid");
    all_rows(pool, &sql, Vec::new(), rows::job).await
}

pub async fn update(conn: &mut SqliteConnection, j: &RobotJob) -> Result<()> {
    let set = JOB_UPDATE_COLUMNS.map(|c| format!("{c} = ?")).join(", ");
    let sql = format!("UPDATE robot_jobs SET {set} WHERE id = ?");
    let mut values = rows::job_update_values(j)?;
    values.push(Value::Id(j.id));
    execute(conn, &sql, values).await
}

pub async fn delete_patient(conn: &mut SqliteConnection, patient: Uuid) -> Result<()> {
    sqlx::query("DELETE FROM robot_jobs WHERE patient_id = ?")
        .bind(patient.to_string())
        .execute(conn)
        .await?;
    Ok(())
}
