//! The `robot_jobs` table of a clinic catalog.

use super::glue::{self, bind};
use crate::storage::robot_jobs::RobotJob;
use crate::storage::rows::{self, JOB_COLUMNS, JOB_UPDATE_COLUMNS};
use crate::storage::Missing;
use crate::storage::{Result, StorageError};
use sqlx::{SqliteConnection, SqlitePool};
use uuid::Uuid;

pub async fn insert(conn: &mut SqliteConnection, j: &RobotJob) -> Result<()> {
    let sql = glue::insert("robot_jobs", JOB_COLUMNS);
    bind(sqlx::query(&sql), rows::job_values(j)?)
        .execute(conn)
        .await?;
    Ok(())
}

pub async fn get(pool: &SqlitePool, id: Uuid) -> Result<RobotJob> {
    get_in(&mut *pool.acquire().await?, id)
        .await?
        .ok_or(StorageError::NotFound(Missing::Execution))
}

/// The job `id`, read on `conn` (inside a write transaction: as it is until the commit).
pub async fn get_in(conn: &mut SqliteConnection, id: Uuid) -> Result<Option<RobotJob>> {
    let row = sqlx::query(&format!(
        "SELECT {JOB_COLUMNS} FROM robot_jobs WHERE id = ?"
    ))
    .bind(id.to_string())
    .fetch_optional(conn)
    .await?;
    row.as_ref().map(rows::job).transpose()
}

/// Jobs of `robot` not yet over, oldest first.
pub async fn active_for(pool: &SqlitePool, robot: &str) -> Result<Vec<RobotJob>> {
    let found = sqlx::query(&format!(
        "SELECT {JOB_COLUMNS} FROM robot_jobs WHERE robot = ? ORDER BY created_at, rowid"
    ))
    .bind(robot)
    .fetch_all(pool)
    .await?;
    let mut out = Vec::new();
    for r in &found {
        let j = rows::job(r)?;
        if !j.state.is_terminal() {
            out.push(j);
        }
    }
    Ok(out)
}

/// Every job of the clinic, in the order they were created (for `dmp-planner migrate`).
pub async fn all(pool: &SqlitePool) -> Result<Vec<RobotJob>> {
    let found = sqlx::query(&format!(
        "SELECT {JOB_COLUMNS} FROM robot_jobs ORDER BY rowid"
    ))
    .fetch_all(pool)
    .await?;
    found.iter().map(rows::job).collect()
}

pub async fn update(conn: &mut SqliteConnection, j: &RobotJob) -> Result<()> {
    let set = JOB_UPDATE_COLUMNS.map(|c| format!("{c} = ?")).join(", ");
    let sql = format!("UPDATE robot_jobs SET {set} WHERE id = ?");
    bind(sqlx::query(&sql), rows::job_update_values(j)?)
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
