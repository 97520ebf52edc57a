//! Running statements and decoding their rows, once for both backends: a [`Connection`] of
//! either driver runs a statement with its [`Value`]s bound and hands back its rows, which
//! [`all`] and [`one`] decode with one of [`rows`]' readers. The backends keep only their
//! SQL; statements whose SQL both dialects share (the deployment's admin keys and clinics,
//! the same tables on either) are written here once, the SQL differing only in its
//! placeholders, which [`crate::storage::dialect`] fills in.

use crate::storage::dialect::{self, bind, Dialect};
use crate::storage::rows::{self, StoredRow, Value, ADMIN_KEY_COLUMNS, CLINIC_COLUMNS};
use crate::storage::{Clinic, Missing, Result, StorageError, StoredKey};
use async_trait::async_trait;

/// A connection (or a pool) of one of the backends: what runs a statement. Taken by value,
/// as `sqlx` takes its executors: `&mut` a connection or a transaction, or `&` a pool.
#[async_trait]
pub trait Connection: Send + Sized {
    type Db: Dialect;
    type Row: StoredRow + Send;

    /// Run `sql` with `values` bound in order; the number of rows it changed.
    async fn run(self, sql: &str, values: Vec<Value<'_>>) -> sqlx::Result<u64>;

    /// Every row `sql` returns with `values` bound in order.
    async fn fetch_all(self, sql: &str, values: Vec<Value<'_>>) -> sqlx::Result<Vec<Self::Row>>;

    /// The first row `sql` returns with `values` bound in order, if any.
    async fn fetch_optional(
        self,
        sql: &str,
        values: Vec<Value<'_>>,
    ) -> sqlx::Result<Option<Self::Row>>;
}

/// Both drivers' connections and pools run a statement the same way; only their types differ.
macro_rules! connection {
    ($conn:ty, $db:ty, $row:ty) => {
        #[async_trait]
        impl Connection for $conn {
            type Db = $db;
            type Row = $row;

            async fn run(self, sql: &str, values: Vec<Value<'_>>) -> sqlx::Result<u64> {
                Ok(bind(sqlx::query(sql), values)
                    .execute(self)
                    .await?
                    .rows_affected())
            }

            async fn fetch_all(self, sql: &str, values: Vec<Value<'_>>) -> sqlx::Result<Vec<$row>> {
                bind(sqlx::query(sql), values).fetch_all(self).await
            }

            async fn fetch_optional(
                self,
                sql: &str,
                values: Vec<Value<'_>>,
            ) -> sqlx::Result<Option<$row>> {
                bind(sqlx::query(sql), values).fetch_optional(self).await
            }
        }
    };
}

connection!(
    &mut sqlx::PgConnection,
    sqlx::Postgres,
    sqlx::postgres::PgRow
);
connection!(&sqlx::PgPool, sqlx::Postgres, sqlx::postgres::PgRow);
connection!(
    &mut sqlx::SqliteConnection,
    sqlx::Sqlite,
    sqlx::sqlite::SqliteRow
);
connection!(&sqlx::SqlitePool, sqlx::Sqlite, sqlx::sqlite::SqliteRow);

/// Every row `sql` returns with `values` bound, decoded by `decode` (one of [`rows`]'
/// readers), in the order the statement returns them.
pub async fn all<C: Connection, T>(
    conn: C,
    sql: &str,
    values: Vec<Value<'_>>,
    decode: impl Fn(&C::Row) -> Result<T>,
) -> Result<Vec<T>> {
    conn.fetch_all(sql, values)
        .await?
        .iter()
        .map(decode)
        .collect()
}

/// The row `sql` returns with `values` bound, if there is one, decoded by `decode`.
pub async fn one<C: Connection, T>(
    conn: C,
    sql: &str,
    values: Vec<Value<'_>>,
    decode: impl Fn(&C::Row) -> Result<T>,
) -> Result<Option<T>> {
    conn.fetch_optional(sql, values)
        .await?
        .as_ref()
        .map(decode)
        .transpose()
}

/// Run `sql` with `values` bound in order.
pub async fn execute<C: Connection>(conn: C, sql: &str, values: Vec<Value<'_>>) -> Result<()> {
    conn.run(sql, values).await?;
    Ok(())
}

/// Run `sql`, which changes the one row it names if that row is there (a revocation, an
/// erasure): `NotFound(missing)` if it changed none.
pub async fn change_one<C: Connection>(
    conn: C,
    sql: &str,
    values: Vec<Value<'_>>,
    missing: Missing,
) -> Result<()> {
    match conn.run(sql, values).await? {
        0 => Err(StorageError::NotFound(missing)),
        _ => Ok(()),
    }
}

/// Insert an admin key unless one with its id exists (bootstrap is idempotent, and a copy
/// keeps the target's keys); whether it was inserted.
pub async fn insert_admin_key<C: Connection>(conn: C, key: &StoredKey) -> Result<bool> {
    let insert = dialect::insert::<C::Db>("admin_keys", ADMIN_KEY_COLUMNS);
    let sql = format!("{insert} ON CONFLICT (id) DO NOTHING");
    Ok(conn.run(&sql, rows::admin_key_values(key)).await? == 1)
}

/// How many admin keys are not revoked.
pub async fn admin_key_count<C: Connection>(conn: C) -> Result<u64> {
    let sql = "SELECT COUNT(*) FROM admin_keys WHERE revoked_at IS NULL";
    let n = one(conn, sql, Vec::new(), |r| r.int(0)).await?;
    Ok(n.unwrap_or(0) as u64)
}

pub async fn find_admin_key<C: Connection>(conn: C, id: &str) -> Result<Option<StoredKey>> {
    let param = C::Db::params(1, 1);
    let sql = format!("SELECT {ADMIN_KEY_COLUMNS} FROM admin_keys WHERE id = {param}");
    one(conn, &sql, vec![Value::Text(id.into())], rows::admin_key).await
}

/// Every admin key with its hash, oldest first (for copying a deployment).
pub async fn all_admin_keys<C: Connection>(conn: C) -> Result<Vec<StoredKey>> {
    let sql = format!("SELECT {ADMIN_KEY_COLUMNS} FROM admin_keys ORDER BY created_at, id");
    all(conn, &sql, Vec::new(), rows::admin_key).await
}

/// Insert a new clinic; a clinic of the same name is a `Conflict`.
pub async fn insert_clinic<C: Connection>(conn: C, clinic: &Clinic) -> Result<()> {
    let sql = dialect::insert::<C::Db>("clinics", CLINIC_COLUMNS);
    match conn.run(&sql, rows::clinic_values(clinic)).await {
        Err(sqlx::Error::Database(d)) if d.is_unique_violation() => {
            Err(Clinic::name_taken(&clinic.name))
        }
        other => other.map(|_| ()).map_err(Into::into),
    }
}

/// Every clinic, oldest first (then by name), as operators list them.
pub async fn list_clinics<C: Connection>(conn: C) -> Result<Vec<Clinic>> {
    let sql = format!("SELECT {CLINIC_COLUMNS} FROM clinics ORDER BY created_at, name");
    all(conn, &sql, Vec::new(), rows::clinic).await
}

/// Each row of `heads` read whole by `whole` (an expression of `row` that awaits), in order,
/// one after the other (they share one connection), stopping at the first error: a row that
/// heads rows of other tables, a demonstration its trials or a primitive its subtasks,
/// spaces and dimensions. A macro rather than a function taking an async closure: the
/// compiler cannot show such a function's future `Send` for every lifetime the closure
/// borrows for, and the service's handlers need it to be.
macro_rules! each_whole {
    ($heads:expr, |$row:ident| $whole:expr) => {{
        let heads = $heads;
        let mut out = Vec::with_capacity(heads.len());
        for $row in &heads {
            out.push($whole?);
        }
        Ok(out)
    }};
}

pub(crate) use each_whole;
