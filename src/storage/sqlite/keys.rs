//! Clinic key rows, in each catalog (admin keys are the deployment's, the same table on
//! either backend: [`crate::storage::statements`]).

use super::glue::insert;
use crate::storage::rows::{self, Value, KEY_COLUMNS};
use crate::storage::statements::{all, execute, one};
use crate::storage::{KeyRecord, Result, StoredKey};
use sqlx::{SqliteConnection, SqlitePool};

pub async fn insert_clinic(conn: &mut SqliteConnection, key: &StoredKey) -> Result<()> {
    execute(conn, &insert("keys", KEY_COLUMNS), rows::key_values(key)).await
}

pub async fn find_clinic(pool: &SqlitePool, id: &str) -> Result<Option<StoredKey>> {
    let sql = format!("SELECT {KEY_COLUMNS} FROM keys WHERE id = ?");
    one(pool, &sql, vec![Value::Text(id.into())], rows::clinic_key).await
}

pub async fn list_clinic(pool: &SqlitePool) -> Result<Vec<KeyRecord>> {
    Ok(all_clinic(pool)
        .await?
        .into_iter()
        .map(|k| k.record)
        .collect())
}

/// Every key of a clinic with its hash, oldest first (for copying a clinic).
pub async fn all_clinic(pool: &SqlitePool) -> Result<Vec<StoredKey>> {
    let sql = format!("SELECT {KEY_COLUMNS} FROM keys ORDER BY created_at, id");
    all(pool, &sql, Vec::new(), rows::clinic_key).await
}
