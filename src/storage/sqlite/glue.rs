//! The SQLite side of [`crate::storage::dialect`].

use crate::storage::dialect;
use sqlx::Sqlite;

pub use crate::storage::dialect::bind;

/// `INSERT INTO table (columns) VALUES (?, ...)`.
pub fn insert(table: &str, columns: &str) -> String {
    dialect::insert::<Sqlite>(table, columns)
}
