//! The real-time loop: one thread, one UDP socket, blocking receive, answer at once.
//!
//! Per datagram: [`Remote::on_datagram`] (the sender screened, the datagram decoded, the
//! measurement judged and answered), encode into a fixed buffer, send to the measurement's
//! source; only then are control messages taken
//! (`try_recv`), events handed on (`try_send`; progress dropped, never waited for, if the
//! HTTP side lags) and the snapshot updated (`try_lock`). The loop never blocks on anything
//! but its socket, and allocates nothing per cycle.
//!
//! Object updates for a live execution come on a second socket, non-blocking, read after the
//! answer: at most [`UPDATES_PER_CYCLE`] a cycle, each judged by the execution's gate
//! ([`Remote::on_update_datagram`]); the socket side does nothing else.
//!
//! The receive waits as [`super::wait`] does: blocked until `spin` before the next
//! measurement is due (one cycle after the last), then spinning. Its timeout, a
//! high-resolution one, is the missing-measurement watchdog. Only datagrams the loop answers
//! (the session's controller's) move the expected time and the watchdog: a sender that is
//! not answered can neither keep a silent session alive nor shift the loop's timing.

use super::latency::{Histogram, LatencySummary};
use super::messages::{Event, Snapshot, ToLoop};
use super::remote::Remote;
use super::session::LinkStats;
use super::wait::{self, Cadence, Expect, Stalls};
use dmp_fri::{RejectCounts, CMD_SIZE};
use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Object-update datagrams read a cycle at most: a flood on the update port delays no
/// answer to the KRC by more than this many reads.
pub const UPDATES_PER_CYCLE: usize = 4;

/// The loop's sockets, both bound.
pub struct Sockets {
    /// The KRC's.
    pub fri: UdpSocket,
    /// The tracker's object updates, if taken.
    pub updates: Option<UdpSocket>,
}

/// What the loop shares with the rest of the process.
#[derive(Default)]
pub struct LoopShared {
    pub snapshot: Mutex<Snapshot>,
    pub stats: Mutex<LoopStats>,
    pub stop: AtomicBool,
}

/// The loop's figures: answer latency (receive returned -> send returned), link counters,
/// refusals, events dropped because the HTTP side lagged.
#[derive(Clone, Default)]
pub struct LoopStats {
    pub latency: Histogram,
    /// The live executor's compute per cycle, over the live executions' cycles (a part of
    /// the answer latency).
    pub live_step: Histogram,
    pub link: LinkStats,
    pub rejected: RejectCounts,
    pub events_dropped: u64,
    /// Times the loop was not run while it spun for a measurement.
    pub stalls: Stalls,
}

impl LoopStats {
    pub fn latency_summary(&self) -> LatencySummary {
        self.latency.summary()
    }
}

/// How the loop waits for measurements.
#[derive(Debug, Clone, Copy)]
pub struct LoopTiming {
    /// Cycles without a measurement after which the watchdog fires.
    pub missing_cycles: u32,
    /// Busy-wait this long before a measurement is due (zero: block until it comes).
    pub spin: Duration,
}

/// Runs until `shared.stop`.
pub fn run(
    sockets: Sockets,
    mut remote: Remote,
    control: Receiver<ToLoop>,
    events: SyncSender<Event>,
    shared: Arc<LoopShared>,
    timing: LoopTiming,
) {
    let missing_cycles = timing.missing_cycles;
    let Sockets {
        fri: socket,
        updates,
    } = sockets;
    let nonblocking = socket
        .set_nonblocking(true)
        .and_then(|()| updates.as_ref().map_or(Ok(()), |u| u.set_nonblocking(true)));
    if let Err(e) = nonblocking {
        tracing::error!(error = %e, "the loop's sockets cannot be made non-blocking; the loop ends");
        return;
    }
    let mut update_buf = [0u8; dmp_wire::object_update::DATAGRAM_LEN + 1];
    let mut inbuf = [0u8; 2048];
    let mut out = [0u8; CMD_SIZE];
    let mut latency = Histogram::default();
    let mut backlog: Vec<Event> = Vec::with_capacity(256);
    let mut retry: Vec<Event> = Vec::with_capacity(256);
    let mut events_dropped = 0u64;
    let mut cycle = Duration::from_millis(10);
    let watchdog = |cycle: Duration| (cycle * missing_cycles.max(1)).max(Duration::from_millis(2));
    let mut give_up = Instant::now() + watchdog(cycle);
    let mut cadence = Cadence::default();
    let mut stalls = Stalls::default();
    let mut snapshot = Snapshot::default();
    let mut publish_every = 0u32;
    while !shared.stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        // Spin only for a measurement at most a cycle overdue: when the KRC stops sending, the
        // loop spins until the watchdog fires once, then blocks instead of burning its core.
        let due = cadence.next_due().filter(|d| now < *d + cycle);
        let expect = Expect::at(due, timing.spin, give_up.max(now));
        match wait::recv_from(&socket, &mut inbuf, expect, &mut stalls) {
            Ok((n, from)) => {
                let received = Instant::now();
                if let Some(c) = remote.on_datagram(from, &inbuf[..n]) {
                    c.encode(&mut out);
                    let _ = socket.send_to(&out, from);
                    latency.record(received.elapsed());
                    if let Some(t) = remote.cycle_s().filter(|t| *t <= 0.1) {
                        cycle = Duration::from_secs_f64(t);
                    }
                    cadence.arrived(received, cycle);
                    give_up = received + watchdog(cycle);
                }
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                remote.on_timeout(missing_cycles.max(1));
                give_up = Instant::now() + watchdog(cycle);
            }
            // A socket error is not a wait: do not spin on it.
            Err(_) => std::thread::sleep(Duration::from_micros(50)),
        }
        while let Ok(msg) = control.try_recv() {
            remote.apply(msg);
        }
        if let Some(u) = &updates {
            for _ in 0..UPDATES_PER_CYCLE {
                match u.recv_from(&mut update_buf) {
                    Ok((n, _)) => remote.on_update_datagram(&update_buf[..n]),
                    Err(_) => break,
                }
            }
        }
        // Older events first; progress may be dropped, nothing else is.
        std::mem::swap(&mut backlog, &mut retry);
        for e in retry.drain(..).chain(remote.drain_events()) {
            match events.try_send(e) {
                Ok(()) => {}
                Err(TrySendError::Full(e)) => {
                    if matches!(e, Event::Progress { .. }) || backlog.len() == backlog.capacity() {
                        events_dropped += 1;
                    } else {
                        backlog.push(e);
                    }
                }
                Err(TrySendError::Disconnected(_)) => {}
            }
        }
        remote.snapshot(&mut snapshot);
        if let Ok(mut s) = shared.snapshot.try_lock() {
            *s = snapshot;
        }
        publish_every += 1;
        if publish_every >= 100 {
            if let Ok(mut s) = shared.stats.try_lock() {
                publish_every = 0;
                publish(&mut s, &latency, &remote, events_dropped, stalls);
            }
        }
    }
    if let Ok(mut s) = shared.stats.lock() {
        publish(&mut s, &latency, &remote, events_dropped, stalls);
    }
}

/// The loop's figures into `s` (copied: no allocation in the loop).
fn publish(
    s: &mut LoopStats,
    latency: &Histogram,
    remote: &Remote,
    events_dropped: u64,
    stalls: Stalls,
) {
    s.latency.copy_from(latency);
    s.live_step.copy_from(&remote.live_step);
    s.link = remote.stats();
    s.rejected = remote.rejected;
    s.events_dropped = events_dropped;
    s.stalls = stalls;
}
