//! The `robot_links` table of a clinic catalog (`migrations/catalog/0005_robot_links.sql`).

use super::glue::insert;
use crate::storage::robot_links::StoredLink;
use crate::storage::rows::{self, Value, LINK_COLUMNS};
use crate::storage::statements::{execute, one};
use crate::storage::Result;
use sqlx::{SqliteConnection, SqlitePool};

/// Replaces `robot`'s report.
pub async fn put(conn: &mut SqliteConnection, robot: &str, link: &StoredLink) -> Result<()> {
    let sql = format!(
        "{} ON CONFLICT (robot) DO UPDATE SET {}",
        insert("robot_links", &format!("robot, {LINK_COLUMNS}")),
        rows::set_excluded(LINK_COLUMNS)
    );
    let mut values = vec![Value::Text(robot.into())];
    values.append(&mut rows::link_values(link));
    execute(conn, &sql, values).await
}

pub async fn get(pool: &SqlitePool, robot: &str) -> Result<Option<StoredLink>> {
    let sql = format!("SELECT {LINK_COLUMNS} FROM robot_links WHERE robot = ?");
    one(pool, &sql, vec![Value::Text(robot.into())], rows::link).await
}
