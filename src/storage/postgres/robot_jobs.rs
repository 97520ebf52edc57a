//! The `robot_jobs` table: a clinic's executions on named robots and its recordings
//! (`migrations/postgres/0002_robot_jobs.sql`). Every function runs inside a clinic
//! transaction ([`super::tx`]) and names the clinic in its own queries as well.

use super::glue::{self, with_clinic};
use crate::storage::robot_jobs::{JobState, RobotJob};
use crate::storage::rows::{self, Value, JOB_COLUMNS, JOB_UPDATE_COLUMNS};
use crate::storage::statements::{all as all_rows, execute, one, Connection};
use crate::storage::Missing;
use crate::storage::{Result, StorageError};
use sqlx::PgConnection;
use uuid::Uuid;

/// Insert a job of `clinic`. A patient that is not (or no longer) there is `NotFound`.
pub async fn insert(conn: &mut PgConnection, clinic: Uuid, j: &RobotJob) -> Result<()> {
    let sql = glue::insert("robot_jobs", &format!("clinic_id, {JOB_COLUMNS}"));
    match conn
        .run(&sql, with_clinic(clinic, rows::job_values(j)?))
        .await
    {
        Err(sqlx::Error::Database(d)) if d.is_foreign_key_violation() => {
            Err(StorageError::NotFound(Missing::Patient))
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
    let sql =
        format!("SELECT {JOB_COLUMNS} FROM robot_jobs WHERE clinic_id = $1 AND id = $2{lock}");
    one(
        conn,
        &sql,
        vec![Value::Id(clinic), Value::Id(id)],
        rows::job,
    )
    .await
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

/// Jobs of `robot` not yet over, oldest first.
pub async fn active_for(
    conn: &mut PgConnection,
    clinic: Uuid,
    robot: &str,
) -> Result<Vec<RobotJob>> {
    let terminal: Vec<&str> = JobState::ALL
        .into_iter()
        .filter(|s| s.is_terminal())
        .map(JobState::as_str)
        .collect();
    let found = sqlx::query(&format!(
        "SELECT {JOB_COLUMNS} FROM robot_jobs \
         WHERE clinic_id = $1 AND robot = $2 AND NOT (state = ANY($3)) ORDER BY created_at, ord"
    ))
    .bind(clinic)
    .bind(robot)
    .bind(&terminal)
    .fetch_all(conn)
    .await?;
    found.iter().map(rows::job).collect()
}

/// Every job of the clinic, in the order they were created (for `dmp-planner migrate`).
pub async fn all(conn: &mut PgConnection, clinic: Uuid) -> Result<Vec<RobotJob>> {
    let sql = format!("SELECT {JOB_COLUMNS} FROM robot_jobs WHERE clinic_id = $1 ORDER BY ord");
    all_rows(conn, &sql, vec![Value::Id(clinic)], rows::job).await
}

/// Write what may change of a job (everything but what the job is).
pub async fn update(conn: &mut PgConnection, clinic: Uuid, j: &RobotJob) -> Result<()> {
    let set = JOB_UPDATE_COLUMNS
        .iter()
        .enumerate()
        .map(|(i, c)| format!("{c} = ${}", i + 1))
        .collect::<Vec<_>>()
        .join(", ");
    let n = JOB_UPDATE_COLUMNS.len();
    let sql = format!(
        "UPDATE robot_jobs SET {set} WHERE clinic_id = ${} AND id = ${}",
        n + 1,
        n + 2
    );
    let mut values = rows::job_update_values(j)?;
    values.extend([Value::Id(clinic), Value::Id(j.id)]);
    execute(conn, &sql, values).await
}
