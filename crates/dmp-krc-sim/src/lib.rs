//! A simulated KUKA robot controller (KRC) for the bridge's tests and benchmark: it speaks
//! the real FRI 1.x wire format over UDP, so the bridge cannot tell it from a robot by the
//! bytes.
//!
//! It sends a measurement every cycle, walks OFF -> MON -> CMD as KRL's `friOpen` and
//! `friStart` would, integrates the commanded joints with a first-order lag, raises the
//! interpolation error (brakes, back to MON) on a jump, reports the flange frame by forward
//! kinematics, plays back a human-guided demonstration in monitor mode, and injects faults
//! (loss, delay, reordering, duplicates, flipped bits, garbage, a drop to MON mid-motion).
//!
//! | file | contents |
//! |---|---|
//! | [`config`] | [`SimConfig`] and its parts (supervision, quality model, faults) |
//! | [`model`] | [`KrcModel`]: state machine, arm, measurements; no sockets |
//! | [`faults`] | seeded fault injection |
//! | [`playback`] | recorded (CSV) or generated guided trajectories |
//! | [`push`] | the patient's force at the flange, reported in `estExtTcpFT` |
//! | [`objects`] | a moving object sent to the bridge as object-update datagrams |
//! | [`timing`] | send lateness and round trips measured from the actual sends |
//!
//! [`KrcSim::spawn`] runs it on its own thread; the `krc-sim` subcommand is a thin wrapper.
//! Every command datagram it receives is kept ([`SimReport::seen`]) so that tests can check
//! limits and sequence counters on exactly what reached the "robot".

pub mod cli;
pub mod config;
pub mod faults;
pub mod model;
pub mod objects;
pub mod playback;
pub mod push;
pub mod timing;

pub use config::{FaultConfig, QualityModel, SimConfig, Supervision};
pub use faults::Injected;
pub use model::{KrcModel, SeenCommand, SimEvent};
pub use objects::{ObjectPoint, ObjectScript};
pub use playback::{human_guided_reach, Playback, PlaybackError};
pub use push::{ForceSegment, PushConfig, Spring};
pub use timing::TimingReport;

use dmp_fri::header::seq_newer;
use dmp_fri::{Command, FriState, RejectCounts, MSR_SIZE};
use dmp_rt::wait::{self, Expect, Stalls};
use faults::{Fate, Faults};
use std::collections::VecDeque;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What the simulator saw and did, for assertions.
#[derive(Debug, Clone)]
pub struct SimReport {
    pub cycles: u64,
    pub state: FriState,
    pub joints: [f64; 7],
    pub miss_counter: u32,
    pub seen: Vec<SeenCommand>,
    pub events: Vec<(u64, SimEvent)>,
    pub rejected: RejectCounts,
    pub injected: Injected,
    /// Round trips from each measurement's actual send, answers later than a cycle, and how
    /// late the simulator itself sent.
    pub timing: TimingReport,
    /// Times the simulator's thread was not run while it spun (with `realtime.spin_us`).
    pub stalls: Stalls,
}

impl SimReport {
    /// Every violation of the header rules among the commands received: the remote's own
    /// counter must go up by exactly one per datagram (wrapping), and the reflected counter
    /// must be a measurement already sent, at most 100 cycles old. Empty when all is right.
    pub fn counter_errors(&self) -> Vec<String> {
        let mut errors = Vec::new();
        for (i, c) in self.seen.iter().enumerate() {
            if i > 0 {
                let prev = self.seen[i - 1].seq.send;
                if c.seq.send != prev.wrapping_add(1) {
                    errors.push(format!(
                        "command {i}: sendSeqCount {} after {prev}",
                        c.seq.send
                    ));
                }
            }
            if seq_newer(c.seq.refl, c.latest_sent) {
                errors.push(format!(
                    "command {i}: reflSeqCount {} is ahead of the newest measurement {}",
                    c.seq.refl, c.latest_sent
                ));
            } else if c.latest_sent.wrapping_sub(c.seq.refl) > 100 {
                errors.push(format!(
                    "command {i}: reflSeqCount {} is far behind the newest measurement {}",
                    c.seq.refl, c.latest_sent
                ));
            }
        }
        errors
    }

    /// Commands that answered an older measurement than the newest one sent.
    pub fn stale_answers(&self) -> usize {
        self.seen
            .iter()
            .filter(|c| c.seq.refl != c.latest_sent)
            .count()
    }

    pub fn interpolation_errors(&self) -> usize {
        self.events
            .iter()
            .filter(|(_, e)| matches!(e, SimEvent::InterpolationError { .. }))
            .count()
    }

    /// The cycles at which the state changed, in order.
    pub fn state_changes(&self) -> Vec<(u64, FriState, FriState)> {
        self.events
            .iter()
            .filter_map(|(c, e)| match e {
                SimEvent::State { from, to } => Some((*c, *from, *to)),
                _ => None,
            })
            .collect()
    }
}

struct Shared {
    model: Mutex<KrcModel>,
    timing: Mutex<timing::Timing>,
    stalls: Mutex<Stalls>,
    faults: Mutex<Faults>,
    rejected: Mutex<RejectCounts>,
    stop: AtomicBool,
}

/// A running simulator.
pub struct KrcSim {
    shared: Arc<Shared>,
    addr: SocketAddr,
    thread: Option<JoinHandle<()>>,
}

/// A clonable handle for driving a running simulator like an operator at the KCP.
#[derive(Clone)]
pub struct KrcSimHandle {
    shared: Arc<Shared>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl KrcSimHandle {
    pub fn state(&self) -> FriState {
        lock(&self.shared.model).state()
    }
    pub fn joints(&self) -> [f64; 7] {
        lock(&self.shared.model).joints()
    }
    pub fn request_start(&self) {
        lock(&self.shared.model).request_start();
    }
    pub fn request_stop(&self) {
        lock(&self.shared.model).request_stop();
    }
    pub fn start_playback(&self, p: Playback) {
        lock(&self.shared.model).start_playback(p);
    }
    pub fn playing(&self) -> bool {
        lock(&self.shared.model).playing()
    }
    pub fn cycle(&self) -> u64 {
        lock(&self.shared.model).cycle()
    }
    /// The newest measurement sent (as the model made it, before any injected fault): what a
    /// spoofer on the network could have captured.
    pub fn last_measurement(&self) -> Option<dmp_fri::Measurement> {
        lock(&self.shared.model).last_measurement()
    }
    /// A snapshot of everything seen so far.
    pub fn report(&self) -> SimReport {
        let m = lock(&self.shared.model);
        SimReport {
            cycles: m.cycle(),
            state: m.state(),
            joints: m.joints(),
            miss_counter: m.miss_counter(),
            seen: m.seen.clone(),
            events: m.events.clone(),
            rejected: *lock(&self.shared.rejected),
            injected: lock(&self.shared.faults).injected,
            timing: lock(&self.shared.timing).report(),
            stalls: *lock(&self.shared.stalls),
        }
    }
}

impl KrcSim {
    /// Binds `cfg.bind` and starts sending measurements to `cfg.remote` on a thread of its
    /// own.
    pub fn spawn(cfg: SimConfig) -> std::io::Result<KrcSim> {
        if !(cfg.cycle_s >= 0.0005 && cfg.cycle_s <= 0.1) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("cycle {} s is outside 0.5-100 ms", cfg.cycle_s),
            ));
        }
        let socket = UdpSocket::bind(cfg.bind)?;
        let addr = socket.local_addr()?;
        let shared = Arc::new(Shared {
            faults: Mutex::new(Faults::new(cfg.faults.clone())),
            model: Mutex::new(KrcModel::new(cfg.clone())),
            timing: Mutex::new(timing::Timing::new(Duration::from_secs_f64(cfg.cycle_s))),
            stalls: Mutex::new(Stalls::default()),
            rejected: Mutex::new(RejectCounts::default()),
            stop: AtomicBool::new(false),
        });
        let thread = {
            let shared = shared.clone();
            std::thread::Builder::new()
                .name("krc-sim".into())
                .spawn(move || run(socket, cfg, &shared))?
        };
        Ok(KrcSim {
            shared,
            addr,
            thread: Some(thread),
        })
    }

    /// The simulator's own address (the source of its measurements).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    pub fn handle(&self) -> KrcSimHandle {
        KrcSimHandle {
            shared: self.shared.clone(),
        }
    }

    /// Has it stopped by itself (`max_cycles`)?
    pub fn finished(&self) -> bool {
        self.thread.as_ref().is_none_or(|t| t.is_finished())
    }

    /// Stops the thread and returns the report.
    pub fn stop(mut self) -> SimReport {
        dmp_rt::thread::stop(&self.shared.stop, &mut self.thread);
        self.handle().report()
    }
}

impl Drop for KrcSim {
    fn drop(&mut self) {
        dmp_rt::thread::stop(&self.shared.stop, &mut self.thread);
    }
}

/// The simulator's loop: tick, send through the fault injector, receive until the next
/// deadline. Deadlines advance by exactly one cycle, so the rate does not drift. The wait
/// for answers blocks (woken by an answer, a delayed datagram's time or the deadline) and,
/// with `realtime.spin_us`, spins the last part of the cycle so the next measurement leaves
/// on time instead of when the thread is woken.
fn run(socket: UdpSocket, cfg: SimConfig, shared: &Shared) {
    let spin = dmp_rt::realtime::enter(&cfg.realtime, "krc-sim");
    if socket.set_nonblocking(true).is_err() {
        return;
    }
    timing::stamp_arrivals(&socket);
    let cycle = Duration::from_secs_f64(cfg.cycle_s);
    let mut out = [0u8; MSR_SIZE];
    let mut inbuf = [0u8; 2048];
    let mut pending: VecDeque<Delayed> = VecDeque::new();
    let mut deadline = Instant::now();
    let mut cycles = 0u64;
    let mut object_seq = 0u64;
    let mut stalls = Stalls::default();
    while !shared.stop.load(Ordering::Relaxed) {
        if cfg.max_cycles.is_some_and(|n| cycles >= n) {
            break;
        }
        cycles += 1;
        let (m, cmd_cycle) = {
            let mut model = lock(&shared.model);
            let m = model.tick();
            (m, model.cmd_cycle())
        };
        m.encode(&mut out);
        if let (Some(script), Some(k)) = (&cfg.objects, cmd_cycle) {
            if let Some(d) = script.datagram(k, cfg.cycle_s, object_seq + 1) {
                object_seq += 1;
                let _ = socket.send_to(&d, script.to);
            }
        }
        let now = Instant::now();
        {
            let mut faults = lock(&shared.faults);
            faults.flip(&mut out);
            if let Fate::Send { after, twice } = faults.outgoing(cycle) {
                let copies = if twice { 2 } else { 1 };
                for _ in 0..copies {
                    if after.is_zero() {
                        let _ = socket.send_to(&out, cfg.remote);
                        lock(&shared.timing).sent(m.seq.send, deadline, Instant::now());
                    } else {
                        insert_sorted(
                            &mut pending,
                            Delayed {
                                at: now + after,
                                seq: m.seq.send,
                                bytes: out.to_vec(),
                            },
                        );
                    }
                }
            }
            if let Some(g) = faults.garbage() {
                let _ = socket.send_to(&g, cfg.remote);
            }
        }
        *lock(&shared.stalls) = stalls;
        deadline += cycle;
        // If the thread fell behind by more than a cycle, do not try to catch up in a burst.
        let now = Instant::now();
        if deadline + cycle < now {
            deadline = now;
        }
        loop {
            let now = Instant::now();
            while pending.front().is_some_and(|d| d.at <= now) {
                let d = pending.pop_front().expect("checked");
                let _ = socket.send_to(&d.bytes, cfg.remote);
                // A delayed measurement's lateness is the fault injector's: book it on time.
                let now = Instant::now();
                lock(&shared.timing).sent(d.seq, now, now);
            }
            // The socket is read empty before the cycle ends: an answer already in it when the
            // simulator itself wakes late still counts as in time, as it would on a real KRC.
            let until = pending.front().map_or(deadline, |d| d.at.min(deadline));
            let expect = Expect::at(Some(deadline), spin, until);
            let read = wait::wait_for(&socket, expect, &mut stalls, || {
                timing::recv_stamped(&socket, &mut inbuf)
            });
            match read {
                Ok((n, arrived)) => match Command::decode(&inbuf[..n]) {
                    Ok(c) => {
                        lock(&shared.timing).answered(c.seq.refl, arrived);
                        let lost = lock(&shared.faults).incoming_lost();
                        lock(&shared.model).on_command(&c, lost);
                    }
                    Err(e) => lock(&shared.rejected).record(&e),
                },
                Err(e) => {
                    if Instant::now() >= deadline {
                        break;
                    }
                    if e.kind() != std::io::ErrorKind::TimedOut {
                        // A socket error is not a wait: do not spin on it.
                        std::thread::sleep(Duration::from_micros(50));
                    }
                }
            }
        }
    }
}

/// A measurement the fault injector holds back until `at`.
struct Delayed {
    at: Instant,
    seq: u16,
    bytes: Vec<u8>,
}

fn insert_sorted(q: &mut VecDeque<Delayed>, d: Delayed) {
    let pos = q.partition_point(|p| p.at <= d.at);
    q.insert(pos, d);
}
