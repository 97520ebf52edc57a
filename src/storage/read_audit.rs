//! Audit rows for reads (plans, summaries), written in batches by one background task.
//!
//! A read changes nothing, so its audit row need not share a transaction with anything; writing
//! one transaction per plan would put a catalog write on the bridge's hot path and make every
//! plan of a clinic queue behind the others. The row's time is taken when the read happens.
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

use crate::storage::{now, Actor, Result, StorageError};
use async_trait::async_trait;
use std::collections::BTreeMap;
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

/// Where a backend writes the reads of one clinic, in one transaction.
#[async_trait]
pub trait ReadSink: Send + Sync + 'static {
    async fn write(&self, clinic: Uuid, reads: &[Read]) -> Result<()>;
}

enum Message {
    Read(Read),
    Flush(oneshot::Sender<()>),
}

/// Most reads of one clinic written in one transaction.
const BATCH: usize = 1024;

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
            for reads in reads.chunks(BATCH) {
                if let Err(e) = sink.write(clinic, reads).await {
                    tracing::error!(%clinic, error = %e, lost = reads.len(), "could not write read audit rows");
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
    use std::sync::Mutex;

    /// Remembers each write: the clinic and how many reads.
    #[derive(Default)]
    struct Book(Mutex<Vec<(Uuid, usize)>>);

    #[async_trait]
    impl ReadSink for Book {
        async fn write(&self, clinic: Uuid, reads: &[Read]) -> Result<()> {
            self.0.lock().unwrap().push((clinic, reads.len()));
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
        for i in 0..(BATCH + 10) {
            audit.record(a, &actor(), "plan", "x").unwrap();
            if i % 2 == 0 {
                audit.record(b, &actor(), "plan", "y").unwrap();
            }
        }
        soon(audit.flush()).await.unwrap();
        let mut expected = vec![(a, BATCH), (a, 10), (b, BATCH / 2 + 5)];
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
