//! The clinic's own activity definitions (`migrations/postgres/0003_activities.sql`). Every
//! function runs inside a clinic transaction ([`super::tx`]) and names the clinic as well.

use super::audit::{self, Log};
use super::glue::{self, bind};
use crate::storage::rows::{self, ACTIVITY_COLUMNS};
use crate::storage::{now, ActivityRecord, Actor, Result, StorageError};
use crate::storage::{resources, Missing};
use sqlx::PgConnection;
use uuid::Uuid;

/// Insert a definition as it was, times included (for `dmp-planner migrate`).
pub async fn insert(conn: &mut PgConnection, clinic: Uuid, a: &ActivityRecord) -> Result<()> {
    let sql = glue::insert("activities", &format!("clinic_id, {ACTIVITY_COLUMNS}"));
    bind(sqlx::query(&sql).bind(clinic), rows::activity_values(a))
        .execute(conn)
        .await?;
    Ok(())
}

/// Create or replace `name` with its audit row (in the caller's transaction).
pub async fn put(
    conn: &mut PgConnection,
    clinic: Uuid,
    actor: &Actor,
    name: &str,
    definition: &serde_json::Value,
) -> Result<(ActivityRecord, bool)> {
    let existed: Option<String> = sqlx::query_scalar(
        "SELECT created_at FROM activities WHERE clinic_id = $1 AND name = $2 FOR UPDATE",
    )
    .bind(clinic)
    .bind(name)
    .fetch_optional(&mut *conn)
    .await?;
    let (record, created) = ActivityRecord::written(name, definition, existed, now());
    let sql = format!(
        "{} ON CONFLICT (clinic_id, name) DO UPDATE SET {}",
        glue::insert("activities", &format!("clinic_id, {ACTIVITY_COLUMNS}")),
        rows::set_excluded("definition, updated_at")
    );
    let written = bind(
        sqlx::query(&sql).bind(clinic),
        rows::activity_values(&record),
    )
    .execute(&mut *conn)
    .await;
    match written {
        Err(sqlx::Error::Database(d)) if d.is_foreign_key_violation() => {
            return Err(StorageError::NotFound(Missing::Clinic))
        }
        other => other?,
    };
    let action = if created { "create" } else { "update" };
    let (log, resource) = (Log::Clinic(clinic), resources::activity(name));
    audit::append(conn, log, actor, action, &resource, None).await?;
    Ok((record, created))
}

pub async fn get(conn: &mut PgConnection, clinic: Uuid, name: &str) -> Result<ActivityRecord> {
    let row = sqlx::query(&format!(
        "SELECT {ACTIVITY_COLUMNS} FROM activities WHERE clinic_id = $1 AND name = $2"
    ))
    .bind(clinic)
    .bind(name)
    .fetch_optional(conn)
    .await?
    .ok_or(StorageError::NotFound(Missing::Activity))?;
    rows::activity(&row)
}

pub async fn list(conn: &mut PgConnection, clinic: Uuid) -> Result<Vec<ActivityRecord>> {
    let found = sqlx::query(&format!(
        "SELECT {ACTIVITY_COLUMNS} FROM activities WHERE clinic_id = $1 ORDER BY name"
    ))
    .bind(clinic)
    .fetch_all(conn)
    .await?;
    found.iter().map(rows::activity).collect()
}
