//! The clinic's own activity definitions, in the clinic's catalog.

use super::audit;
use super::db::Db;
use super::glue::insert;
use crate::storage::rows::{self, Value, ACTIVITY_COLUMNS};
use crate::storage::statements::{all as all_rows, execute, one};
use crate::storage::Missing;
use crate::storage::{now, ActivityRecord, ActivityWrite, Actor, Result, StorageError};

/// Create or replace `a.name` and append its audit row, in one transaction.
pub async fn put(catalog: &Db, actor: &Actor, a: &ActivityWrite) -> Result<(ActivityRecord, bool)> {
    let mut tx = catalog.begin_write().await?;
    let existed: Option<String> =
        sqlx::query_scalar("SELECT created_at FROM activities WHERE name = ?")
            .bind(&a.name)
            .fetch_optional(&mut *tx.tx)
            .await?;
    let (record, created) = a.written(existed, now());
    let sql = format!(
        "{} ON CONFLICT (name) DO UPDATE SET {}",
        insert("activities", ACTIVITY_COLUMNS),
        rows::set_excluded("definition, updated_at")
    );
    execute(&mut *tx.tx, &sql, rows::activity_values(&record)).await?;
    let (action, resource) = a.audited(created);
    audit::append(&mut tx.tx, actor, action, &resource, None).await?;
    tx.commit().await?;
    Ok((record, created))
}

pub async fn get(catalog: &Db, name: &str) -> Result<ActivityRecord> {
    let sql = format!("SELECT {ACTIVITY_COLUMNS} FROM activities WHERE name = ?");
    one(
        &catalog.pool,
        &sql,
        vec![Value::Text(name.into())],
        rows::activity,
    )
    .await?
    .ok_or(StorageError::NotFound(Missing::Activity))
}

/// Every definition of a catalog, by name (for `dmp-planner migrate`, and listed).
pub async fn all(pool: &sqlx::SqlitePool) -> Result<Vec<ActivityRecord>> {
    let sql = format!("SELECT {ACTIVITY_COLUMNS} FROM activities ORDER BY name");
    all_rows(pool, &sql, Vec::new(), rows::activity).await
}

pub async fn list(catalog: &Db) -> Result<Vec<ActivityRecord>> {
    all(&catalog.pool).await
}
