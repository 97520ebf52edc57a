//! The clinic's own activity definitions, in the clinic's catalog.

use super::audit;
use super::db::Db;
use super::glue::{bind, insert};
use crate::storage::rows::{self, ACTIVITY_COLUMNS};
use crate::storage::{now, ActivityRecord, Actor, Result, StorageError};
use crate::storage::{resources, Missing};

/// Create or replace `name` and append its audit row, in one transaction.
pub async fn put(
    catalog: &Db,
    actor: &Actor,
    name: &str,
    definition: &serde_json::Value,
) -> Result<(ActivityRecord, bool)> {
    let mut tx = catalog.begin_write().await?;
    let existed: Option<String> =
        sqlx::query_scalar("SELECT created_at FROM activities WHERE name = ?")
            .bind(name)
            .fetch_optional(&mut *tx.tx)
            .await?;
    let (record, created) = ActivityRecord::written(name, definition, existed, now());
    let sql = format!(
        "{} ON CONFLICT (name) DO UPDATE SET {}",
        insert("activities", ACTIVITY_COLUMNS),
        rows::set_excluded("definition, updated_at")
    );
    bind(sqlx::query(&sql), rows::activity_values(&record))
        .execute(&mut *tx.tx)
        .await?;
    let action = if created { "create" } else { "update" };
    audit::append(&mut tx.tx, actor, action, &resources::activity(name), None).await?;
    tx.commit().await?;
    Ok((record, created))
}

pub async fn get(catalog: &Db, name: &str) -> Result<ActivityRecord> {
    let row = sqlx::query(&format!(
        "SELECT {ACTIVITY_COLUMNS} FROM activities WHERE name = ?"
    ))
    .bind(name)
    .fetch_optional(&catalog.pool)
    .await?
    .ok_or(StorageError::NotFound(Missing::Activity))?;
    rows::activity(&row)
}

/// Every definition of a catalog, by name (for `dmp-planner migrate`, and listed).
pub async fn all(pool: &sqlx::SqlitePool) -> Result<Vec<ActivityRecord>> {
    let found = sqlx::query(&format!(
        "SELECT {ACTIVITY_COLUMNS} FROM activities ORDER BY name"
    ))
    .fetch_all(pool)
    .await?;
    found.iter().map(rows::activity).collect()
}

pub async fn list(catalog: &Db) -> Result<Vec<ActivityRecord>> {
    all(&catalog.pool).await
}
