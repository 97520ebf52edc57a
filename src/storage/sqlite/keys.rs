//! Key rows (admin keys in the deployment database, clinic keys in each catalog).

use super::glue::{bind, insert};
use crate::storage::rows::{self, ADMIN_KEY_COLUMNS, KEY_COLUMNS};
use crate::storage::{KeyRecord, Result, StoredKey};
use sqlx::{SqliteConnection, SqlitePool};

pub async fn insert_clinic(conn: &mut SqliteConnection, key: &StoredKey) -> Result<()> {
    let sql = insert("keys", KEY_COLUMNS);
    bind(sqlx::query(&sql), rows::key_values(key))
        .execute(conn)
        .await?;
    Ok(())
}

pub async fn find_admin(pool: &SqlitePool, id: &str) -> Result<Option<StoredKey>> {
    let sql = format!("SELECT {ADMIN_KEY_COLUMNS} FROM admin_keys WHERE id = ?");
    let row = sqlx::query(&sql).bind(id).fetch_optional(pool).await?;
    row.as_ref().map(rows::admin_key).transpose()
}

pub async fn find_clinic(pool: &SqlitePool, id: &str) -> Result<Option<StoredKey>> {
    let sql = format!("SELECT {KEY_COLUMNS} FROM keys WHERE id = ?");
    let row = sqlx::query(&sql).bind(id).fetch_optional(pool).await?;
    row.as_ref().map(rows::clinic_key).transpose()
}

pub async fn list_clinic(pool: &SqlitePool) -> Result<Vec<KeyRecord>> {
    Ok(all_clinic(pool)
        .await?
        .into_iter()
        .map(|k| k.record)
        .collect())
}

/// Every admin key with its hash, oldest first (for copying a deployment).
pub async fn all_admin(pool: &SqlitePool) -> Result<Vec<StoredKey>> {
    let sql = format!("SELECT {ADMIN_KEY_COLUMNS} FROM admin_keys ORDER BY created_at, id");
    let found = sqlx::query(&sql).fetch_all(pool).await?;
    found.iter().map(rows::admin_key).collect()
}

/// Every key of a clinic with its hash, oldest first (for copying a clinic).
pub async fn all_clinic(pool: &SqlitePool) -> Result<Vec<StoredKey>> {
    let sql = format!("SELECT {KEY_COLUMNS} FROM keys ORDER BY created_at, id");
    let found = sqlx::query(&sql).fetch_all(pool).await?;
    found.iter().map(rows::clinic_key).collect()
}
