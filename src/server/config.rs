//! `dmp-planner serve`: configuration by flags and environment, the choice of backend, the
//! admin key bootstrap, logging, signals.
//!
//! Backend: SQLite files under `--data-dir` unless `--database-url postgres://...` is given
//! (see [`DatabaseArgs`]).
//!
//! Admin key: `--admin-key` / `DMP_ADMIN_KEY`, or `--admin-key-file` / `DMP_ADMIN_KEY_FILE`,
//! is stored (hashed) on start; it is added to any stored before, so rotating means starting
//! with a new one. With neither, and no admin key stored yet, one is generated, printed once
//! on standard error, and stored hashed: it cannot be shown again.

use crate::http::auth::{admin_key_from, new_admin_key};
use crate::service::{AppState, CostLimits, ServiceConfig};
use crate::storage::postgres::{Migrations, PostgresConfig, PostgresStorage};
use crate::storage::sqlite::{SqliteConfig, SqliteStorage};
use crate::storage::Storage;
use anyhow::Context;
use sqlx::postgres::PgConnectOptions;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::str::FromStr;
use std::sync::Arc;

/// Where the data live when they are not SQLite files under `--data-dir`.
#[derive(Debug, Clone, clap::Args)]
pub struct DatabaseArgs {
    /// A PostgreSQL database (`postgres://user:password@host:port/db`) instead of the SQLite
    /// files under --data-dir. Its user must be `dmp_app` or a member of it (see the README).
    #[arg(long, env = "DMP_DATABASE_URL", hide_env_values = true)]
    pub database_url: Option<String>,
    /// The role owning the PostgreSQL tables, to apply the migrations with on start; without
    /// it nothing is migrated (`dmp-planner schema` does it). Never the --database-url user:
    /// a login that owns the tables, or is a superuser, is refused.
    #[arg(
        long,
        env = "DMP_DATABASE_OWNER_URL",
        hide_env_values = true,
        requires = "database_url"
    )]
    pub database_owner_url: Option<String>,
    /// Do not apply the PostgreSQL migrations on start (`dmp-planner schema` did); the same
    /// as giving no --database-owner-url, said explicitly.
    #[arg(
        long,
        env = "DMP_DATABASE_NO_MIGRATE",
        requires = "database_url",
        conflicts_with = "database_owner_url"
    )]
    pub no_migrate: bool,
    /// Connections this replica keeps to PostgreSQL.
    #[arg(long, env = "DMP_DATABASE_MAX_CONNECTIONS", default_value_t = 16)]
    pub database_max_connections: u32,
}

/// `dmp-planner schema`: the PostgreSQL migrations, applied by the owning role.
#[derive(Debug, Clone, clap::Args)]
pub struct SchemaArgs {
    /// The role that owns (or will own) the tables.
    #[arg(long, env = "DMP_DATABASE_OWNER_URL", hide_env_values = true)]
    pub database_owner_url: String,
}

pub async fn apply_schema(args: SchemaArgs) -> anyhow::Result<()> {
    let owner = postgres_options(&args.database_owner_url, "--database-owner-url")?;
    crate::storage::postgres::connect::migrate(&owner)
        .await
        .context("applying the PostgreSQL migrations")?;
    eprintln!("the PostgreSQL schema is up to date");
    Ok(())
}

/// A PostgreSQL URL as connect options; anything else is refused, naming the flag.
pub fn postgres_options(url: &str, flag: &str) -> anyhow::Result<PgConnectOptions> {
    if !(url.starts_with("postgres://") || url.starts_with("postgresql://")) {
        anyhow::bail!("{flag} must be a postgres:// URL (SQLite needs no URL: use --data-dir)");
    }
    PgConnectOptions::from_str(url).with_context(|| format!("{flag} is not a valid PostgreSQL URL"))
}

impl DatabaseArgs {
    /// The PostgreSQL configuration, if a database URL was given.
    pub fn postgres(&self, data_dir: &std::path::Path) -> anyhow::Result<Option<PostgresConfig>> {
        let Some(url) = &self.database_url else {
            return Ok(None);
        };
        let migrations = match &self.database_owner_url {
            Some(u) if !self.no_migrate => {
                Migrations::Owner(Box::new(postgres_options(u, "--database-owner-url")?))
            }
            _ => Migrations::Skip,
        };
        Ok(Some(PostgresConfig {
            connect: postgres_options(url, "--database-url")?,
            migrations,
            max_connections: self.database_max_connections,
            export_dir: data_dir.join("tmp"),
        }))
    }
}

#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "DMP_BIND", default_value = "127.0.0.1:8080")]
    pub bind: SocketAddr,
    /// Directory of the SQLite databases (created if missing); with PostgreSQL, only export
    /// snapshots pass through its tmp/ while they are downloaded.
    #[arg(long, env = "DMP_DATA_DIR", default_value = "./data")]
    pub data_dir: PathBuf,
    #[command(flatten)]
    pub database: DatabaseArgs,
    /// Largest request body in bytes.
    #[arg(long, env = "DMP_BODY_LIMIT", default_value_t = 16 * 1024 * 1024)]
    pub body_limit: usize,
    /// Largest plan a clinician may ask for, in samples (the same as
    /// `--cost-limit clinician.plan_samples=N`).
    #[arg(long, env = "DMP_MAX_PLAN_SAMPLES")]
    pub max_plan_samples: Option<usize>,
    /// A cost limit of one role, `role.limit=N`: role clinician or bridge, limit plan_samples,
    /// ik_plan_samples or learn_samples (defaults in the README, "Cost limits"). Repeatable.
    #[arg(long = "cost-limit", env = "DMP_COST_LIMITS", value_delimiter = ',')]
    pub cost_limits: Vec<String>,
    /// Seconds a shutdown (SIGTERM, Ctrl-C) waits for requests in flight; learns still
    /// running then are abandoned, storing nothing. Keep it under the container's stop grace
    /// period (30 s in docker/compose.yaml).
    #[arg(long, env = "DMP_SHUTDOWN_TIMEOUT_S", default_value_t = crate::service::SHUTDOWN_TIMEOUT.as_secs_f64())]
    pub shutdown_timeout_s: f64,
    /// Learning jobs at once (default: the number of cores).
    #[arg(long, env = "DMP_LEARN_CONCURRENCY")]
    pub learn_concurrency: Option<usize>,
    /// Patient databases kept open at once.
    #[arg(long, env = "DMP_MAX_OPEN_PATIENTS", default_value_t = 256)]
    pub max_open_patients: usize,
    /// An admin key to accept (at least 32 characters).
    #[arg(long, env = "DMP_ADMIN_KEY", hide_env_values = true)]
    pub admin_key: Option<String>,
    /// A file holding an admin key to accept.
    #[arg(long, env = "DMP_ADMIN_KEY_FILE", conflicts_with = "admin_key")]
    pub admin_key_file: Option<PathBuf>,
    /// The file of the key live executions' object-update secrets are derived from (64 hex
    /// digits). Created with a random key when missing (default `<data-dir>/update-key`);
    /// replicas of one deployment must be given the same file.
    #[arg(long, env = "DMP_UPDATE_KEY_FILE")]
    pub update_key_file: Option<PathBuf>,
    /// Log as JSON lines instead of text.
    #[arg(long, env = "DMP_LOG_JSON")]
    pub log_json: bool,
}

impl ServeArgs {
    pub fn service_config(&self) -> anyhow::Result<ServiceConfig> {
        let mut limits = CostLimits::default();
        if let Some(n) = self.max_plan_samples {
            limits
                .set(&format!("clinician.plan_samples={n}"))
                .map_err(anyhow::Error::msg)?;
        }
        for setting in &self.cost_limits {
            limits.set(setting).map_err(anyhow::Error::msg)?;
        }
        if !(self.shutdown_timeout_s.is_finite() && self.shutdown_timeout_s >= 0.0) {
            anyhow::bail!("--shutdown-timeout-s must be a number of seconds, at least 0");
        }
        Ok(ServiceConfig {
            body_limit: self.body_limit,
            limits,
            learn_concurrency: self.learn_concurrency.unwrap_or_else(|| {
                std::thread::available_parallelism()
                    .map(|n| n.get())
                    .unwrap_or(2)
            }),
            shutdown_timeout: std::time::Duration::from_secs_f64(self.shutdown_timeout_s),
            update_master_key: self.update_master_key()?,
        })
    }

    /// The update master key from `--update-key-file` (or `<data-dir>/update-key`), written
    /// there with a random key, readable by the owner only, when the file does not exist.
    fn update_master_key(&self) -> anyhow::Result<crate::service::UpdateMasterKey> {
        let path = self
            .update_key_file
            .clone()
            .unwrap_or_else(|| self.data_dir.join("update-key"));
        load_or_create_key(&path)
    }
}

/// The key in `path`, or a new random one stored there.
pub fn load_or_create_key(
    path: &std::path::Path,
) -> anyhow::Result<crate::service::UpdateMasterKey> {
    use crate::service::UpdateMasterKey;
    use dmp_wire::object_update::UpdateKey;
    match std::fs::read_to_string(path) {
        Ok(text) => {
            let key = UpdateKey::from_hex(&text)
                .with_context(|| format!("the update key file {} holds no key", path.display()))?;
            Ok(UpdateMasterKey(key.0))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let key = UpdateMasterKey::random();
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
            }
            let mut options = std::fs::OpenOptions::new();
            options.write(true).create_new(true);
            #[cfg(unix)]
            std::os::unix::fs::OpenOptionsExt::mode(&mut options, 0o600);
            let mut file = options
                .open(path)
                .with_context(|| format!("creating the update key file {}", path.display()))?;
            std::io::Write::write_all(&mut file, UpdateKey(key.0).to_hex().as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
            Ok(key)
        }
        Err(e) => Err(e).with_context(|| format!("reading the update key file {}", path.display())),
    }
}

/// Open storage and make sure an admin key exists; returns the storage.
pub async fn open_storage(args: &ServeArgs) -> anyhow::Result<Arc<dyn Storage>> {
    let given = match (&args.admin_key, &args.admin_key_file) {
        (Some(k), _) => Some(k.clone()),
        (None, Some(path)) => Some(
            std::fs::read_to_string(path)
                .with_context(|| format!("reading the admin key file {}", path.display()))?,
        ),
        (None, None) => None,
    };
    match args.database.postgres(&args.data_dir)? {
        Some(config) => open_postgres(config, given).await,
        None => open_sqlite(&args.data_dir, args.max_open_patients, given).await,
    }
}

/// Open the SQLite backend under `data_dir`, store `admin_key` (hashed) if given, or generate
/// and print one when none is stored yet.
pub async fn open_sqlite(
    data_dir: &std::path::Path,
    max_open_patients: usize,
    admin_key: Option<String>,
) -> anyhow::Result<Arc<dyn Storage>> {
    let storage = SqliteStorage::open(SqliteConfig {
        data_dir: data_dir.to_path_buf(),
        max_open_patients,
    })
    .await
    .with_context(|| format!("opening the data directory {}", data_dir.display()))?;
    bootstrap_admin_key(&storage, admin_key).await?;
    Ok(Arc::new(storage))
}

/// Open the PostgreSQL backend (migrating it), then the admin key as for SQLite.
pub async fn open_postgres(
    config: PostgresConfig,
    admin_key: Option<String>,
) -> anyhow::Result<Arc<dyn Storage>> {
    let storage = PostgresStorage::open(config)
        .await
        .context("opening the PostgreSQL database")?;
    bootstrap_admin_key(&storage, admin_key).await?;
    Ok(Arc::new(storage))
}

/// Store `admin_key` (hashed) if given, or generate and print one when none is stored yet.
async fn bootstrap_admin_key(
    storage: &dyn Storage,
    admin_key: Option<String>,
) -> anyhow::Result<()> {
    if let Some(token) = admin_key {
        let key = admin_key_from(token).map_err(anyhow::Error::msg)?;
        storage
            .ensure_admin_key(&key.id, &key.hash, "configured")
            .await?;
    } else if storage.admin_key_count().await? == 0 {
        let key = new_admin_key();
        storage
            .ensure_admin_key(&key.id, &key.hash, "generated")
            .await?;
        eprintln!(
            "\nNo admin key was configured, so one was generated. It is shown only now:\n\n    {}\n\nKeep it: it creates clinics and their keys. Only its hash is stored.\n",
            key.token
        );
    }
    Ok(())
}

/// The service's logs: `DMP_LOG` (default `info`: a line per request), as JSON or text, on
/// standard output; in colour only when that is a terminal (redirected to a file or a pipe,
/// the lines carry no escape codes).
pub fn init_logging(json: bool) {
    use std::io::IsTerminal;
    init_logging_with(json, std::io::stdout, std::io::stdout().is_terminal());
}

/// [`init_logging`] to another writer, without colour (the tests read the lines back).
pub fn init_logging_to<W>(json: bool, writer: W)
where
    W: for<'w> tracing_subscriber::fmt::MakeWriter<'w> + Send + Sync + 'static,
{
    init_logging_with(json, writer, false);
}

fn init_logging_with<W>(json: bool, writer: W, colour: bool)
where
    W: for<'w> tracing_subscriber::fmt::MakeWriter<'w> + Send + Sync + 'static,
{
    let filter = tracing_subscriber::EnvFilter::try_from_env("DMP_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(colour)
        .with_writer(writer);
    let _ = if json {
        // The request's span once (method, route, request id), not again as a list of the
        // spans it is in: a request has one, and the list doubled every line.
        builder.json().with_span_list(false).try_init()
    } else {
        builder.try_init()
    };
}

/// Resolves on Ctrl-C or SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! { _ = ctrl_c => {}, _ = term => {} }
    tracing::info!("shutting down: finishing requests and writes in flight");
}

pub async fn serve(args: ServeArgs) -> anyhow::Result<()> {
    init_logging(args.log_json);
    let storage = open_storage(&args).await?;
    let state = AppState::new(storage, args.service_config()?);
    let listener = tokio::net::TcpListener::bind(args.bind)
        .await
        .with_context(|| format!("binding {}", args.bind))?;
    let backend = if args.database.database_url.is_some() {
        "postgres"
    } else {
        "sqlite"
    };
    tracing::info!(address = %listener.local_addr()?, backend, data_dir = %args.data_dir.display(), "listening");
    super::run(listener, state, shutdown_signal()).await?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::load_or_create_key;

    #[test]
    fn the_update_key_is_created_once_private_and_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("keys").join("update-key");
        let made = load_or_create_key(&path).unwrap();
        assert_eq!(
            load_or_create_key(&path).unwrap(),
            made,
            "read back, not replaced"
        );
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.len(), 64);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&path).unwrap().permissions().mode();
            assert_eq!(mode & 0o077, 0, "readable by its owner only: {mode:o}");
        }
        std::fs::write(&path, "not a key").unwrap();
        let err = load_or_create_key(&path).unwrap_err();
        assert!(format!("{err:#}").contains("holds no key"), "{err:#}");
    }
}
