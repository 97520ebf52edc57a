//! The PostgreSQL side of [`crate::storage::rows`]: ids are `uuid`, flags `boolean`, indices
//! within a model `integer` and other integers `bigint`.

use crate::storage::rows::{StoredRow, Value};
use crate::storage::Result;
use sqlx::postgres::{PgArguments, PgRow, Postgres};
use sqlx::Row;
use uuid::Uuid;

pub type Query<'q> = sqlx::query::Query<'q, Postgres, PgArguments>;

/// Placeholders `$first` .. `$(first + n - 1)`, comma-separated.
pub fn params(first: usize, n: usize) -> String {
    (first..first + n)
        .map(|i| format!("${i}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Bind `values` in order, after what `q` has bound already.
pub fn bind<'q>(q: Query<'q>, values: Vec<Value<'q>>) -> Query<'q> {
    let mut q = q;
    for v in values {
        q = match v {
            Value::Id(u) => q.bind(u),
            Value::OptId(u) => q.bind(u),
            Value::Text(t) => q.bind(t),
            Value::OptText(t) => q.bind(t),
            Value::Int(n) => q.bind(n),
            Value::Small(n) => q.bind(n),
            Value::Real(x) => q.bind(x),
            Value::OptReal(x) => q.bind(x),
            Value::Flag(b) => q.bind(b),
            Value::Bytes(b) => q.bind(b),
            Value::OptBytes(b) => q.bind(b),
        };
    }
    q
}

impl StoredRow for PgRow {
    fn opt_text(&self, i: usize) -> Result<Option<String>> {
        Ok(self.try_get(i)?)
    }
    /// `bigint`, or an `integer` column widened.
    fn opt_int(&self, i: usize) -> Result<Option<i64>> {
        match self.try_get::<Option<i64>, _>(i) {
            Ok(n) => Ok(n),
            Err(_) => Ok(self.try_get::<Option<i32>, _>(i)?.map(i64::from)),
        }
    }
    fn opt_real(&self, i: usize) -> Result<Option<f64>> {
        Ok(self.try_get(i)?)
    }
    fn opt_bytes(&self, i: usize) -> Result<Option<Vec<u8>>> {
        Ok(self.try_get(i)?)
    }
    fn opt_id(&self, i: usize) -> Result<Option<Uuid>> {
        Ok(self.try_get(i)?)
    }
    fn flag(&self, i: usize) -> Result<bool> {
        Ok(self.try_get(i)?)
    }
}
