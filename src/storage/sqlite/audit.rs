//! Appending to and reading an audit table (the same shape in the deployment database and in
//! every clinic catalog). Triggers in the migrations refuse UPDATE and DELETE on it.

use crate::storage::read_audit::ReadRun;
use crate::storage::{now, Actor, AuditEntry, Result, StorageError};
use sqlx::{Row, SqliteConnection, SqlitePool};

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
    sqlx::query(
        "INSERT INTO audit (at, actor, role, action, resource, request_id, detail) \
         VALUES (?, ?, ?, ?, ?, ?, ?)",
    )
    .bind(at)
    .bind(&actor.key_id)
    .bind(actor.role.as_str())
    .bind(action)
    .bind(resource)
    .bind(actor.request_id.as_deref())
    .bind(detail)
    .execute(conn)
    .await?;
    Ok(())
}

/// One row (a run of identical reads) as the JSON object [`append_reads`] unpacks.
#[derive(serde::Serialize)]
struct ReadRow<'a> {
    at: &'a str,
    actor: &'a str,
    role: &'a str,
    action: &'a str,
    resource: &'a str,
    request_id: Option<&'a str>,
    detail: Option<String>,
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
    let rows: Vec<ReadRow> = runs
        .iter()
        .map(|r| ReadRow {
            at: &r.first.at,
            actor: &r.first.actor.key_id,
            role: r.first.actor.role.as_str(),
            action: &r.first.action,
            resource: &r.first.resource,
            request_id: r.first.actor.request_id.as_deref(),
            detail: r.detail(),
        })
        .collect();
    let json = serde_json::to_string(&rows)
        .map_err(|e| StorageError::Internal(format!("audit rows as JSON: {e}")))?;
    sqlx::query(
        "INSERT INTO audit (at, actor, role, action, resource, request_id, detail) \
         SELECT value ->> 'at', value ->> 'actor', value ->> 'role', value ->> 'action', \
                value ->> 'resource', value ->> 'request_id', value ->> 'detail' \
         FROM json_each(?) ORDER BY key",
    )
    .bind(json)
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn list(pool: &SqlitePool, after: i64, limit: u32) -> Result<Vec<AuditEntry>> {
    let rows = sqlx::query(
        "SELECT seq, at, actor, role, action, resource, request_id, detail FROM audit \
         WHERE seq > ? ORDER BY seq LIMIT ?",
    )
    .bind(after)
    .bind(limit as i64)
    .fetch_all(pool)
    .await?;
    Ok(rows
        .into_iter()
        .map(|r| AuditEntry {
            seq: r.get(0),
            at: r.get(1),
            actor: r.get(2),
            role: r.get(3),
            action: r.get(4),
            resource: r.get(5),
            request_id: r.get(6),
            detail: r.get(7),
        })
        .collect())
}
