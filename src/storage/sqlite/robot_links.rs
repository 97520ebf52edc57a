//! The `robot_links` table of a clinic catalog (`migrations/catalog/0005_robot_links.sql`).

use crate::storage::robot_links::StoredLink;
use crate::storage::rows::{self, LINK_COLUMNS};
use crate::storage::Result;
use sqlx::{SqliteConnection, SqlitePool};

/// Replaces `robot`'s report.
pub async fn put(conn: &mut SqliteConnection, robot: &str, link: &StoredLink) -> Result<()> {
    sqlx::query(
        "INSERT INTO robot_links (robot, report, reported_at) VALUES (?, ?, ?) \
         ON CONFLICT (robot) DO UPDATE SET report = excluded.report, \
         reported_at = excluded.reported_at",
    )
    .bind(robot)
    .bind(&link.report)
    .bind(&link.reported_at)
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn get(pool: &SqlitePool, robot: &str) -> Result<Option<StoredLink>> {
    let sql = format!("SELECT {LINK_COLUMNS} FROM robot_links WHERE robot = ?");
    let row = sqlx::query(&sql).bind(robot).fetch_optional(pool).await?;
    row.as_ref().map(rows::link).transpose()
}
