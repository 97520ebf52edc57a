//! The SQLite side of [`crate::storage::dialect`].

use crate::storage::dialect;
use sqlx::Sqlite;

/// `INSERT INTO table (columns) VALUES (?, ...)`.
pub fn insert(table: &str, columns: &str) -> String {
    dialect::insert::<Sqlite>(table, columns)
}
