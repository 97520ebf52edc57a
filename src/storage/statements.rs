//! Statements whose SQL both dialects share, written once and run on either backend's
//! connection ([`Connection`]): the SQL differs only in its placeholders, which
//! [`crate::storage::dialect`] fills in.

use crate::storage::dialect::{self, bind, Dialect};
use crate::storage::rows::{self, Value, ADMIN_KEY_COLUMNS};
use crate::storage::{Result, StoredKey};
use async_trait::async_trait;

/// A connection of one of the backends.
#[async_trait]
pub trait Connection: Send {
    type Db: Dialect;

    /// Run `sql` with `values` bound in order; the number of rows it changed.
    async fn run(&mut self, sql: &str, values: Vec<Value<'_>>) -> Result<u64>;
}

/// Both drivers' connections run a statement the same way; only their types differ.
macro_rules! connection {
    ($conn:ty, $db:ty) => {
        #[async_trait]
        impl Connection for $conn {
            type Db = $db;
            async fn run(&mut self, sql: &str, values: Vec<Value<'_>>) -> Result<u64> {
                Ok(bind(sqlx::query(sql), values)
                    .execute(self)
                    .await?
                    .rows_affected())
            }
        }
    };
}

connection!(sqlx::PgConnection, sqlx::Postgres);
connection!(sqlx::SqliteConnection, sqlx::Sqlite);

/// Insert an admin key unless one with its id exists (bootstrap is idempotent, and a copy
/// keeps the target's keys); whether it was inserted.
pub async fn insert_admin_key<C: Connection>(conn: &mut C, key: &StoredKey) -> Result<bool> {
    let insert = dialect::insert::<C::Db>("admin_keys", ADMIN_KEY_COLUMNS);
    let sql = format!("{insert} ON CONFLICT (id) DO NOTHING");
    Ok(conn.run(&sql, rows::admin_key_values(key)).await? == 1)
}
