//! Appending to and reading an audit table (the same shape in the deployment database and in
//! every clinic catalog). Every row is numbered `seq` 1, 2, 3... and carries its link in the
//! hash chain ([`crate::storage::audit_chain`]), computed here inside the write transaction
//! that appends it (so the last row read is the last row). Triggers in the migrations refuse
//! UPDATE and DELETE, and an INSERT without a hash or with any number but the next one (so
//! `INSERT OR REPLACE`, whose delete would not fire the delete trigger, is refused too).

use crate::storage::audit_chain::{self, Fields};
use crate::storage::read_audit::ReadRun;
use crate::storage::rows::{self, Value, AUDIT_COLUMNS};
use crate::storage::statements::all;
use crate::storage::Missing;
use crate::storage::{now, Actor, AuditEntry, Result, StorageError};
use sqlx::{SqliteConnection, SqlitePool};

/// The log's last row: its number and hash (`None` for an empty log).
async fn last(conn: &mut SqliteConnection) -> Result<Option<(i64, Option<Vec<u8>>)>> {
    Ok(
        sqlx::query_as("SELECT seq, hash FROM audit ORDER BY seq DESC LIMIT 1")
            .fetch_optional(conn)
            .await?,
    )
}

pub async fn append(
    conn: &mut SqliteConnection,
    actor: &Actor,
    action: &str,
    resource: &str,
    detail: Option<&str>,
) -> Result<()> {
    append_at(conn, &now(), actor, action, resource, detail).await
}

/// Append with the time the event happened (reads are written in batches, a little later).
pub async fn append_at(
    conn: &mut SqliteConnection,
    at: &str,
    actor: &Actor,
    action: &str,
    resource: &str,
    detail: Option<&str>,
) -> Result<()> {
    let (seq, prev) = last(&mut *conn).await?.unwrap_or((0, None));
    let hash = audit_chain::next(
        prev.as_deref(),
        &Fields {
            at,
            actor: &actor.key_id,
            role: actor.role.as_str(),
            action,
            resource,
            request_id: actor.request_id.as_deref(),
            detail,
        },
    );
    sqlx::query(
        "INSERT INTO audit (seq, at, actor, role, action, resource, request_id, detail, hash) \
         VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
    )
    .bind(seq + 1)
    .bind(at)
    .bind(&actor.key_id)
    .bind(actor.role.as_str())
    .bind(action)
    .bind(resource)
    .bind(actor.request_id.as_deref())
    .bind(detail)
    .bind(&hash[..])
    .execute(conn)
    .await?;
    Ok(())
}

/// One row (a run of identical reads) as the JSON object [`append_reads`] unpacks.
#[derive(serde::Serialize)]
struct ReadRow<'a> {
    seq: i64,
    at: &'a str,
    actor: &'a str,
    role: &'a str,
    action: &'a str,
    resource: &'a str,
    request_id: Option<&'a str>,
    detail: Option<String>,
    /// Hex: the statement turns it back into a BLOB with `unhex`.
    hash: String,
}

/// Append a batch of read rows in one statement, one row per run of identical reads (see
/// [`crate::storage::read_audit`]): the rows go in as one JSON array bound to one parameter,
/// and `json_each` unpacks them in order. Every statement is a round trip to the SQLite worker
/// thread, and this one's text never changes, so it is prepared once per connection and a
/// batch of any size costs one round trip (multi-row INSERTs cost one per chunk, and a new
/// preparation for every chunk size). A batch of one run, the common one, is the plain
/// prepared INSERT of [`append_at`]: one round trip too, and no JSON array to build, escape
/// and unpack. Tests: `tests/service/access.rs` (a burst of one resource, and of two).
pub async fn append_reads(conn: &mut SqliteConnection, runs: &[ReadRun]) -> Result<()> {
    if let [run] = runs {
        let first = &run.first;
        return append_at(
            conn,
            &first.at,
            &first.actor,
            &first.action,
            &first.resource,
            run.detail().as_deref(),
        )
        .await;
    }
    let (mut seq, mut prev) = last(&mut *conn).await?.unwrap_or((0, None));
    let mut rows: Vec<ReadRow> = Vec::with_capacity(runs.len());
    for r in runs {
        seq += 1;
        let mut row = ReadRow {
            seq,
            at: &r.first.at,
            actor: &r.first.actor.key_id,
            role: r.first.actor.role.as_str(),
            action: &r.first.action,
            resource: &r.first.resource,
            request_id: r.first.actor.request_id.as_deref(),
            detail: r.detail(),
            hash: String::new(),
        };
        let hash = audit_chain::next(
            prev.as_deref(),
            &Fields {
                at: row.at,
                actor: row.actor,
                role: row.role,
                action: row.action,
                resource: row.resource,
                request_id: row.request_id,
                detail: row.detail.as_deref(),
            },
        );
        row.hash = hex::encode(hash);
        prev = Some(hash.to_vec());
        rows.push(row);
    }
    let json = serde_json::to_string(&rows)
        .map_err(|e| StorageError::Internal(format!("audit rows as JSON: {e}")))?;
    sqlx::query(
        "INSERT INTO audit (seq, at, actor, role, action, resource, request_id, detail, hash) \
         SELECT value ->> 'seq', value ->> 'at', value ->> 'actor', value ->> 'role', \
                value ->> 'action', value ->> 'resource', value ->> 'request_id', \
                value ->> 'detail', unhex(value ->> 'hash') \
         FROM json_each(?) ORDER BY key",
    )
    .bind(json)
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn list(pool: &SqlitePool, after: i64, limit: u32) -> Result<Vec<AuditEntry>> {
    let sql = format!("SELECT {AUDIT_COLUMNS} FROM audit WHERE seq > ? ORDER BY seq LIMIT ?");
    let values = vec![Value::Int(after), Value::Int(i64::from(limit))];
    all(pool, &sql, values, rows::audit_entry).await
}

/// A database's log, read by [`list`].
impl audit_chain::LogPages for &SqlitePool {
    async fn page(&mut self, after: i64, limit: u32) -> Result<Vec<AuditEntry>> {
        list(self, after, limit).await
    }
}

/// Every row of a log, oldest first, read in pages.
pub async fn whole(pool: &SqlitePool) -> Result<Vec<AuditEntry>> {
    audit_chain::whole(pool).await
}

/// Verify a log's chain ([`audit_chain::verify`]): SQLite numbers a log's rows without gaps.
pub async fn verify(
    pool: &SqlitePool,
) -> Result<std::result::Result<audit_chain::Intact, audit_chain::Break>> {
    Ok(audit_chain::verify(whole(pool).await?, true))
}

/// Give the rows a log had before it was chained their hashes, in order (once, when the
/// database is opened after the migration that added the column). Only a log none of whose
/// rows has a hash yet is sealed: once the service has chained a row, a row without a hash was
/// not written by it, and is left for `audit verify` to report. The triggers allow this one
/// UPDATE: a hash set where there was none, nothing else changed.
pub async fn seal(pool: &SqlitePool) -> Result<u64> {
    let mut tx = pool.begin_with("BEGIN IMMEDIATE").await?;
    let chained: bool =
        sqlx::query_scalar("SELECT EXISTS (SELECT 1 FROM audit WHERE hash IS NOT NULL)")
            .fetch_one(&mut *tx)
            .await?;
    if chained {
        return Ok(0);
    }
    let rows = whole(pool).await?;
    let mut prev: Option<Vec<u8>> = None;
    for r in &rows {
        let hash = audit_chain::next(prev.as_deref(), &r.fields());
        sqlx::query("UPDATE audit SET hash = ? WHERE seq = ? AND hash IS NULL")
            .bind(&hash[..])
            .bind(r.seq)
            .execute(&mut *tx)
            .await?;
        prev = Some(hash.to_vec());
    }
    tx.commit().await?;
    Ok(rows.len() as u64)
}

/// Verify every log of a data directory: the operators' (`deployment.db`) and each clinic's
/// catalog, read-only (nothing is migrated or sealed: a database the service has not opened
/// since the chain was introduced is reported as such).
pub async fn verify_data_dir(root: &std::path::Path) -> Result<Vec<audit_chain::LogVerdict>> {
    let mut files = vec![("deployment.db".to_string(), root.join("deployment.db"))];
    if !files[0].1.exists() {
        return Err(StorageError::NotFound(Missing::DataDirectory));
    }
    let mut clinics: Vec<std::path::PathBuf> = Vec::new();
    if let Ok(mut dir) = tokio::fs::read_dir(root.join("clinics")).await {
        while let Some(entry) = dir.next_entry().await? {
            let catalog = entry.path().join("catalog.db");
            if catalog.exists() {
                clinics.push(catalog);
            }
        }
    }
    clinics.sort();
    for c in clinics {
        let name = c
            .strip_prefix(root)
            .map(|p| p.display().to_string())
            .unwrap_or_else(|_| c.display().to_string());
        files.push((name, c));
    }
    let mut out = Vec::with_capacity(files.len());
    for (log, path) in files {
        let pool = super::records::open_read_only(&path).await?;
        let chained: bool = sqlx::query_scalar(
            "SELECT EXISTS (SELECT 1 FROM pragma_table_info('audit') WHERE name = 'hash')",
        )
        .fetch_one(&pool)
        .await?;
        let verdict = if chained {
            Ok(verify(&pool).await?)
        } else {
            Err("its audit log has no hash column: start the service on this directory once (it migrates the database and chains the rows written before), then verify".to_string())
        };
        pool.close().await;
        out.push(audit_chain::LogVerdict { log, verdict });
    }
    Ok(out)
}
