//! Connecting: the schema migrated by the owning role, then a pool whose connections all run
//! as [`APP_ROLE`], which is checked to own no table and to bypass no policy before the
//! service starts.

use super::PostgresConfig;
use crate::storage::{Result, StorageError};
use sqlx::postgres::{PgConnectOptions, PgPoolOptions};
use sqlx::{Connection, Executor, PgConnection, PgPool, Row};
use std::time::Duration;

pub use crate::storage::migrations::POSTGRES as MIGRATOR;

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

/// Why the login role (the user of `--database-url`) must not serve, if it must not. The
/// policies bind `dmp_app`, but a pooled connection is the login's session: a `RESET ROLE` on
/// it (a bug, or an injected statement) would run as the login. So the login itself, and
/// every role it can become, must be no superuser, bypass no row-level security and own
/// neither the schema nor a table of it (an owner can turn the policies off, a schema's
/// owner drop the tables); and it must be able to become [`APP_ROLE`]. Read over `conn`
/// (`session_user` is the login before and after `SET ROLE`).
async fn login_problem(conn: &mut PgConnection) -> Result<Option<String>> {
    let row = sqlx::query(
        "SELECT session_user::text, \
           (SELECT string_agg(r.rolname::text, ', ' ORDER BY r.rolname) FROM pg_roles r \
              WHERE r.rolsuper AND pg_has_role(session_user, r.oid, 'MEMBER')), \
           (SELECT string_agg(r.rolname::text, ', ' ORDER BY r.rolname) FROM pg_roles r \
              WHERE r.rolbypassrls AND pg_has_role(session_user, r.oid, 'MEMBER')), \
           (SELECT string_agg(o.owner, ', ' ORDER BY o.owner) FROM ( \
              SELECT t.tableowner::text AS owner FROM pg_tables t WHERE t.schemaname = current_schema() \
              UNION SELECT n.nspowner::regrole::text FROM pg_namespace n WHERE n.nspname = current_schema()) o \
              WHERE pg_has_role(session_user, o.owner, 'MEMBER')), \
           EXISTS (SELECT 1 FROM pg_roles r WHERE r.rolname = $1 AND pg_has_role(session_user, r.oid, 'MEMBER'))",
    )
    .bind(APP_ROLE)
    .fetch_one(conn)
    .await?;
    let (login, superusers, bypass, owners, member): (
        String,
        Option<String>,
        Option<String>,
        Option<String>,
        bool,
    ) = (row.get(0), row.get(1), row.get(2), row.get(3), row.get(4));
    let fix = format!(
        "apply the migrations as the tables' owner (--database-owner-url, or `dmp-planner schema` and --no-migrate) and serve with a login that is only a member of {APP_ROLE} (README, \"Central hosting\")"
    );
    let problem = if let Some(roles) = superusers {
        Some(format!(
            "the database login {login} is or can become a superuser ({roles}), which row-level security does not bind; {fix}"
        ))
    } else if let Some(roles) = bypass {
        Some(format!(
            "the database login {login} is or can become a role that bypasses row-level security ({roles}); {fix}"
        ))
    } else if let Some(owners) = owners {
        Some(format!(
            "the database login {login} owns the schema or its tables, or can become their owner ({owners}), and an owner can turn row-level security off or drop the tables; {fix}"
        ))
    } else if !member {
        Some(format!(
            "the database login {login} is not a member of {APP_ROLE}: GRANT {APP_ROLE} TO {login} (as the owner or an administrator)"
        ))
    } else {
        None
    };
    Ok(problem)
}

/// Refuse a login role that must not serve ([`login_problem`]), over one connection of its
/// own: before the migrations (so a superuser's URL changes nothing) and before a pool
/// whose every connection would fail to switch role.
pub async fn check_login(options: &PgConnectOptions) -> Result<()> {
    let mut conn = PgConnection::connect_with(options).await?;
    let problem = login_problem(&mut conn).await;
    let _ = conn.close().await;
    match problem? {
        Some(p) => Err(StorageError::Internal(format!("refusing to serve: {p}"))),
        None => Ok(()),
    }
}

/// Refuse to serve unless the policies really bind the serving role: the login must pass
/// [`login_problem`] (checked again now that the migrations ran), the queries must run as
/// [`APP_ROLE`], which must not be a superuser, bypass row-level security or own a table,
/// and every clinic table must have security enabled and forced.
pub async fn verify_isolation(pool: &PgPool) -> Result<()> {
    let mut conn = pool.acquire().await?;
    if let Some(p) = login_problem(&mut conn).await? {
        return Err(StorageError::Internal(format!("refusing to serve: {p}")));
    }
    drop(conn);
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
