//! The clinic's own activity definitions (`migrations/postgres/0003_activities.sql`). Every
//! function runs inside a clinic transaction ([`super::tx`]) and names the clinic as well.

use super::audit::{self, Log};
use super::glue::{self, with_clinic};
use crate::storage::rows::{self, Value, ACTIVITY_COLUMNS};
use crate::storage::statements::{all, execute, one, Connection};
use crate::storage::Missing;
use crate::storage::{now, ActivityRecord, ActivityWrite, Actor, Result, StorageError};
use sqlx::PgConnection;
use uuid::Uuid;

/// Insert a definition as it was, times included (for `dmp-planner migrate`).
pub async fn insert(conn: &mut PgConnection, clinic: Uuid, a: &ActivityRecord) -> Result<()> {
    let sql = glue::insert("activities", &format!("clinic_id, {ACTIVITY_COLUMNS}"));
    execute(conn, &sql, with_clinic(clinic, rows::activity_values(a))).await
}

/// Create or replace `a.name` with its audit row (in the caller's transaction).
pub async fn put(
    conn: &mut PgConnection,
    actor: &Actor,
    a: &ActivityWrite,
) -> Result<(ActivityRecord, bool)> {
    let clinic = a.clinic;
    let existed: Option<String> = sqlx::query_scalar(
        "SELECT created_at FROM activities WHERE clinic_id = $1 AND name = $2 FOR UPDATE",
    )
    .bind(clinic)
    .bind(&a.name)
    .fetch_optional(&mut *conn)
    .await?;
    let (record, created) = a.written(existed, now());
    let sql = format!(
        "{} ON CONFLICT (clinic_id, name) DO UPDATE SET {}",
        glue::insert("activities", &format!("clinic_id, {ACTIVITY_COLUMNS}")),
        rows::set_excluded("definition, updated_at")
    );
    let values = with_clinic(clinic, rows::activity_values(&record));
    match (&mut *conn).run(&sql, values).await {
        Err(sqlx::Error::Database(d)) if d.is_foreign_key_violation() => {
            return Err(StorageError::NotFound(Missing::Clinic))
        }
        other => other?,
    };
    let (action, resource) = a.audited(created);
    audit::append(conn, Log::Clinic(clinic), actor, action, &resource, None).await?;
    Ok((record, created))
}

pub async fn get(conn: &mut PgConnection, clinic: Uuid, name: &str) -> Result<ActivityRecord> {
    let sql =
        format!("SELECT {ACTIVITY_COLUMNS} FROM activities WHERE clinic_id = $1 AND name = $2");
    let values = vec![Value::Id(clinic), Value::Text(name.into())];
    one(conn, &sql, values, rows::activity)
        .await?
        .ok_or(StorageError::NotFound(Missing::Activity))
}

pub async fn list(conn: &mut PgConnection, clinic: Uuid) -> Result<Vec<ActivityRecord>> {
    let sql =
        format!("SELECT {ACTIVITY_COLUMNS} FROM activities WHERE clinic_id = $1 ORDER BY name");
    all(conn, &sql, vec![Value::Id(clinic)], rows::activity).await
}
