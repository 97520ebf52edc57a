//! The audit logs' hash chain: every row carries `hash = SHA-256(previous row's hash ||
//! encoding of its own fields)`, the first row of a log chained to 32 zero bytes. A row
//! changed, removed, replaced or slipped in behind the service's back (the triggers refuse
//! that through SQL, but anyone with the file, or the database's owner, can drop them) no
//! longer links: [`verify`] walks a log in order and names the first row that does not.
//!
//! **What it does not catch**, and how to catch it: someone who rewrites a row and then
//! recomputes the hash of every later row leaves a chain that links, and rows removed from
//! the end leave no broken link at all. Both change the log's *head* (its last hash), which
//! `dmp-planner audit verify` prints and every listed audit entry carries (`hash`): an
//! auditor who noted a head, or a replica (Litestream, a PostgreSQL backup) that holds one,
//! sees that a later log no longer contains it.
//!
//! The encoding is the same on both backends (the SQLite backend computes it here, the
//! PostgreSQL one in its insert trigger, `migrations/postgres/0007_audit_chain.sql`, checked by
//! [`verify`] in the tests), and it does not include `seq`, so a log copied into PostgreSQL
//! (which numbers the rows anew) keeps its hashes: each text field is one byte 0 for NULL, or
//! one byte 1, its UTF-8 length as 8 bytes big-endian, and its bytes; in the order `at`,
//! `actor`, `role`, `action`, `resource`, `request_id`, `detail`.

use super::AuditEntry;
use sha2::{Digest, Sha256};

/// Rows of a log read at once by [`whole`].
const PAGE: u32 = 10_000;

/// A log as a backend reads it, a page at a time.
pub trait LogPages {
    /// At most `limit` rows numbered after `after`, in order.
    fn page(
        &mut self,
        after: i64,
        limit: u32,
    ) -> impl std::future::Future<Output = super::Result<Vec<AuditEntry>>> + Send;
}

/// Every row of a log, oldest first, read in pages.
pub async fn whole(mut log: impl LogPages) -> super::Result<Vec<AuditEntry>> {
    let mut all: Vec<AuditEntry> = Vec::new();
    loop {
        let after = all.last().map_or(0, |e| e.seq);
        let rows = log.page(after, PAGE).await?;
        let done = rows.len() < PAGE as usize;
        all.extend(rows);
        if done {
            return Ok(all);
        }
    }
}

/// What the first row of a log is chained to.
pub const GENESIS: [u8; 32] = [0; 32];

/// The hashed fields of one row.
#[derive(Debug, Clone, Copy)]
pub struct Fields<'a> {
    pub at: &'a str,
    pub actor: &'a str,
    pub role: &'a str,
    pub action: &'a str,
    pub resource: &'a str,
    pub request_id: Option<&'a str>,
    pub detail: Option<&'a str>,
}

fn field(h: &mut Sha256, v: Option<&str>) {
    match v {
        None => h.update([0u8]),
        Some(s) => {
            h.update([1u8]);
            h.update((s.len() as u64).to_be_bytes());
            h.update(s.as_bytes());
        }
    }
}

/// The hash of a row whose predecessor's hash is `prev`.
pub fn link(prev: &[u8], f: &Fields<'_>) -> [u8; 32] {
    let mut h = Sha256::new();
    h.update(prev);
    for v in [
        Some(f.at),
        Some(f.actor),
        Some(f.role),
        Some(f.action),
        Some(f.resource),
        f.request_id,
        f.detail,
    ] {
        field(&mut h, v);
    }
    h.finalize().into()
}

/// The hash chained after `prev`, or after [`GENESIS`] when the log is empty (or its last row
/// has no hash: a row written behind the service's back, which [`verify`] reports).
pub fn next(prev: Option<&[u8]>, f: &Fields<'_>) -> [u8; 32] {
    link(prev.unwrap_or(&GENESIS), f)
}

impl AuditEntry {
    /// The fields the chain hashes.
    pub fn fields(&self) -> Fields<'_> {
        Fields {
            at: &self.at,
            actor: &self.actor,
            role: &self.role,
            action: &self.action,
            resource: &self.resource,
            request_id: self.request_id.as_deref(),
            detail: self.detail.as_deref(),
        }
    }
}

/// The first broken link of a log.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Break {
    /// Numbers missing where a log numbers its rows without gaps (SQLite).
    #[error("rows seq {from} to {to} are missing (deleted)")]
    Missing { from: i64, to: i64 },
    #[error("seq {seq} has no hash (written behind the service's back)")]
    Unsealed { seq: i64 },
    #[error(
        "seq {seq}: its hash is not the hash of {after} and its own fields: this row was changed, or {after} was removed or replaced"
    )]
    Mismatch { seq: i64, after: String },
    #[error("seq {seq} comes after seq {prev}: rows are out of order")]
    OutOfOrder { seq: i64, prev: i64 },
}

impl Break {
    /// The row the break is found at.
    pub fn seq(&self) -> i64 {
        match self {
            Break::Missing { from, .. } => *from,
            Break::Unsealed { seq }
            | Break::Mismatch { seq, .. }
            | Break::OutOfOrder { seq, .. } => *seq,
        }
    }
}

/// A log that links from its first row to its last.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Intact {
    pub rows: u64,
    /// The last row's hash ([`GENESIS`] for an empty log).
    pub head: [u8; 32],
}

/// Walks a log in `seq` order. Each row must link to its predecessor's *stored* hash, so a
/// changed row is named itself (the rows after it still link to the hash it had). With
/// `contiguous`, `seq` must also run 1, 2, 3... (SQLite's log; PostgreSQL numbers the rows of
/// every clinic from one sequence, so its gaps mean nothing).
pub fn verify(
    rows: impl IntoIterator<Item = AuditEntry>,
    contiguous: bool,
) -> Result<Intact, Break> {
    let mut prev: Option<(i64, [u8; 32])> = None;
    let mut count = 0;
    for row in rows {
        let expected_seq = prev.map_or(1, |(s, _)| s + 1);
        if let Some((p, _)) = prev {
            if row.seq <= p {
                return Err(Break::OutOfOrder {
                    seq: row.seq,
                    prev: p,
                });
            }
        }
        if contiguous && row.seq != expected_seq {
            return Err(Break::Missing {
                from: expected_seq,
                to: row.seq - 1,
            });
        }
        let Some(stored) = row.hash.as_deref() else {
            return Err(Break::Unsealed { seq: row.seq });
        };
        let expected = link(prev.as_ref().map_or(&GENESIS, |(_, h)| h), &row.fields());
        if stored != hex::encode(expected) {
            return Err(Break::Mismatch {
                seq: row.seq,
                after: prev.map_or("the start of the log".into(), |(s, _)| format!("seq {s}")),
            });
        }
        prev = Some((row.seq, expected));
        count += 1;
    }
    Ok(Intact {
        rows: count,
        head: prev.map_or(GENESIS, |(_, h)| h),
    })
}

/// One log's verdict, as `dmp-planner audit verify` reports it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogVerdict {
    /// Which log: `deployment.db`, `clinics/<id>/catalog.db`, `operators`, `clinic <id>`.
    pub log: String,
    /// The chain, or why the log could not be read as one (not migrated yet, say).
    pub verdict: Result<Result<Intact, Break>, String>,
}

impl LogVerdict {
    pub fn intact(&self) -> bool {
        matches!(self.verdict, Ok(Ok(_)))
    }
}

impl std::fmt::Display for LogVerdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.verdict {
            Ok(Ok(i)) => write!(
                f,
                "{}: intact, {} rows, head {}",
                self.log,
                i.rows,
                hex::encode(i.head)
            ),
            Ok(Err(b)) => write!(f, "{}: BROKEN at seq {}: {b}", self.log, b.seq()),
            Err(e) => write!(f, "{}: CANNOT VERIFY: {e}", self.log),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log(n: i64) -> Vec<AuditEntry> {
        let mut rows: Vec<AuditEntry> = Vec::new();
        for seq in 1..=n {
            let mut r = AuditEntry {
                seq,
                at: format!("2026-01-01T00:00:{seq:02}Z"),
                actor: "k1".into(),
                role: "clinician".into(),
                action: "read".into(),
                resource: format!("patients/{seq}"),
                request_id: (seq % 2 == 0).then(|| format!("r{seq}")),
                detail: None,
                hash: None,
            };
            let prev = rows
                .last()
                .and_then(|p| p.hash.as_deref())
                .map(|h| hex::decode(h).unwrap());
            r.hash = Some(hex::encode(next(prev.as_deref(), &r.fields())));
            rows.push(r);
        }
        rows
    }

    #[test]
    fn an_untouched_log_links_and_its_head_is_the_last_hash() {
        let rows = log(5);
        let intact = verify(rows.clone(), true).unwrap();
        assert_eq!(intact.rows, 5);
        assert_eq!(hex::encode(intact.head), rows[4].hash.clone().unwrap());
        assert_eq!(verify(Vec::new(), true).unwrap().head, GENESIS);
    }

    #[test]
    fn every_kind_of_tampering_names_its_row() {
        let mut edited = log(5);
        edited[2].actor = "someone else".into();
        assert_eq!(verify(edited, true).unwrap_err().seq(), 3);

        let mut deleted = log(5);
        deleted.remove(3);
        assert_eq!(
            verify(deleted.clone(), true).unwrap_err(),
            Break::Missing { from: 4, to: 4 }
        );
        // Without seq numbers to go by, the row after the gap does not link.
        assert_eq!(verify(deleted, false).unwrap_err().seq(), 5);

        // Re-inserted with new content and a hash recomputed to link: the next row breaks.
        let mut reinserted = log(5);
        reinserted[1].detail = Some("nothing happened".into());
        let before = hex::decode(reinserted[0].hash.as_deref().unwrap()).unwrap();
        reinserted[1].hash = Some(hex::encode(next(Some(&before), &reinserted[1].fields())));
        let b = verify(reinserted, true).unwrap_err();
        assert_eq!(b.seq(), 3);
        assert!(b.to_string().contains("seq 2"), "{b}");

        let mut unsealed = log(3);
        unsealed[1].hash = None;
        assert_eq!(
            verify(unsealed, true).unwrap_err(),
            Break::Unsealed { seq: 2 }
        );

        // A NULL and an empty text are different rows.
        let mut nulled = log(2);
        nulled[1].request_id = Some(String::new());
        assert_eq!(verify(nulled, true).unwrap_err().seq(), 2);
    }
}
