//! `dmp-planner audit verify`: walk every audit log's hash chain
//! ([`crate::storage::audit_chain`]) and report, per log, that it links from its first row to
//! its head (printed, to compare with a head noted before) or the first row where it does
//! not. Exit status 1 when any log is broken or cannot be read as a chain.
//!
//! SQLite: `--data-dir DIR` (read-only; works on a stopped service's directory or a restored
//! backup). PostgreSQL: `--database-url postgres://...` (the owner's or the service's login;
//! the queries run as `dmp_app`, one clinic at a time, like the service's).

use super::config::postgres_options;
use crate::storage::audit_chain::LogVerdict;
use crate::storage::{postgres, sqlite};
use anyhow::Context;
use sqlx::postgres::PgPoolOptions;
use sqlx::Executor;
use std::path::PathBuf;

#[derive(Debug, Clone, clap::Args)]
pub struct AuditArgs {
    #[command(subcommand)]
    pub command: AuditCommand,
}

#[derive(Debug, Clone, clap::Subcommand)]
pub enum AuditCommand {
    /// Check that no audit row was changed, removed, replaced or slipped in.
    Verify(VerifyArgs),
}

#[derive(Debug, Clone, clap::Args)]
#[group(required = true, multiple = false)]
pub struct VerifyArgs {
    /// The SQLite data directory (the service's --data-dir).
    #[arg(long)]
    pub data_dir: Option<PathBuf>,
    /// A PostgreSQL database instead (postgres://user:password@host:port/db).
    #[arg(long)]
    pub database_url: Option<String>,
}

/// Every log's verdict.
pub async fn verify(args: &VerifyArgs) -> anyhow::Result<Vec<LogVerdict>> {
    if let Some(dir) = &args.data_dir {
        return sqlite::audit::verify_data_dir(dir)
            .await
            .with_context(|| format!("reading the audit logs under {}", dir.display()));
    }
    let url = args
        .database_url
        .as_deref()
        .context("give --data-dir or --database-url")?;
    let pool = PgPoolOptions::new()
        .max_connections(1)
        .after_connect(|conn, _| {
            Box::pin(async move {
                // As the service reads (an owner that is not a member reads as itself).
                let member: bool = sqlx::query_scalar("SELECT pg_has_role($1, 'MEMBER')")
                    .bind(postgres::connect::APP_ROLE)
                    .fetch_one(&mut *conn)
                    .await?;
                if member {
                    conn.execute(format!("SET ROLE {}", postgres::connect::APP_ROLE).as_str())
                        .await?;
                }
                Ok(())
            })
        })
        .connect_with(postgres_options(url, "--database-url")?)
        .await
        .context("connecting to PostgreSQL")?;
    let verdicts = postgres::audit::verify_all(&pool)
        .await
        .context("reading the audit logs");
    pool.close().await;
    verdicts
}

/// Print every verdict; `true` when every log is intact.
pub async fn run(args: AuditArgs) -> anyhow::Result<bool> {
    match args.command {
        AuditCommand::Verify(v) => {
            let verdicts = verify(&v).await?;
            for verdict in &verdicts {
                println!("{verdict}");
            }
            Ok(verdicts.iter().all(LogVerdict::intact))
        }
    }
}
