//! The PostgreSQL side of [`crate::storage::dialect`].

use crate::storage::dialect;
use sqlx::Postgres;

pub use crate::storage::dialect::bind;

/// `INSERT INTO table (columns) VALUES ($1, ...)`.
pub fn insert(table: &str, columns: &str) -> String {
    dialect::insert::<Postgres>(table, columns)
}
