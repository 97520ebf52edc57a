//! Clinic key rows, under row-level security (admin keys are the deployment's, the same
//! table on either backend: [`crate::storage::statements`]).

use super::glue::{insert, with_clinic};
use crate::storage::rows::{self, Value, KEY_COLUMNS};
use crate::storage::statements::{all, execute, one};
use crate::storage::{Result, StoredKey};
use sqlx::PgConnection;
use uuid::Uuid;

pub async fn find_clinic(
    conn: &mut PgConnection,
    clinic: Uuid,
    id: &str,
) -> Result<Option<StoredKey>> {
    let sql = format!("SELECT {KEY_COLUMNS} FROM keys WHERE clinic_id = $1 AND id = $2");
    let values = vec![Value::Id(clinic), Value::Text(id.into())];
    one(conn, &sql, values, rows::clinic_key).await
}

pub async fn insert_clinic(conn: &mut PgConnection, clinic: Uuid, key: &StoredKey) -> Result<()> {
    let sql = insert("keys", &format!("clinic_id, {KEY_COLUMNS}"));
    execute(conn, &sql, with_clinic(clinic, rows::key_values(key))).await
}

/// Every key of the clinic with its hash, oldest first.
pub async fn all_clinic(conn: &mut PgConnection, clinic: Uuid) -> Result<Vec<StoredKey>> {
    let sql =
        format!("SELECT {KEY_COLUMNS} FROM keys WHERE clinic_id = $1 ORDER BY created_at, id");
    all(conn, &sql, vec![Value::Id(clinic)], rows::clinic_key).await
}
