//! Key rows: admin keys (deployment) and clinic keys (under row-level security).

use super::glue::{bind, insert};
use crate::storage::rows::{self, ADMIN_KEY_COLUMNS, KEY_COLUMNS};
use crate::storage::{Result, StoredKey};
use sqlx::PgConnection;
use uuid::Uuid;

pub async fn find_admin(conn: &mut PgConnection, id: &str) -> Result<Option<StoredKey>> {
    let sql = format!("SELECT {ADMIN_KEY_COLUMNS} FROM admin_keys WHERE id = $1");
    let row = sqlx::query(&sql).bind(id).fetch_optional(conn).await?;
    row.as_ref().map(rows::admin_key).transpose()
}

pub async fn all_admin(conn: &mut PgConnection) -> Result<Vec<StoredKey>> {
    let sql = format!("SELECT {ADMIN_KEY_COLUMNS} FROM admin_keys ORDER BY created_at, id");
    let found = sqlx::query(&sql).fetch_all(conn).await?;
    found.iter().map(rows::admin_key).collect()
}

pub async fn find_clinic(
    conn: &mut PgConnection,
    clinic: Uuid,
    id: &str,
) -> Result<Option<StoredKey>> {
    let sql = format!("SELECT {KEY_COLUMNS} FROM keys WHERE clinic_id = $1 AND id = $2");
    let row = sqlx::query(&sql)
        .bind(clinic)
        .bind(id)
        .fetch_optional(conn)
        .await?;
    row.as_ref().map(rows::clinic_key).transpose()
}

pub async fn insert_clinic(conn: &mut PgConnection, clinic: Uuid, key: &StoredKey) -> Result<()> {
    let sql = insert("keys", &format!("clinic_id, {KEY_COLUMNS}"));
    bind(sqlx::query(&sql).bind(clinic), rows::key_values(key))
        .execute(conn)
        .await?;
    Ok(())
}

/// Every key of the clinic with its hash, oldest first.
pub async fn all_clinic(conn: &mut PgConnection, clinic: Uuid) -> Result<Vec<StoredKey>> {
    let sql =
        format!("SELECT {KEY_COLUMNS} FROM keys WHERE clinic_id = $1 ORDER BY created_at, id");
    let found = sqlx::query(&sql).bind(clinic).fetch_all(conn).await?;
    found.iter().map(rows::clinic_key).collect()
}
