//! Connecting: the schema migrated by the owning role, then a pool whose connections all run
//! as [`APP_ROLE`], which is checked to own no table and to bypass no policy before the
//! service starts.

use super::PostgresConfig;
use crate::storage::{Result, StorageError};
use sqlx::migrate::Migrator;
use sqlx::postgres::{PgConnectOptions, PgPoolOptions};
use sqlx::{Connection, Executor, PgConnection, PgPool, Row};
use std::time::Duration;

pub static MIGRATOR: Migrator = sqlx::migrate!("./migrations/postgres");

/// The role the service's queries run as (created by the first migration).
pub const APP_ROLE: &str = "dmp_app";

/// Tables holding clinic data: each must have row-level security enabled and forced.
pub const CLINIC_TABLES: [&str; 13] = [
    "keys",
    "patients",
    "audit",
    "demonstrations",
    "trials",
    "primitives",
    "subtasks",
    "spaces",
    "dimensions",
    "executions",
    "robot_jobs",
    "activities",
    "robot_links",
];

/// Apply the migrations as the role that owns (or will own) the tables.
pub async fn migrate(owner: &PgConnectOptions) -> Result<()> {
    let mut conn = PgConnection::connect_with(owner).await?;
    let result = MIGRATOR.run(&mut conn).await;
    let _ = conn.close().await;
    Ok(result?)
}

/// The serving pool: every connection switches to [`APP_ROLE`] before first use.
pub async fn pool(config: &PostgresConfig) -> Result<PgPool> {
    let pool = PgPoolOptions::new()
        .max_connections(config.max_connections.max(1))
        .min_connections(1)
        .acquire_timeout(Duration::from_secs(10))
        .after_connect(|conn, _meta| {
            Box::pin(async move {
                conn.execute(format!("SET ROLE {APP_ROLE}").as_str())
                    .await?;
                Ok(())
            })
        })
        .connect_with(config.connect.clone())
        .await
        .map_err(|e| match e {
            sqlx::Error::Database(d) if d.code().as_deref() == Some("42501") => {
                StorageError::Internal(format!(
                    "the database user cannot SET ROLE {APP_ROLE}: make it a member of {APP_ROLE} ({d})"
                ))
            }
            other => other.into(),
        })?;
    verify_isolation(&pool).await?;
    Ok(pool)
}

/// Refuse to serve unless the policies really bind the serving role: it must not be a
/// superuser, must not bypass row-level security, must own no table (owners can turn
/// policies off), and every clinic table must have security enabled and forced.
pub async fn verify_isolation(pool: &PgPool) -> Result<()> {
    let row = sqlx::query(
        "SELECT current_user::text, r.rolsuper, r.rolbypassrls, \
           (SELECT count(*) FROM pg_tables t WHERE t.schemaname = current_schema() AND t.tableowner = current_user) \
         FROM pg_roles r WHERE r.rolname = current_user",
    )
    .fetch_one(pool)
    .await?;
    let (user, superuser, bypass, owned): (String, bool, bool, i64) =
        (row.get(0), row.get(1), row.get(2), row.get(3));
    if user != APP_ROLE || superuser || bypass || owned > 0 {
        return Err(StorageError::Internal(format!(
            "refusing to serve: queries run as {user} (superuser {superuser}, bypassrls {bypass}, owns {owned} tables); they must run as {APP_ROLE}, which owns nothing"
        )));
    }
    let unprotected: Vec<String> = sqlx::query_scalar(
        "SELECT t.name FROM unnest($1::text[]) AS t(name) \
         LEFT JOIN pg_class c ON c.relname = t.name AND c.relnamespace = current_schema()::regnamespace \
         WHERE NOT COALESCE(c.relrowsecurity AND c.relforcerowsecurity, false)",
    )
    .bind(&CLINIC_TABLES[..])
    .fetch_all(pool)
    .await?;
    if !unprotected.is_empty() {
        return Err(StorageError::Internal(format!(
            "refusing to serve: row-level security is not forced on {unprotected:?} (a table that is missing is listed too: apply the migrations first, `dmp-planner schema`)"
        )));
    }
    Ok(())
}
