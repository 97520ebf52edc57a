//! One SQLite database file: a small pool, WAL, a busy timeout, and writes serialised
//! in-process so that no request ever sees "database is locked".

use crate::storage::Missing;
use crate::storage::{Result, StorageError};
use sqlx::migrate::Migrator;
use sqlx::sqlite::{
    SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions, SqliteSynchronous,
};
use sqlx::{Sqlite, Transaction};
use std::path::{Path, PathBuf};
use std::time::Duration;
use tokio::sync::{Mutex, MutexGuard};

pub use crate::storage::migrations::{CATALOG, DEPLOYMENT, PATIENT};

pub struct Db {
    pub pool: SqlitePool,
    pub path: PathBuf,
    /// Held for the whole of every write transaction. SQLite allows one writer per file;
    /// queueing writers here (fairly, in arrival order) instead of in SQLite's busy handler
    /// keeps latency predictable. `busy_timeout` still covers other processes (backups).
    write: Mutex<()>,
}

/// A write transaction, begun with `BEGIN IMMEDIATE` so it holds the write lock from the
/// start and can never fail half-way with SQLITE_BUSY on lock upgrade.
pub struct WriteTx<'a> {
    _guard: MutexGuard<'a, ()>,
    pub tx: Transaction<'static, Sqlite>,
}

impl WriteTx<'_> {
    pub async fn commit(self) -> Result<()> {
        self.tx.commit().await?;
        Ok(())
    }
}

impl Db {
    /// Open (and, when `create`, create) the file and apply its migrations.
    pub async fn open(
        path: &Path,
        create: bool,
        migrator: &Migrator,
        max_connections: u32,
    ) -> Result<Db> {
        if !create && !path.exists() {
            return Err(StorageError::NotFound(Missing::DatabaseFile));
        }
        let options = SqliteConnectOptions::new()
            .filename(path)
            .create_if_missing(create)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Normal)
            .busy_timeout(Duration::from_secs(10))
            .foreign_keys(true);
        let pool = SqlitePoolOptions::new()
            .max_connections(max_connections)
            .min_connections(1)
            .acquire_timeout(Duration::from_secs(30))
            .connect_with(options)
            .await?;
        migrator.run(&pool).await?;
        Ok(Db {
            pool,
            path: path.to_path_buf(),
            write: Mutex::new(()),
        })
    }

    pub async fn begin_write(&self) -> Result<WriteTx<'_>> {
        let guard = self.write.lock().await;
        let tx = self.pool.begin_with("BEGIN IMMEDIATE").await?;
        Ok(WriteTx { _guard: guard, tx })
    }

    /// Wait for the write in flight, then close every connection.
    pub async fn close(&self) {
        let _guard = self.write.lock().await;
        self.pool.close().await;
    }
}
