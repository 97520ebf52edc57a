//! The `robot_links` table (`migrations/postgres/0005_robot_links.sql`). Every function runs
//! inside a clinic transaction ([`super::tx`]) and names the clinic in its own queries as well.

use super::glue::insert;
use crate::storage::robot_links::StoredLink;
use crate::storage::rows::{self, Value, LINK_COLUMNS};
use crate::storage::statements::{execute, one};
use crate::storage::Result;
use sqlx::PgConnection;
use uuid::Uuid;

/// Replaces `robot`'s report.
pub async fn put(
    conn: &mut PgConnection,
    clinic: Uuid,
    robot: &str,
    link: &StoredLink,
) -> Result<()> {
    let sql = format!(
        "{} ON CONFLICT (clinic_id, robot) DO UPDATE SET {}",
        insert("robot_links", &format!("clinic_id, robot, {LINK_COLUMNS}")),
        rows::set_excluded(LINK_COLUMNS)
    );
    let mut values = vec![Value::Id(clinic), Value::Text(robot.into())];
    values.append(&mut rows::link_values(link));
    execute(conn, &sql, values).await
}

pub async fn get(conn: &mut PgConnection, clinic: Uuid, robot: &str) -> Result<Option<StoredLink>> {
    let sql = format!("SELECT {LINK_COLUMNS} FROM robot_links WHERE clinic_id = $1 AND robot = $2");
    let values = vec![Value::Id(clinic), Value::Text(robot.into())];
    one(conn, &sql, values, rows::link).await
}
