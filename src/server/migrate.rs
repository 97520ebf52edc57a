//! `dmp-planner migrate --from DIR --to postgres://...`: move clinics from a SQLite data
//! directory into a PostgreSQL database (see [`crate::storage::migrate`] for what is copied
//! and how it is checked).

use super::config::postgres_options;
use crate::storage::migrate::{copy, Report, Selection};
use crate::storage::postgres::{Migrations, PostgresConfig, PostgresStorage};
use crate::storage::sqlite::records::DataDir;
use crate::storage::Storage;
use anyhow::Context;
use std::path::PathBuf;
use uuid::Uuid;

#[derive(Debug, Clone, clap::Args)]
pub struct MigrateArgs {
    /// The SQLite data directory to copy from (of a stopped service, or a restored backup).
    #[arg(long)]
    pub from: PathBuf,
    /// The PostgreSQL database to copy into; its user must be `dmp_app` or a member of it.
    #[arg(long, env = "DMP_DATABASE_URL", hide_env_values = true)]
    pub to: String,
    /// The role owning the tables, to apply the migrations with (without it the schema must
    /// be current: `dmp-planner schema`).
    #[arg(long, env = "DMP_DATABASE_OWNER_URL", hide_env_values = true)]
    pub owner_url: Option<String>,
    /// Copy only this clinic (repeat for several; default: every clinic).
    #[arg(long = "clinic")]
    pub clinics: Vec<Uuid>,
    /// Also copy the admin keys and the operators' audit log (a whole deployment moving).
    #[arg(long)]
    pub operators: bool,
}

pub async fn migrate(args: MigrateArgs) -> anyhow::Result<Report> {
    let source = DataDir::open(&args.from)
        .await
        .with_context(|| format!("opening the data directory {}", args.from.display()))?;
    let target = PostgresStorage::open(PostgresConfig {
        connect: postgres_options(&args.to, "--to")?,
        migrations: match &args.owner_url {
            Some(u) => Migrations::Owner(Box::new(postgres_options(u, "--owner-url")?)),
            None => Migrations::Skip,
        },
        max_connections: 2,
        export_dir: std::env::temp_dir(),
    })
    .await
    .context("opening the PostgreSQL database")?;
    let selection = Selection {
        clinics: (!args.clinics.is_empty()).then(|| args.clinics.clone()),
        operators: args.operators,
    };
    let result = copy(&source, &target, &selection, |c| {
        eprintln!(
            "copied and verified clinic {} ({:?}): {} keys, {} patients",
            c.clinic.id,
            c.clinic.name,
            c.keys.len(),
            c.patients.len()
        );
    })
    .await;
    target.close().await;
    source.close().await;
    Ok(result?)
}
