//! Audit rows for reads (plans, summaries), written in batches by one background task.
//!
//! A read changes nothing, so its audit row need not share a transaction with anything; writing
//! one transaction per plan would put a catalog write on the bridge's hot path and make every
//! plan of a clinic queue behind the others. The read's time is taken when the read happens.
//! Listing the audit log first flushes what is queued, so a reader sees every read before it;
//! closing drains the queue. Each backend says how a batch of one clinic is written
//! ([`ReadSink`], one INSERT per clinic and batch on either backend); the batching is the same
//! for all.
//!
//! The writer waits [`LINGER`] after the first queued read and then takes everything queued:
//! under a burst of plans, one transaction per clinic every 20 ms instead of one per plan. While
//! it waits it is not woken by each read (a plan only queues its row), so the bridge's hot path
//! pays a queue push and nothing else. A crash loses at most the reads of that window, which
//! were never acknowledged as audited to anyone (the plans themselves were answered). A flush
//! ends the wait at once.
//!
//! Identical reads of one window (same key, role, action and resource: a bridge planning the
//! same task again and again) are one row, a [`ReadRun`]: the row's time and request id are
//! the first read's, and its detail lists every read's time and request id, so nothing is lost.
//! A single read is a row of its own with no detail, as before. Why: a row costs the catalog a
//! B-tree insert of a few microseconds on the database's worker thread, which shares the cores
//! with the requests, and under a burst these writes were the largest part of the plans' tail
//! latency (README, "Service benchmark"); a run costs one insert however many reads it holds.
//! A run holds at most [`RUN`] reads, so that no row grows without bound.

use crate::storage::{now, Actor, Result, StorageError};
use async_trait::async_trait;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{mpsc, oneshot};
use uuid::Uuid;

/// One read to record, timed when it happened.
pub struct Read {
    pub clinic: Uuid,
    pub at: String,
    pub actor: Actor,
    pub action: String,
    pub resource: String,
}

/// Identical reads (same key, role, action and resource) of one window: one audit row.
pub struct ReadRun {
    /// The first read: the row's time, key, request id, action and resource.
    pub first: Read,
    /// The later reads' times and request ids, in order.
    later: Vec<(String, Option<String>)>,
}

/// The detail of a run of more than one read.
#[derive(Serialize)]
struct RunDetail<'a> {
    reads: usize,
    at: Vec<&'a str>,
    request_id: Vec<Option<&'a str>>,
}

impl ReadRun {
    /// How many reads the run holds.
    pub fn read_count(&self) -> usize {
        1 + self.later.len()
    }

    /// Every read's time and request id, in order, the first's included.
    fn reads(&self) -> impl Iterator<Item = (&str, Option<&str>)> {
        let first = (
            self.first.at.as_str(),
            self.first.actor.request_id.as_deref(),
        );
        std::iter::once(first).chain(
            self.later
                .iter()
                .map(|(at, id)| (at.as_str(), id.as_deref())),
        )
    }

    /// The row's detail: none for a single read, else JSON text
    /// `{"reads": n, "at": [...], "request_id": [...]}` with every read's time and request id.
    pub fn detail(&self) -> Option<String> {
        (!self.later.is_empty()).then(|| {
            let detail = RunDetail {
                reads: self.read_count(),
                at: self.reads().map(|(at, _)| at).collect(),
                request_id: self.reads().map(|(_, id)| id).collect(),
            };
            serde_json::to_string(&detail).expect("strings serialise")
        })
    }
}

/// Groups one clinic's reads, in order, into runs of identical reads of at most [`RUN`]; the
/// runs are in the order of their first reads.
fn runs(reads: Vec<Read>) -> Vec<ReadRun> {
    // The run each read joins, numbered in the order the runs start.
    let mut run_of = Vec::with_capacity(reads.len());
    let mut sizes: Vec<usize> = Vec::new();
    let mut open: HashMap<(&str, &str, &str, &str), usize> = HashMap::new();
    for r in &reads {
        let key = (
            r.actor.key_id.as_str(),
            r.actor.role.as_str(),
            r.action.as_str(),
            r.resource.as_str(),
        );
        let i = match open.get(&key) {
            Some(&i) if sizes[i] < RUN => i,
            _ => {
                open.insert(key, sizes.len());
                sizes.push(0);
                sizes.len() - 1
            }
        };
        sizes[i] += 1;
        run_of.push(i);
    }
    let mut runs: Vec<ReadRun> = Vec::with_capacity(sizes.len());
    for (r, i) in reads.into_iter().zip(run_of) {
        match runs.get_mut(i) {
            Some(run) => run.later.push((r.at, r.actor.request_id)),
            None => runs.push(ReadRun {
                first: r,
                later: Vec::new(),
            }),
        }
    }
    runs
}

/// Where a backend writes runs of reads of one clinic, one row per run, in one transaction.
#[async_trait]
pub trait ReadSink: Send + Sync + 'static {
    async fn write(&self, clinic: Uuid, runs: &[ReadRun]) -> Result<()>;
}

enum Message {
    Read(Read),
    Flush(oneshot::Sender<()>),
}

/// Most rows (runs) of one clinic written in one transaction.
const BATCH: usize = 1024;

/// Most reads in one run (one row): about 70 bytes of detail each.
pub const RUN: usize = 1000;

/// How long the writer collects reads after the first one before writing them.
pub const LINGER: Duration = Duration::from_millis(20);

pub struct ReadAudit {
    tx: std::sync::Mutex<Option<mpsc::UnboundedSender<Message>>>,
    /// Ends the writer's wait when a flush is queued.
    flush_now: Arc<tokio::sync::Notify>,
    task: tokio::sync::Mutex<Option<tokio::task::JoinHandle<()>>>,
}

impl ReadAudit {
    /// Starts the writer; it collects reads for `linger` ([`LINGER`] in the service).
    pub fn start<S: ReadSink>(sink: Arc<S>, linger: Duration) -> ReadAudit {
        let (tx, rx) = mpsc::unbounded_channel();
        let flush_now = Arc::new(tokio::sync::Notify::new());
        let task = tokio::spawn(writer(sink, rx, flush_now.clone(), linger));
        ReadAudit {
            tx: std::sync::Mutex::new(Some(tx)),
            flush_now,
            task: tokio::sync::Mutex::new(Some(task)),
        }
    }

    fn send(&self, m: Message) -> Result<()> {
        self.tx
            .lock()
            .expect("lock")
            .as_ref()
            .and_then(|tx| tx.send(m).ok())
            .ok_or_else(|| StorageError::Unavailable("shutting down".into()))
    }

    pub fn record(&self, clinic: Uuid, actor: &Actor, action: &str, resource: &str) -> Result<()> {
        self.send(Message::Read(Read {
            clinic,
            at: now(),
            actor: actor.clone(),
            action: action.to_string(),
            resource: resource.to_string(),
        }))
    }

    /// Wait until everything recorded so far is committed.
    pub async fn flush(&self) -> Result<()> {
        let (done, wait) = oneshot::channel();
        self.send(Message::Flush(done))?;
        self.flush_now.notify_one();
        wait.await
            .map_err(|_| StorageError::Unavailable("audit writer stopped".into()))
    }

    /// Stop taking reads and write the rest.
    pub async fn close(&self) {
        self.tx.lock().expect("lock").take();
        if let Some(task) = self.task.lock().await.take() {
            let _ = task.await;
        }
    }
}

async fn writer<S: ReadSink>(
    sink: Arc<S>,
    mut rx: mpsc::UnboundedReceiver<Message>,
    flush_now: Arc<tokio::sync::Notify>,
    linger: Duration,
) {
    let mut batch = Vec::new();
    while let Some(first) = rx.recv().await {
        if !matches!(first, Message::Flush(_)) {
            // Not polling the queue meanwhile: reads are queued without waking this task.
            tokio::select! {
                _ = tokio::time::sleep(linger) => {}
                _ = flush_now.notified() => {}
            }
        }
        batch.push(first);
        while let Ok(m) = rx.try_recv() {
            batch.push(m);
        }
        let mut by_clinic: BTreeMap<Uuid, Vec<Read>> = BTreeMap::new();
        let mut flushes = Vec::new();
        for m in batch.drain(..) {
            match m {
                Message::Read(r) => by_clinic.entry(r.clinic).or_default().push(r),
                Message::Flush(done) => flushes.push(done),
            }
        }
        for (clinic, reads) in by_clinic {
            for runs in runs(reads).chunks(BATCH) {
                if let Err(e) = sink.write(clinic, runs).await {
                    let lost: usize = runs.iter().map(ReadRun::read_count).sum();
                    tracing::error!(%clinic, error = %e, lost, "could not write read audit rows");
                }
            }
        }
        for done in flushes {
            let _ = done.send(());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::storage::Role;
    use std::sync::Mutex;

    /// Remembers each write: the clinic and how many rows (runs).
    #[derive(Default)]
    struct Book(Mutex<Vec<(Uuid, usize)>>);

    #[async_trait]
    impl ReadSink for Book {
        async fn write(&self, clinic: Uuid, runs: &[ReadRun]) -> Result<()> {
            self.0.lock().unwrap().push((clinic, runs.len()));
            Ok(())
        }
    }

    fn actor() -> Actor {
        Actor {
            key_id: "key".into(),
            role: crate::storage::Role::Bridge,
            request_id: None,
        }
    }

    fn read(key: &str, role: Role, action: &str, resource: &str, k: usize) -> Read {
        Read {
            clinic: Uuid::nil(),
            at: format!("t{k}"),
            actor: Actor {
                key_id: key.into(),
                role,
                request_id: Some(format!("r{k}")),
            },
            action: action.into(),
            resource: resource.into(),
        }
    }

    #[test]
    fn identical_reads_are_one_run_that_keeps_every_time_and_request_id() {
        use Role::{Bridge, Clinician};
        let reads = vec![
            read("a", Bridge, "plan", "p/1", 0),
            read("a", Bridge, "plan", "p/2", 1),
            read("a", Bridge, "plan", "p/1", 2),
            read("b", Bridge, "plan", "p/1", 3),
            read("a", Clinician, "plan", "p/1", 4),
            read("a", Bridge, "read", "p/1", 5),
            read("a", Bridge, "plan", "p/1", 6),
        ];
        let runs = runs(reads);
        let firsts: Vec<&str> = runs.iter().map(|r| r.first.at.as_str()).collect();
        assert_eq!(
            firsts,
            ["t0", "t1", "t3", "t4", "t5"],
            "in order of first reads"
        );
        let sizes: Vec<usize> = runs.iter().map(ReadRun::read_count).collect();
        assert_eq!(sizes, [3, 1, 1, 1, 1]);
        assert_eq!(runs[0].first.actor.request_id.as_deref(), Some("r0"));
        let detail: serde_json::Value =
            serde_json::from_str(&runs[0].detail().expect("a run of three has detail")).unwrap();
        assert_eq!(
            detail,
            serde_json::json!({"reads": 3, "at": ["t0", "t2", "t6"], "request_id": ["r0", "r2", "r6"]})
        );
        assert!(
            runs[1..].iter().all(|r| r.detail().is_none()),
            "single reads"
        );
    }

    #[test]
    fn a_run_holds_at_most_run_reads() {
        let reads = (0..2 * RUN + 1)
            .map(|k| read("a", Role::Bridge, "plan", "p", k))
            .collect();
        let runs = runs(reads);
        let sizes: Vec<usize> = runs.iter().map(ReadRun::read_count).collect();
        assert_eq!(sizes, [RUN, RUN, 1]);
        assert_eq!(runs[1].first.at, format!("t{RUN}"));
        assert_eq!(runs[2].first.at, format!("t{}", 2 * RUN));
    }

    fn written(book: &Book) -> Vec<(Uuid, usize)> {
        let mut w = book.0.lock().unwrap().clone();
        w.sort();
        w
    }

    /// Bounds a wait that must end long before it (it does not time anything).
    async fn soon<T>(f: impl std::future::Future<Output = T>) -> T {
        tokio::time::timeout(Duration::from_secs(30), f)
            .await
            .expect("still waiting after 30 s")
    }

    #[tokio::test]
    async fn reads_of_a_window_are_one_write_per_clinic_and_a_flush_does_not_wait() {
        let book = Arc::new(Book::default());
        // A window far longer than the test: only a flush can end it.
        let audit = ReadAudit::start(book.clone(), Duration::from_secs(3600));
        let (a, b) = (Uuid::new_v4(), Uuid::new_v4());
        // Clinic a: BATCH + 10 different resources, one run each (two writes); clinic b: one
        // resource read again and again, one run.
        for i in 0..(BATCH + 10) {
            audit.record(a, &actor(), "plan", &format!("x{i}")).unwrap();
            if i % 2 == 0 {
                audit.record(b, &actor(), "plan", "y").unwrap();
            }
        }
        soon(audit.flush()).await.unwrap();
        let mut expected = vec![(a, BATCH), (a, 10), (b, 1)];
        expected.sort();
        assert_eq!(written(&book), expected);

        audit.record(b, &actor(), "plan", "y").unwrap();
        tokio::time::sleep(Duration::from_millis(50)).await;
        assert_eq!(written(&book).len(), 3, "written before its window ended");
        soon(audit.flush()).await.unwrap();
        assert_eq!(written(&book).len(), 4);
        soon(audit.close()).await;
    }

    #[tokio::test]
    async fn a_read_is_written_when_its_window_ends() {
        let book = Arc::new(Book::default());
        let audit = ReadAudit::start(book.clone(), Duration::from_millis(5));
        let clinic = Uuid::new_v4();
        audit.record(clinic, &actor(), "plan", "x").unwrap();
        soon(async {
            while written(&book).is_empty() {
                tokio::time::sleep(Duration::from_millis(1)).await;
            }
        })
        .await;
        assert_eq!(written(&book), vec![(clinic, 1)]);
        soon(audit.close()).await;
    }
}
