//! The SQLite side of [`crate::storage::rows`]: ids are TEXT, flags and every integer
//! INTEGER.

use crate::storage::rows::{corrupt, StoredRow, Value};
use crate::storage::Result;
use sqlx::sqlite::{Sqlite, SqliteArguments, SqliteRow};
use sqlx::Row;
use uuid::Uuid;

pub type Query<'q> = sqlx::query::Query<'q, Sqlite, SqliteArguments<'q>>;

/// `n` placeholders, comma-separated.
pub fn params(n: usize) -> String {
    vec!["?"; n].join(", ")
}

/// Bind `values` in order.
pub fn bind<'q>(q: Query<'q>, values: Vec<Value<'q>>) -> Query<'q> {
    values.into_iter().fold(q, |q, v| match v {
        Value::Id(u) => q.bind(u.to_string()),
        Value::OptId(u) => q.bind(u.map(|u| u.to_string())),
        Value::Text(t) => q.bind(t),
        Value::OptText(t) => q.bind(t),
        Value::Int(n) => q.bind(n),
        Value::Small(n) => q.bind(i64::from(n)),
        Value::Real(x) => q.bind(x),
        Value::OptReal(x) => q.bind(x),
        Value::Flag(b) => q.bind(i64::from(b)),
        Value::Bytes(b) => q.bind(b),
        Value::OptBytes(b) => q.bind(b),
    })
}

impl StoredRow for SqliteRow {
    fn opt_text(&self, i: usize) -> Result<Option<String>> {
        Ok(self.try_get(i)?)
    }
    fn opt_int(&self, i: usize) -> Result<Option<i64>> {
        Ok(self.try_get(i)?)
    }
    fn opt_real(&self, i: usize) -> Result<Option<f64>> {
        Ok(self.try_get(i)?)
    }
    fn opt_bytes(&self, i: usize) -> Result<Option<Vec<u8>>> {
        Ok(self.try_get(i)?)
    }
    fn opt_id(&self, i: usize) -> Result<Option<Uuid>> {
        self.opt_text(i)?
            .map(|s| Uuid::parse_str(&s).map_err(|_| corrupt("id")))
            .transpose()
    }
    fn flag(&self, i: usize) -> Result<bool> {
        Ok(self.int(i)? != 0)
    }
}
