//! The PostgreSQL side of [`crate::storage::dialect`].

use crate::storage::dialect;
use crate::storage::rows::Value;
use sqlx::Postgres;
use uuid::Uuid;

pub use crate::storage::dialect::bind;

/// `INSERT INTO table (columns) VALUES ($1, ...)`.
pub fn insert(table: &str, columns: &str) -> String {
    dialect::insert::<Postgres>(table, columns)
}

/// `values` after the clinic's id: a clinic table's rows begin with the clinic they belong to.
pub fn with_clinic(clinic: Uuid, mut values: Vec<Value<'_>>) -> Vec<Value<'_>> {
    values.insert(0, Value::Id(clinic));
    values
}
