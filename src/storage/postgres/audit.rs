//! The two audit logs: the operators' (`operator_audit`, no clinic) and each clinic's
//! (`audit`, under row-level security). Both are append-only: the service's role may only
//! insert and select, and triggers refuse UPDATE, DELETE and TRUNCATE to everyone. An insert
//! trigger chains every row to the one before it in its log (`hash`, see
//! [`crate::storage::audit_chain`]).

use super::tx::{self, Mode};
use crate::storage::audit_chain;
use crate::storage::read_audit::{write_each, ReadRun, ReadSink};
use crate::storage::rows::{self, Value, AUDIT_COLUMNS};
use crate::storage::statements::all;
use crate::storage::{now, Actor, AuditEntry, Result};
use async_trait::async_trait;
use sqlx::{PgConnection, PgPool};
use uuid::Uuid;

/// Where an audit row goes.
#[derive(Debug, Clone, Copy)]
pub enum Log {
    Operators,
    Clinic(Uuid),
}

/// One row to append, with the time the event happened.
pub struct Event<'a> {
    pub at: &'a str,
    pub actor: &'a Actor,
    pub action: &'a str,
    pub resource: &'a str,
    pub detail: Option<&'a str>,
}

pub async fn append(
    conn: &mut PgConnection,
    log: Log,
    actor: &Actor,
    action: &str,
    resource: &str,
    detail: Option<&str>,
) -> Result<()> {
    let at = now();
    append_event(
        conn,
        log,
        &Event {
            at: &at,
            actor,
            action,
            resource,
            detail,
        },
    )
    .await
}

pub async fn append_event(conn: &mut PgConnection, log: Log, e: &Event<'_>) -> Result<()> {
    let q = match log {
        Log::Operators => sqlx::query(
            "INSERT INTO operator_audit (at, actor, role, action, resource, request_id, detail) \
             VALUES ($1, $2, $3, $4, $5, $6, $7)",
        ),
        Log::Clinic(_) => sqlx::query(
            "INSERT INTO audit (at, actor, role, action, resource, request_id, detail, clinic_id) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
        ),
    };
    let mut q = q
        .bind(e.at)
        .bind(&e.actor.key_id)
        .bind(e.actor.role.as_str())
        .bind(e.action)
        .bind(e.resource)
        .bind(e.actor.request_id.as_deref())
        .bind(e.detail);
    if let Log::Clinic(clinic) = log {
        q = q.bind(clinic);
    }
    q.execute(conn).await?;
    Ok(())
}

pub async fn list(
    conn: &mut PgConnection,
    log: Log,
    after: i64,
    limit: u32,
) -> Result<Vec<AuditEntry>> {
    let mut values = vec![Value::Int(after), Value::Int(i64::from(limit))];
    let sql = match log {
        Log::Operators => format!(
            "SELECT {AUDIT_COLUMNS} FROM operator_audit WHERE seq > $1 ORDER BY seq LIMIT $2"
        ),
        Log::Clinic(clinic) => {
            values.push(Value::Id(clinic));
            format!(
                "SELECT {AUDIT_COLUMNS} FROM audit WHERE clinic_id = $3 AND seq > $1 ORDER BY seq LIMIT $2"
            )
        }
    };
    all(conn, &sql, values, rows::audit_entry).await
}

/// A log, read by [`list`] on a connection.
impl audit_chain::LogPages for (&mut PgConnection, Log) {
    async fn page(&mut self, after: i64, limit: u32) -> Result<Vec<AuditEntry>> {
        list(self.0, self.1, after, limit).await
    }
}

/// Every row of a log, oldest first, read in pages.
pub async fn whole(conn: &mut PgConnection, log: Log) -> Result<Vec<AuditEntry>> {
    audit_chain::whole((conn, log)).await
}

/// Verify a log's chain ([`audit_chain::verify`]; seq numbers are shared by every clinic's
/// log, so gaps are not breaks). Run in a transaction of that clinic for a clinic's log.
pub async fn verify(
    conn: &mut PgConnection,
    log: Log,
) -> Result<std::result::Result<audit_chain::Intact, audit_chain::Break>> {
    Ok(audit_chain::verify(whole(conn, log).await?, false))
}

/// Writes batches of read-audit rows, one transaction per clinic and batch.
pub struct ReadWriter {
    pub pool: PgPool,
}

impl ReadWriter {
    /// The runs of one clinic, in the caller's transaction, with that clinic set.
    async fn insert(conn: &mut PgConnection, clinic: Uuid, runs: &[ReadRun]) -> Result<()> {
        let column = |f: fn(&ReadRun) -> &str| runs.iter().map(f).collect::<Vec<&str>>();
        let request_ids: Vec<Option<&str>> = runs
            .iter()
            .map(|r| r.first.actor.request_id.as_deref())
            .collect();
        let details: Vec<Option<String>> = runs.iter().map(ReadRun::detail).collect();
        sqlx::query(
            "INSERT INTO audit (clinic_id, at, actor, role, action, resource, request_id, detail) \
             SELECT $1, * FROM unnest($2::text[], $3::text[], $4::text[], $5::text[], $6::text[], $7::text[], $8::text[])",
        )
        .bind(clinic)
        .bind(column(|r| &r.first.at))
        .bind(column(|r| &r.first.actor.key_id))
        .bind(column(|r| r.first.actor.role.as_str()))
        .bind(column(|r| &r.first.action))
        .bind(column(|r| &r.first.resource))
        .bind(request_ids)
        .bind(details)
        .execute(conn)
        .await?;
        Ok(())
    }

    /// Every clinic of a window in one transaction, the clinic set anew before each clinic's
    /// rows (the policies check each row against the clinic set when it is inserted).
    async fn write_together(&self, batches: &[(Uuid, &[ReadRun])]) -> Result<()> {
        let mut tx = self.pool.begin().await?;
        for (clinic, runs) in batches {
            tx::set_clinic(&mut tx, *clinic).await?;
            Self::insert(&mut tx, *clinic, runs).await?;
        }
        Ok(tx.commit().await?)
    }
}

#[async_trait]
impl ReadSink for ReadWriter {
    async fn write(&self, clinic: Uuid, runs: &[ReadRun]) -> Result<()> {
        let mut tx = tx::begin(&self.pool, clinic, Mode::Write).await?;
        Self::insert(&mut tx, clinic, runs).await?;
        tx.commit().await?;
        Ok(())
    }

    /// One transaction, one commit for the whole window (a commit is a WAL flush: one per
    /// clinic and window was most of what the database did while plans were served); if it
    /// fails, each clinic on its own, so that one clinic's failure loses only its reads.
    async fn write_window(&self, batches: &[(Uuid, &[ReadRun])]) {
        if batches.len() == 1 {
            return write_each(self, batches).await;
        }
        if let Err(e) = self.write_together(batches).await {
            tracing::warn!(error = %e, "read audit window not written in one transaction; writing each clinic on its own");
            write_each(self, batches).await;
        }
    }
}

/// Verify every log of the database: the operators' and each clinic's (each in a read-only
/// transaction of that clinic, so the row-level security admits its rows).
pub async fn verify_all(pool: &PgPool) -> Result<Vec<audit_chain::LogVerdict>> {
    let mut out = Vec::new();
    let mut tx = tx::begin_deployment(pool).await?;
    out.push(audit_chain::LogVerdict {
        log: "operators".into(),
        verdict: Ok(verify(&mut tx, Log::Operators).await?),
    });
    let clinics: Vec<Uuid> = sqlx::query_scalar("SELECT id FROM clinics ORDER BY id")
        .fetch_all(&mut *tx)
        .await?;
    tx.commit().await?;
    for clinic in clinics {
        let mut tx = tx::begin(pool, clinic, Mode::Read).await?;
        out.push(audit_chain::LogVerdict {
            log: format!("clinic {clinic}"),
            verdict: Ok(verify(&mut tx, Log::Clinic(clinic)).await?),
        });
        tx.commit().await?;
    }
    Ok(out)
}
