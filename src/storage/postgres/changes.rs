//! How a change made through one replica reaches the caches of every replica: PostgreSQL's
//! LISTEN/NOTIFY, on one connection per replica.
//!
//! Each replica caches verified keys and the current models of tasks (`super::Caches`), so a
//! plan costs the database nothing. Triggers (`migrations/postgres/0006_changes.sql`) notify
//! channel [`CHANGES`] when a key is revoked, a model stored or a patient erased, whoever does
//! it (a replica, `dmp-planner migrate`, an operator's own SQL): the payload names what
//! changed, and every replica's listener drops it from its caches.
//!
//! **A write returns once every replica has dropped what it changed.** A write through the
//! service carries a token (`app.change`, set in its transaction, copied into the
//! notification by the trigger); each replica acknowledges the token on channel
//! [`REPLICAS`] once it has dropped the change, and the writer waits for the
//! acknowledgements of every replica it has heard from in the last [`PEER_TIMEOUT`], at most
//! [`ACK_DEADLINE`]. So a key revoked through one replica is refused by every other from the
//! revocation's answer on, and a relearn through one is what every other plans next.
//!
//! **A replica serves from its caches only while its listener is known to be working**: every
//! [`BEAT`] it sends a heartbeat over the listener's own connection, and its caches count as
//! fresh for [`FRESH`] after a heartbeat whose answer came back (PostgreSQL delivers the
//! notifications committed before it first, and they are applied before the heartbeat counts).
//! A listener whose connection is lost or stalls stops the caches within [`FRESH`] (the
//! replica then reads the database on every request); a reconnection empties them, since
//! notifications may have been missed in between. So even a change nobody waited for (an
//! operator's SQL, a write whose acknowledgements timed out) reaches every replica within
//! [`FRESH`] plus the delivery time, under the 1 s the README promises. The heartbeats also
//! tell every replica which others are alive, and [`FRESH`] < [`ACK_DEADLINE`] makes a writer
//! that gave up on a silent replica safe: that replica's caches went stale-proof first.

use crate::storage::Result;
use sqlx::postgres::{PgConnectOptions, PgListener, PgNotification, PgPoolOptions};
use std::collections::{HashMap, HashSet};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{oneshot, Notify};
use uuid::Uuid;

/// What the triggers notify: `<token> <what changed>`.
pub const CHANGES: &str = "dmp_changes";
/// What the replicas tell each other: `alive <replica>`, `ack <replica> <token>`,
/// `bye <replica>`.
pub const REPLICAS: &str = "dmp_replicas";
/// The listener's `application_name` (so an operator, or a test, can find its connection).
pub const LISTENER_NAME: &str = "dmp-planner changes";

/// Between two heartbeats.
pub const BEAT: Duration = Duration::from_millis(200);
/// How long after a confirmed heartbeat the caches may be used.
pub const FRESH: Duration = Duration::from_millis(600);
/// A replica not heard from for this long is not waited for.
pub const PEER_TIMEOUT: Duration = Duration::from_millis(1000);
/// Longest a write waits for the acknowledgements.
pub const ACK_DEADLINE: Duration = Duration::from_millis(1000);

/// One change, as a trigger notifies it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Change {
    /// A key revoked or removed; `clinic` is `None` for an admin key.
    Key { clinic: Option<Uuid>, id: String },
    /// A model stored for a task (upload or relearn).
    Model {
        clinic: Uuid,
        patient: Uuid,
        task: String,
    },
    /// A patient erased.
    Patient { clinic: Uuid, patient: Uuid },
}

/// The token and the change of a [`CHANGES`] payload (`-` is no token).
pub fn parse(payload: &str) -> Option<(Option<&str>, Change)> {
    let mut f = payload.split(' ');
    let token = f.next().filter(|t| *t != "-");
    let uuid = |s: Option<&str>| s.and_then(|s| Uuid::try_parse(s).ok());
    let change = match f.next()? {
        "key" => Change::Key {
            clinic: Some(uuid(f.next())?),
            id: f.next()?.to_string(),
        },
        "admin" => Change::Key {
            clinic: None,
            id: f.next()?.to_string(),
        },
        "model" => Change::Model {
            clinic: uuid(f.next())?,
            patient: uuid(f.next())?,
            task: f.next()?.to_string(),
        },
        "patient" => Change::Patient {
            clinic: uuid(f.next())?,
            patient: uuid(f.next())?,
        },
        _ => return None,
    };
    Some((token, change))
}

/// What the listener drops changes from.
pub trait Invalidate: Send + Sync + 'static {
    fn apply(&self, change: &Change);
    /// Everything (notifications may have been missed).
    fn clear(&self);
}

/// A write waiting for the replicas' acknowledgements of its token.
struct Waiter {
    /// The replicas to wait for, known once the writer's own notification came back (every
    /// replica heard from before it, in the order PostgreSQL delivers notifications).
    peers: Option<HashSet<u64>>,
    acked: HashSet<u64>,
    done: Option<oneshot::Sender<()>>,
}

#[derive(Default)]
struct State {
    /// Other replicas by id, with when they were last heard from.
    peers: HashMap<u64, Instant>,
    waiting: HashMap<String, Waiter>,
}

impl State {
    fn live(&self, now: Instant) -> HashSet<u64> {
        self.peers
            .iter()
            .filter(|(_, at)| now.duration_since(**at) < PEER_TIMEOUT)
            .map(|(id, _)| *id)
            .collect()
    }

    /// Release every waiter whose peers have all acknowledged (or fallen silent).
    fn release(&mut self, now: Instant) {
        let live = self.live(now);
        for w in self.waiting.values_mut() {
            let Some(peers) = &w.peers else { continue };
            if peers
                .iter()
                .all(|p| w.acked.contains(p) || !live.contains(p))
            {
                if let Some(done) = w.done.take() {
                    let _ = done.send(());
                }
            }
        }
    }
}

/// One replica's end of the protocol: its listener task, the heartbeat freshness its caches
/// go by, and the writes waiting for acknowledgements.
pub struct Changes {
    replica: u64,
    epoch: Instant,
    /// When the last confirmed heartbeat was sent, in nanoseconds since `epoch` (0: never).
    confirmed: AtomicU64,
    state: Mutex<State>,
    /// Told at each confirmed heartbeat (see [`Changes::ready`]).
    beat: Notify,
    stop: Notify,
    task: Mutex<Option<tokio::task::JoinHandle<()>>>,
}

/// A write's registration: its token, to set in the transaction, then [`Pending::wait`].
pub struct Pending {
    changes: Arc<Changes>,
    token: String,
    done: Option<oneshot::Receiver<()>>,
}

impl Pending {
    pub fn token(&self) -> &str {
        &self.token
    }

    /// Wait until every live replica has dropped the change (at most [`ACK_DEADLINE`]).
    pub async fn wait(mut self) {
        if let Some(done) = self.done.take() {
            if tokio::time::timeout(ACK_DEADLINE, done).await.is_err() {
                tracing::warn!(
                    token = %self.token,
                    "not every replica acknowledged a change within {ACK_DEADLINE:?}; their caches are not used until their listeners answer again"
                );
            }
        }
    }
}

impl Drop for Pending {
    fn drop(&mut self) {
        self.changes
            .state
            .lock()
            .expect("lock")
            .waiting
            .remove(&self.token);
    }
}

impl Changes {
    /// Start listening (on a connection of its own, as the login role: LISTEN and NOTIFY
    /// need no privilege) and dropping changes from `caches`.
    pub fn start(options: &PgConnectOptions, caches: Arc<dyn Invalidate>) -> Arc<Changes> {
        let changes = Arc::new(Changes {
            replica: rand::random::<u64>() >> 1,
            epoch: Instant::now(),
            confirmed: AtomicU64::new(0),
            state: Mutex::new(State::default()),
            beat: Notify::new(),
            stop: Notify::new(),
            task: Mutex::new(None),
        });
        // Two: a connection given up on (a stalled network) may take a while to close.
        let pool = PgPoolOptions::new()
            .max_connections(2)
            .min_connections(0)
            .acquire_timeout(Duration::from_secs(2))
            .idle_timeout(None)
            .max_lifetime(None)
            .connect_lazy_with(options.clone().application_name(LISTENER_NAME));
        let task = tokio::spawn(listen(changes.clone(), pool, caches));
        *changes.task.lock().expect("lock") = Some(task);
        changes
    }

    /// Wait (at most `timeout`) until the listener listens and its first heartbeat came
    /// back: before, the caches are not used, and a write would wait [`ACK_DEADLINE`] for a
    /// notification of its own that no listener receives. `false` if it did not in time.
    pub async fn ready(&self, timeout: Duration) -> bool {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let beat = self.beat.notified();
            if self.fresh() {
                return true;
            }
            if tokio::time::timeout_at(deadline, beat).await.is_err() {
                return self.fresh();
            }
        }
    }

    /// May the caches be used now?
    pub fn fresh(&self) -> bool {
        let confirmed = self.confirmed.load(Ordering::Acquire);
        confirmed != 0 && self.nanos().saturating_sub(confirmed) < FRESH.as_nanos() as u64
    }

    fn nanos(&self) -> u64 {
        (self.epoch.elapsed().as_nanos() as u64).max(1)
    }

    /// Register a write before it begins; its token goes into the transaction.
    pub fn expect(self: &Arc<Self>) -> Pending {
        let token = format!("{:016x}", rand::random::<u64>());
        let (tx, rx) = oneshot::channel();
        self.state.lock().expect("lock").waiting.insert(
            token.clone(),
            Waiter {
                peers: None,
                acked: HashSet::new(),
                done: Some(tx),
            },
        );
        Pending {
            changes: self.clone(),
            token,
            done: Some(rx),
        }
    }

    /// Stop listening and tell the other replicas not to wait for this one.
    pub async fn close(&self) {
        self.stop.notify_one();
        let task = self.task.lock().expect("lock").take();
        if let Some(task) = task {
            let _ = task.await;
        }
    }

    fn on_change(&self, token: Option<&str>) -> bool {
        let Some(token) = token else { return false };
        let mut state = self.state.lock().expect("lock");
        let now = Instant::now();
        let live = state.live(now);
        match state.waiting.get_mut(token) {
            // Our own write: from here on we know whom to wait for.
            Some(w) => {
                w.peers = Some(live);
                state.release(now);
                false
            }
            // Another replica's: acknowledge it.
            None => true,
        }
    }

    fn on_replica(&self, payload: &str) {
        let mut f = payload.split(' ');
        let (kind, id) = (f.next(), f.next().and_then(|s| s.parse::<u64>().ok()));
        let Some(id) = id.filter(|id| *id != self.replica) else {
            return;
        };
        let mut state = self.state.lock().expect("lock");
        let now = Instant::now();
        match kind {
            Some("alive") => {
                state.peers.insert(id, now);
            }
            Some("bye") => {
                state.peers.remove(&id);
            }
            Some("ack") => {
                state.peers.insert(id, now);
                if let Some(w) = f.next().and_then(|t| state.waiting.get_mut(t)) {
                    w.acked.insert(id);
                }
            }
            _ => return,
        }
        state.release(now);
    }
}

/// Sends `payload` to every replica; returns the server process of the connection it went
/// through. The listener reconnects by itself when its connection is lost, and a loss
/// noticed while its `try_recv` was cancelled by the heartbeat's timeout is never reported:
/// a new process is how the loop learns that it listens on a new session, which may have
/// missed notifications.
async fn notify(listener: &mut PgListener, payload: String) -> Result<i32> {
    let pid = sqlx::query_scalar("SELECT pg_backend_pid() FROM (SELECT pg_notify($1, $2)) n")
        .bind(REPLICAS)
        .bind(payload)
        .fetch_one(listener)
        .await?;
    Ok(pid)
}

/// Apply one notification; returns the token to acknowledge, if any.
fn handle(changes: &Changes, caches: &dyn Invalidate, n: &PgNotification) -> Option<String> {
    if n.channel() == REPLICAS {
        changes.on_replica(n.payload());
        return None;
    }
    match parse(n.payload()) {
        Some((token, change)) => {
            caches.apply(&change);
            let token = token.map(str::to_string);
            changes
                .on_change(token.as_deref())
                .then_some(token)
                .flatten()
        }
        None => {
            tracing::warn!(payload = n.payload(), "unknown change notification");
            None
        }
    }
}

async fn connect(pool: &sqlx::PgPool) -> Result<PgListener> {
    let mut listener = PgListener::connect_with(pool).await?;
    listener.ignore_pool_close_event(true);
    listener.listen_all([CHANGES, REPLICAS]).await?;
    Ok(listener)
}

/// The listener task: notifications as they come, a heartbeat every [`BEAT`].
async fn listen(changes: Arc<Changes>, pool: sqlx::PgPool, caches: Arc<dyn Invalidate>) {
    let alive = format!("alive {}", changes.replica);
    let mut listener: Option<PgListener> = None;
    // The server process the listener's session runs in, as the last heartbeat saw it.
    let mut session: Option<i32> = None;
    let mut next_beat = tokio::time::Instant::now();
    loop {
        let l = match listener.as_mut() {
            Some(l) => l,
            None => match connect(&pool).await {
                Ok(l) => {
                    // Whatever was cached before may have missed notifications.
                    caches.clear();
                    listener.insert(l)
                }
                Err(e) => {
                    tracing::warn!(error = %e, "change listener cannot connect; caches unused");
                    tokio::select! {
                        _ = changes.stop.notified() => break,
                        _ = tokio::time::sleep(BEAT) => continue,
                    }
                }
            },
        };
        let mut lost = false;
        let mut acks = Vec::new();
        tokio::select! {
            _ = changes.stop.notified() => break,
            received = tokio::time::timeout_at(next_beat, l.try_recv()) => match received {
                Ok(Ok(Some(n))) => acks.extend(handle(&changes, caches.as_ref(), &n)),
                // The connection was lost (and made again): changes may have been missed.
                Ok(Ok(None)) => {
                    caches.clear();
                    changes.confirmed.store(0, Ordering::Release);
                }
                Ok(Err(e)) => {
                    tracing::warn!(error = %e, "change listener lost its connection");
                    lost = true;
                }
                Err(_) => {
                    // A heartbeat: its answer comes after every notification committed
                    // before it, which are applied before the heartbeat counts.
                    let sent = changes.nanos();
                    next_beat = tokio::time::Instant::now() + BEAT;
                    match tokio::time::timeout(BEAT, notify(l, alive.clone())).await {
                        Ok(Ok(pid)) => {
                            while let Some(n) = l.next_buffered() {
                                acks.extend(handle(&changes, caches.as_ref(), &n));
                            }
                            if session.replace(pid) != Some(pid) {
                                // A session the loop did not see begin: what was cached
                                // before it may have missed notifications.
                                caches.clear();
                            }
                            changes.confirmed.store(sent, Ordering::Release);
                            changes.beat.notify_waiters();
                            let mut state = changes.state.lock().expect("lock");
                            state.release(Instant::now());
                        }
                        Ok(Err(e)) => {
                            tracing::warn!(error = %e, "change listener heartbeat failed");
                            lost = true;
                        }
                        Err(_) => lost = true,
                    }
                }
            }
        }
        if let Some(l) = listener.as_mut() {
            for token in acks {
                let ack = format!("ack {} {token}", changes.replica);
                if tokio::time::timeout(BEAT, notify(l, ack)).await.is_err() {
                    lost = true;
                    break;
                }
            }
        }
        if lost {
            changes.confirmed.store(0, Ordering::Release);
            caches.clear();
            listener = None;
        }
    }
    changes.confirmed.store(0, Ordering::Release);
    if let Some(mut l) = listener {
        let bye = format!("bye {}", changes.replica);
        let _ = tokio::time::timeout(BEAT, notify(&mut l, bye)).await;
    }
    pool.close().await;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn payloads_parse() {
        let c = Uuid::new_v4();
        let p = Uuid::new_v4();
        assert_eq!(
            parse(&format!("00ff model {c} {p} drinking")),
            Some((
                Some("00ff"),
                Change::Model {
                    clinic: c,
                    patient: p,
                    task: "drinking".into()
                }
            ))
        );
        assert_eq!(
            parse(&format!("- key {c} 0123456789abcdef")),
            Some((
                None,
                Change::Key {
                    clinic: Some(c),
                    id: "0123456789abcdef".into()
                }
            ))
        );
        assert_eq!(
            parse("- admin 0123"),
            Some((
                None,
                Change::Key {
                    clinic: None,
                    id: "0123".into()
                }
            ))
        );
        assert_eq!(
            parse(&format!("t patient {c} {p}")),
            Some((
                Some("t"),
                Change::Patient {
                    clinic: c,
                    patient: p
                }
            ))
        );
        assert_eq!(parse("t model not-a-uuid"), None);
        assert_eq!(parse("t other"), None);
    }

    #[test]
    fn a_write_is_released_when_its_peers_acknowledged_or_fell_silent() {
        let mut state = State::default();
        let t0 = Instant::now();
        state.peers.insert(1, t0);
        state.peers.insert(2, t0);
        let (tx, mut rx) = oneshot::channel();
        state.waiting.insert(
            "t".into(),
            Waiter {
                peers: Some([1, 2].into()),
                acked: [1].into(),
                done: Some(tx),
            },
        );
        state.release(t0);
        assert!(
            rx.try_recv().is_err(),
            "released before replica 2 acknowledged"
        );
        state.release(t0 + PEER_TIMEOUT);
        assert!(rx.try_recv().is_ok(), "a silent replica is not waited for");
    }
}
