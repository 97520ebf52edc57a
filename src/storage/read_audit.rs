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
//! The writer waits [`LINGER`] after a window's first read and then takes the whole window:
//! under a burst of plans, one transaction per clinic every 20 ms instead of one per plan. A
//! crash loses at most the reads of that window, which were never acknowledged as audited to
//! anyone (the plans themselves were answered). A flush ends the wait at once.
//!
//! Identical reads of one window (same key, role, action and resource: a bridge planning the
//! same task again and again) are one row, a [`ReadRun`]: the row's time and request id are
//! the first read's, and its detail lists every read's time and request id, so nothing is lost.
//! A single read is a row of its own with no detail, as before. Why: a row costs the catalog a
//! B-tree insert of a few microseconds on the database's worker thread, which shares the cores
//! with the requests, and under a burst these writes were the largest part of the plans' tail
//! latency (README, "Service benchmark"); a run costs one insert however many reads it holds.
//! A run holds at most [`RUN`] reads, so that no row grows without bound.
//!
//! **Choice: a read joins its run when it is recorded**, in the [`Window`] under a lock: the
//! first read of a run is kept whole, a later one only appends its time and request id, as JSON
//! array elements, to the run's detail. So the writer's share of a window is to take it and
//! close each run's detail, a few copies, and not a pass that groups every read of the window
//! and encodes each read's strings. Why: that pass ran on one of the runtime's two worker
//! threads for a contiguous stretch every window, the requests queued on that worker waited
//! behind it, and with the read audits switched off the plans' p99 at one client halved
//! (README, "Service benchmark").

use crate::storage::{now, Actor, Result, StorageError};
use async_trait::async_trait;
use std::collections::{BTreeMap, HashMap};
use std::hash::{Hash, Hasher};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::{mpsc, oneshot, Notify};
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
    /// How many reads the run holds, the first included.
    count: usize,
    /// The later reads' times, each as `,"<time>"`: the tail of the detail's `at` array.
    later_at: Vec<u8>,
    /// The later reads' request ids, each as `,"<id>"` or `,null`.
    later_request_ids: Vec<u8>,
}

impl ReadRun {
    fn new(first: Read) -> Self {
        ReadRun {
            first,
            count: 1,
            later_at: Vec::new(),
            later_request_ids: Vec::new(),
        }
    }

    /// How many reads the run holds.
    pub fn read_count(&self) -> usize {
        self.count
    }

    /// Whether a read of `clinic` by `actor` would be identical to this run's.
    fn is_of(&self, clinic: Uuid, actor: &Actor, action: &str, resource: &str) -> bool {
        let f = &self.first;
        f.clinic == clinic
            && f.actor.key_id == actor.key_id
            && f.actor.role == actor.role
            && f.action == action
            && f.resource == resource
    }

    /// A later read of the run.
    fn push(&mut self, at: &str, request_id: Option<&str>) {
        self.count += 1;
        self.later_at.push(b',');
        json_string(&mut self.later_at, at);
        self.later_request_ids.push(b',');
        match request_id {
            Some(id) => json_string(&mut self.later_request_ids, id),
            None => self.later_request_ids.extend_from_slice(b"null"),
        }
    }

    /// The row's detail: none for a single read, else JSON text
    /// `{"reads":n,"at":[...],"request_id":[...]}` with every read's time and request id.
    pub fn detail(&self) -> Option<String> {
        (self.count > 1).then(|| {
            let first = &self.first;
            let mut d = Vec::with_capacity(
                64 + first.at.len() + self.later_at.len() + self.later_request_ids.len(),
            );
            d.extend_from_slice(format!("{{\"reads\":{},\"at\":[", self.count).as_bytes());
            json_string(&mut d, &first.at);
            d.extend_from_slice(&self.later_at);
            d.extend_from_slice(b"],\"request_id\":[");
            match &first.actor.request_id {
                Some(id) => json_string(&mut d, id),
                None => d.extend_from_slice(b"null"),
            }
            d.extend_from_slice(&self.later_request_ids);
            d.extend_from_slice(b"]}");
            String::from_utf8(d).expect("JSON text of strings is UTF-8")
        })
    }
}

/// `s` as a JSON string, quoted and escaped.
fn json_string(out: &mut Vec<u8>, s: &str) {
    serde_json::to_writer(&mut *out, s).expect("a string serialises");
}

/// The reads of the current window, grouped into runs as they are recorded.
#[derive(Default)]
struct Window {
    /// In the order of their first reads.
    runs: Vec<ReadRun>,
    /// The run that takes further identical reads, by the hash of what makes reads identical
    /// (a run whose hash another read shares without being identical starts no new reads:
    /// that read starts a run of its own, so a collision costs a row, never a wrong one).
    open: HashMap<u64, usize>,
    /// Closed for good: the audit is shutting down.
    closed: bool,
}

impl Window {
    fn add(&mut self, clinic: Uuid, actor: &Actor, action: &str, resource: &str, at: String) {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        (clinic, &actor.key_id, actor.role.as_str(), action, resource).hash(&mut h);
        let identity = h.finish();
        if let Some(&i) = self.open.get(&identity) {
            let run = &mut self.runs[i];
            if run.is_of(clinic, actor, action, resource) {
                run.push(&at, actor.request_id.as_deref());
                if run.count >= RUN {
                    self.open.remove(&identity);
                }
                return;
            }
        }
        self.open.insert(identity, self.runs.len());
        self.runs.push(ReadRun::new(Read {
            clinic,
            at,
            actor: actor.clone(),
            action: action.to_string(),
            resource: resource.to_string(),
        }));
    }

    fn take(&mut self) -> Vec<ReadRun> {
        self.open.clear();
        std::mem::take(&mut self.runs)
    }
}

/// The window, also if a thread panicked while holding it: the audit goes on recording rather
/// than failing every later read.
fn locked(window: &Mutex<Window>) -> std::sync::MutexGuard<'_, Window> {
    window.lock().unwrap_or_else(|e| e.into_inner())
}

/// Groups reads, in order, into runs as the window does (the tests' way in).
#[cfg(test)]
fn runs(reads: Vec<Read>) -> Vec<ReadRun> {
    let mut w = Window::default();
    for r in reads {
        w.add(r.clinic, &r.actor, &r.action, &r.resource, r.at);
    }
    w.take()
}

/// Where a backend writes runs of reads of one clinic, one row per run, in one transaction.
#[async_trait]
pub trait ReadSink: Send + Sync + 'static {
    async fn write(&self, clinic: Uuid, runs: &[ReadRun]) -> Result<()>;

    /// A whole window: every clinic's runs (at most [`BATCH`] each). By default one
    /// [`ReadSink::write`] per clinic ([`write_each`]); a backend whose clinics share a
    /// database may write them in one transaction.
    async fn write_window(&self, batches: &[(Uuid, &[ReadRun])]) {
        write_each(self, batches).await
    }
}

/// One [`ReadSink::write`] per clinic: a failure loses that clinic's reads of the window only,
/// and says so in the log.
pub async fn write_each<S: ReadSink + ?Sized>(sink: &S, batches: &[(Uuid, &[ReadRun])]) {
    for (clinic, runs) in batches {
        if let Err(e) = sink.write(*clinic, runs).await {
            let lost: usize = runs.iter().map(ReadRun::read_count).sum();
            tracing::error!(%clinic, error = %e, lost, "could not write read audit rows");
        }
    }
}

/// Most rows (runs) of one clinic written in one statement.
pub const BATCH: usize = 1024;

/// Most reads in one run (one row): about 70 bytes of detail each.
pub const RUN: usize = 1000;

/// How long the writer collects reads after the first one before writing them.
pub const LINGER: Duration = Duration::from_millis(20);

pub struct ReadAudit {
    window: Arc<Mutex<Window>>,
    /// Wakes the writer at a window's first read.
    first_read: Arc<Notify>,
    /// Flushes waiting for the writer; dropped when the audit closes.
    flushes: Mutex<Option<mpsc::UnboundedSender<oneshot::Sender<()>>>>,
    /// Ends the writer's wait when a flush is queued or the audit closes.
    flush_now: Arc<Notify>,
    task: tokio::sync::Mutex<Option<tokio::task::JoinHandle<()>>>,
}

impl ReadAudit {
    /// Starts the writer; it collects reads for `linger` ([`LINGER`] in the service).
    pub fn start<S: ReadSink>(sink: Arc<S>, linger: Duration) -> ReadAudit {
        let (tx, rx) = mpsc::unbounded_channel();
        let window = Arc::new(Mutex::new(Window::default()));
        let (first_read, flush_now) = (Arc::new(Notify::new()), Arc::new(Notify::new()));
        let task = tokio::spawn(writer(
            sink,
            Wake {
                window: window.clone(),
                first_read: first_read.clone(),
                flush_now: flush_now.clone(),
                flushes: rx,
            },
            linger,
        ));
        ReadAudit {
            window,
            first_read,
            flushes: Mutex::new(Some(tx)),
            flush_now,
            task: tokio::sync::Mutex::new(Some(task)),
        }
    }

    pub fn record(&self, clinic: Uuid, actor: &Actor, action: &str, resource: &str) -> Result<()> {
        let at = now();
        let mut window = locked(&self.window);
        if window.closed {
            return Err(StorageError::Unavailable("shutting down".into()));
        }
        let first = window.runs.is_empty();
        window.add(clinic, actor, action, resource, at);
        drop(window);
        if first {
            self.first_read.notify_one();
        }
        Ok(())
    }

    /// Wait until everything recorded so far is committed.
    pub async fn flush(&self) -> Result<()> {
        let (done, wait) = oneshot::channel();
        self.flushes
            .lock()
            .expect("lock")
            .as_ref()
            .and_then(|tx| tx.send(done).ok())
            .ok_or_else(|| StorageError::Unavailable("shutting down".into()))?;
        self.flush_now.notify_one();
        wait.await
            .map_err(|_| StorageError::Unavailable("audit writer stopped".into()))
    }

    /// Stop taking reads and write the rest.
    pub async fn close(&self) {
        locked(&self.window).closed = true;
        self.flushes.lock().expect("lock").take();
        self.flush_now.notify_one();
        if let Some(task) = self.task.lock().await.take() {
            let _ = task.await;
        }
    }
}

/// What the writer waits on, and the window it takes.
struct Wake {
    window: Arc<Mutex<Window>>,
    first_read: Arc<Notify>,
    flush_now: Arc<Notify>,
    flushes: mpsc::UnboundedReceiver<oneshot::Sender<()>>,
}

async fn writer<S: ReadSink>(sink: Arc<S>, mut wake: Wake, linger: Duration) {
    let mut waiting = Vec::new();
    let mut open = true;
    while open {
        tokio::select! {
            _ = wake.first_read.notified() => {
                // Collect the window's reads; a flush or the close ends the wait.
                tokio::select! {
                    _ = tokio::time::sleep(linger) => {}
                    _ = wake.flush_now.notified() => {}
                }
            }
            flush = wake.flushes.recv() => match flush {
                Some(done) => waiting.push(done),
                None => open = false,
            },
        }
        loop {
            match wake.flushes.try_recv() {
                Ok(done) => waiting.push(done),
                Err(mpsc::error::TryRecvError::Empty) => break,
                Err(mpsc::error::TryRecvError::Disconnected) => {
                    open = false;
                    break;
                }
            }
        }
        let runs = locked(&wake.window).take();
        let mut by_clinic: BTreeMap<Uuid, Vec<ReadRun>> = BTreeMap::new();
        for run in runs {
            by_clinic.entry(run.first.clinic).or_default().push(run);
        }
        let batches: Vec<(Uuid, &[ReadRun])> = by_clinic
            .iter()
            .flat_map(|(clinic, runs)| runs.chunks(BATCH).map(move |c| (*clinic, c)))
            .collect();
        if !batches.is_empty() {
            sink.write_window(&batches).await;
        }
        for done in waiting.drain(..) {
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
    async fn closing_writes_the_window_at_once_and_refuses_later_reads() {
        let book = Arc::new(Book::default());
        // A window far longer than the test: the close must end it.
        let audit = ReadAudit::start(book.clone(), Duration::from_secs(3600));
        let clinic = Uuid::new_v4();
        for _ in 0..3 {
            audit.record(clinic, &actor(), "plan", "x").unwrap();
        }
        soon(audit.close()).await;
        assert_eq!(written(&book), vec![(clinic, 1)], "one run of three");
        assert!(matches!(
            audit.record(clinic, &actor(), "plan", "x"),
            Err(StorageError::Unavailable(_))
        ));
        assert!(audit.flush().await.is_err());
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
