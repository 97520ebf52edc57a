//! The robot bridge: the remote side of FRI next to the KRC, and the service's client.
//!
//! Two halves that never wait on each other:
//!
//! - the **real-time loop** ([`rt`], [`remote`]) on its own OS thread: one UDP socket,
//!   every measurement answered at once, the plan streamed through the safety guard;
//! - the **service side** ([`client`]) on a tokio runtime: polls the service for work,
//!   fetches and resamples plans, reports progress, uploads recordings.
//!
//! They talk through bounded channels ([`messages`]) that the loop only `try_`s.
//!
//! | file | contents |
//! |---|---|
//! | [`config`] | [`RemoteConfig`] and its parts: strategy, impedance, KRL convention, stream rules |
//! | [`plan`] | [`JointPlan`], resampling to the command cycle |
//! | [`source`] | a running execution's setpoints: a streamed plan or a live executor |
//! | [`session`] | [`session::Session`]: the peer lock, the KRC's counter, plausibility, when a session begins and ends; pure |
//! | [`remote`] | [`Remote`]: the per-measurement logic, pure |
//! | [`rt`] | the loop thread |
//! | [`latency`], [`realtime`], [`wait`] | from `dmp-rt`: the histogram, SCHED_FIFO and pinning, the block-then-spin wait |
//! | [`messages`] | what the halves exchange |
//! | [`client`] | the service client (polling; why in its doc) |
//! | [`link_report`] | the link's state and counters as reported to the service |
//! | [`cli`] | `dmp-bridge` (also `dmp-planner bridge`) |
//!
//! The crate depends on the FRI codec (`dmp-fri`), the kinematics of the core (`dmp-core`)
//! and the wire types (`dmp-wire`) only: the binary that runs next to the robot links no web
//! server, database driver or plotting library. The latency benchmark with the service under
//! load, which needs both, is the service's `dmp-planner bench-bridge`.

pub mod cli;
pub mod client;
pub mod config;
pub mod link_report;
pub mod messages;
pub mod plan;
pub mod remote;
pub mod rt;
pub mod session;
pub mod source;

pub use dmp_rt::{latency, realtime, wait};

pub use config::{ControlStrategy, ImpedanceConfig, KrlConvention, RemoteConfig, StreamConfig};
pub use messages::{AbortReason, Event, Progress, Sample, Snapshot, ToLoop};
pub use plan::{resample, JointPlan, PlanError};
pub use remote::Remote;
pub use rt::{LoopShared, LoopStats};
pub use session::{LinkState, LinkStats, PeerAddress, SessionConfig};
pub use source::{LiveRun, Next, Source, UpdateCounts};

use std::net::{SocketAddr, UdpSocket};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::sync::Arc;
use std::thread::JoinHandle;
use uuid::Uuid;

/// Control messages queued for the loop at most; more is a bug on the HTTP side.
const CONTROL_QUEUE: usize = 64;
/// Events queued for the HTTP side at most before progress events are dropped.
const EVENT_QUEUE: usize = 1024;

/// A running real-time loop.
pub struct BridgeLoop {
    addr: SocketAddr,
    updates_addr: Option<SocketAddr>,
    pub control: SyncSender<ToLoop>,
    pub events: Option<Receiver<Event>>,
    pub shared: Arc<LoopShared>,
    thread: Option<JoinHandle<()>>,
}

impl BridgeLoop {
    /// Binds `cfg.bind` and starts the loop thread.
    pub fn spawn(cfg: RemoteConfig) -> std::io::Result<BridgeLoop> {
        let invalid = |e: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, e);
        cfg.safety.validate().map_err(|e| invalid(e.to_string()))?;
        cfg.session.validate().map_err(|e| invalid(e.to_string()))?;
        let socket = UdpSocket::bind(cfg.bind)?;
        let addr = socket.local_addr()?;
        let updates = cfg.updates_bind.map(UdpSocket::bind).transpose()?;
        let updates_addr = updates.as_ref().map(UdpSocket::local_addr).transpose()?;
        let (control, control_rx) = sync_channel(CONTROL_QUEUE);
        let (events_tx, events) = sync_channel(EVENT_QUEUE);
        let shared = Arc::new(LoopShared::default());
        let missing_cycles = cfg.stream.missing_cycles_abort;
        let realtime = cfg.realtime;
        let remote = Remote::new(cfg);
        let thread = {
            let shared = shared.clone();
            std::thread::Builder::new()
                .name("fri-loop".into())
                .spawn(move || {
                    let timing = rt::LoopTiming {
                        missing_cycles,
                        spin: realtime::enter(&realtime, "the FRI loop"),
                    };
                    let sockets = rt::Sockets {
                        fri: socket,
                        updates,
                    };
                    rt::run(sockets, remote, control_rx, events_tx, shared, timing)
                })?
        };
        Ok(BridgeLoop {
            addr,
            updates_addr,
            control,
            events: Some(events),
            shared,
            thread: Some(thread),
        })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Where object updates are taken, if anywhere ([`RemoteConfig::updates_bind`]).
    pub fn updates_addr(&self) -> Option<SocketAddr> {
        self.updates_addr
    }

    /// Waits up to `timeout` for the end (succeeded or aborted) of execution `id`, passing over
    /// every other event; `None` when it did not end in time or the events were taken. For a
    /// caller that runs one execution at a time (commissioning a robot, tests); the service's
    /// client reads the events itself.
    pub fn wait_outcome(&self, id: Uuid, timeout: std::time::Duration) -> Option<Event> {
        let rx = self.events.as_ref()?;
        let deadline = std::time::Instant::now() + timeout;
        loop {
            let left = deadline.checked_duration_since(std::time::Instant::now())?;
            match rx.recv_timeout(left) {
                Ok(e @ (Event::Succeeded { id: i, .. } | Event::Aborted { id: i, .. }))
                    if i == id =>
                {
                    return Some(e)
                }
                Ok(_) => {}
                Err(_) => return None,
            }
        }
    }

    pub fn snapshot(&self) -> Snapshot {
        *self
            .shared
            .snapshot
            .lock()
            .unwrap_or_else(|e| e.into_inner())
    }

    /// Stops the loop and returns its figures.
    pub fn stop(mut self) -> LoopStats {
        self.halt()
    }

    /// Stops the loop thread (if running) and returns its final figures.
    pub fn halt(&mut self) -> LoopStats {
        dmp_rt::thread::stop(&self.shared.stop, &mut self.thread);
        self.shared
            .stats
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }
}

impl Drop for BridgeLoop {
    fn drop(&mut self) {
        dmp_rt::thread::stop(&self.shared.stop, &mut self.thread);
    }
}

/// The whole bridge: the loop, and, with a [`client::ServiceLink`], the service client on a
/// tokio runtime of its own thread (so it can run inside a test's runtime or a plain
/// process alike).
pub struct Bridge {
    pub rt_loop: BridgeLoop,
    stop_client: Option<tokio::sync::oneshot::Sender<()>>,
    client_thread: Option<JoinHandle<()>>,
}

impl Bridge {
    pub fn spawn(
        remote: RemoteConfig,
        link: Option<client::ServiceLink>,
    ) -> std::io::Result<Bridge> {
        let stream = remote.stream;
        let safety = remote.safety;
        let mut rt_loop = BridgeLoop::spawn(remote)?;
        let (stop_client, client_thread) = match link {
            None => (None, None),
            Some(link) => {
                let events = rt_loop.events.take().expect("events not taken yet");
                let c = client::Client::new(
                    link,
                    stream,
                    safety,
                    client::LoopHandles {
                        control: rt_loop.control.clone(),
                        events,
                        shared: rt_loop.shared.clone(),
                    },
                );
                let (tx, rx) = tokio::sync::oneshot::channel::<()>();
                let runtime = tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()?;
                let t = std::thread::Builder::new()
                    .name("bridge-client".into())
                    .spawn(move || {
                        runtime.block_on(c.run(async {
                            let _ = rx.await;
                        }))
                    })?;
                (Some(tx), Some(t))
            }
        };
        Ok(Bridge {
            rt_loop,
            stop_client,
            client_thread,
        })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.rt_loop.local_addr()
    }

    /// Stops the client, then the loop; returns the loop's figures.
    pub fn stop(mut self) -> LoopStats {
        if let Some(tx) = self.stop_client.take() {
            let _ = tx.send(());
        }
        if let Some(t) = self.client_thread.take() {
            let _ = t.join();
        }
        self.rt_loop.halt()
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        if let Some(tx) = self.stop_client.take() {
            let _ = tx.send(());
        }
        if let Some(t) = self.client_thread.take() {
            let _ = t.join();
        }
    }
}
