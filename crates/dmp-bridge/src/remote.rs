//! The remote side of FRI, one measurement at a time, without sockets: [`Remote`] turns each
//! measurement into the command that answers it and into events for the HTTP side.
//!
//! - Not in command mode, or power off: mirror (`cmdJntPos + cmdJntPosFriOffset`, and the
//!   frame likewise), so the KRC holds still and `friStart` finds no jump.
//! - Entering command mode: the [`SafetyGuard`] begins from the mirrored position; with no
//!   execution the bridge holds it.
//! - Streaming: one setpoint per new measurement, from a plan or a live executor
//!   ([`super::source`]), a small start offset blended out, every setpoint through the
//!   guard. A lost measurement therefore delays the plan by one
//!   cycle rather than doubling a step.
//! - What is not a fresh, plausible measurement of the session's controller is never used
//!   ([`super::session`]): a datagram from another sender is not answered at all; a stale,
//!   off-stream or implausible measurement is answered with the current command, unchanged,
//!   and counted.
//! - Abort on CMD -> MON, power off, quality below the threshold, measurements missing, an
//!   implausible measurement, the end of the session (silence, `friClose`, a restarted
//!   controller), or a refused setpoint: stop streaming and hold the last accepted setpoint.
//!
//! Nothing here allocates per cycle: the plan arrives resampled, the recording buffer
//! reserved, and events go into a vector whose capacity is kept.

use super::config::{ControlStrategy, RemoteConfig};
use super::messages::{AbortReason, Event, Progress, Sample, Snapshot, ToLoop, Trace};
use super::session::{Admission, End, Hold, LinkStats, Session};
use super::source::{base_force, Next, Source, UpdateCounts};
use dmp_core::kinematics::forward;
use dmp_fri::frame::{position, to_frame};
use dmp_fri::wire::{narrow, widen};
use dmp_fri::{CmdFlags, Command, FriState, Measurement, RejectCounts, SafetyGuard};
use dmp_wire::TRACE_RATE_HZ;
use std::net::SocketAddr;
use uuid::Uuid;

/// A progress event every this many setpoints.
const PROGRESS_EVERY: usize = 50;

struct Pending {
    id: Uuid,
    source: Source,
    replan_asked: bool,
}

struct Running {
    id: Uuid,
    source: Source,
    /// Setpoints given so far.
    k: usize,
    offset: [f64; 7],
    blend: usize,
    progress: Progress,
    krc_miss0: u32,
    settle_cycles: u64,
    settling: bool,
    /// Cycles since the first setpoint, and every how many a trace sample is kept.
    cycles: u64,
    trace_every: u64,
    trace: Box<Trace>,
}

impl Running {
    /// The trace, handed over when the execution ends: with a live run's events and update
    /// counts (moved, not copied, in the cycle that ends it).
    fn end_trace(&mut self) -> Trace {
        let mut trace = std::mem::take(&mut *self.trace);
        if let Some(l) = self.source.live_mut() {
            trace.events = l.executor.take_events();
            trace.updates = Some(l.counts);
        }
        trace
    }
}

enum Job {
    Idle,
    Pending(Pending),
    Running(Running),
}

struct Recording {
    id: Uuid,
    buf: Vec<Sample>,
    started: bool,
    last_seq: u16,
    counted: u64,
    cycle_s: f64,
}

/// What the snapshot reports of the session's newest fresh measurement.
#[derive(Debug, Clone, Copy, Default)]
struct Newest {
    power: u16,
    msr_jnt_pos: [f32; 7],
    cmd_sample_time_s: f32,
    msr_sample_time_s: f32,
}

/// The remote side's state.
pub struct Remote {
    cfg: RemoteConfig,
    flags: CmdFlags,
    seq: u16,
    session: Session,
    /// `cmd` belongs to the current session: it may answer a measurement that is not used.
    answerable: bool,
    /// The mirrored joints of the session's previous fresh measurement.
    previous_mirror: Option<[f32; 7]>,
    newest: Newest,
    cmd: Command,
    guard: Option<SafetyGuard>,
    in_cmd: bool,
    job: Job,
    recording: Option<Recording>,
    missing: u32,
    events: Vec<Event>,
    /// Object updates that came with no live execution to apply them to.
    pub updates_without_execution: u64,
    /// The live executor's compute per cycle (its `step`), over every live cycle so far.
    pub live_step: dmp_rt::latency::Histogram,
    /// Datagrams from the peer (or, with no session, anyone) that were not measurements.
    pub rejected: RejectCounts,
}

fn max_abs_diff(a: &[f64; 7], b: &[f64; 7]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

impl Remote {
    pub fn new(cfg: RemoteConfig) -> Remote {
        let flags = match cfg.strategy {
            ControlStrategy::JointPosition => CmdFlags::JOINT_POSITION,
            ControlStrategy::CartesianImpedance => CmdFlags::CARTESIAN_IMPEDANCE,
        };
        let mut cmd = Command {
            flags,
            ..Command::default()
        };
        if cfg.strategy == ControlStrategy::CartesianImpedance {
            cmd.cart_stiffness = cfg.impedance.stiffness();
            cmd.cart_damping = cfg.impedance.damping();
        }
        if let Some(i) = cfg.krl.strategy_int_index.filter(|&i| i < 16) {
            cmd.krl.int[i] = match cfg.strategy {
                ControlStrategy::JointPosition => cfg.krl.joint_position_value,
                ControlStrategy::CartesianImpedance => cfg.krl.cartesian_impedance_value,
            };
        }
        Remote {
            seq: cfg.initial_seq,
            flags,
            session: Session::new(cfg.session, cfg.safety.limits),
            answerable: false,
            previous_mirror: None,
            newest: Newest::default(),
            cfg,
            cmd,
            guard: None,
            in_cmd: false,
            job: Job::Idle,
            recording: None,
            missing: 0,
            events: Vec::with_capacity(64),
            updates_without_execution: 0,
            live_step: dmp_rt::latency::Histogram::default(),
            rejected: RejectCounts::default(),
        }
    }

    /// The link's counters.
    pub fn stats(&self) -> LinkStats {
        self.session.stats
    }

    /// The session keeper (peer, state, quality).
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// The measurement cycle of the running session, s.
    pub fn cycle_s(&self) -> Option<f64> {
        let t = f64::from(self.newest.msr_sample_time_s);
        (self.session.live() && t > 0.0).then_some(t)
    }

    /// Writes the link's state into `out` (no allocation).
    pub fn snapshot(&self, out: &mut Snapshot) {
        let live = self.session.live();
        let n = if live { self.newest } else { Newest::default() };
        *out = Snapshot {
            link: self.session.state(),
            quality: self.session.quality(),
            peer: self.session.peer(),
            last_foreign: self.session.last_foreign(),
            power: n.power,
            msr_jnt_pos: n.msr_jnt_pos,
            cmd_sample_time_s: n.cmd_sample_time_s,
            msr_sample_time_s: n.msr_sample_time_s,
            counters: self.session.stats,
        };
    }

    /// Events produced since the last drain.
    pub fn drain_events(&mut self) -> std::vec::Drain<'_, Event> {
        self.events.drain(..)
    }

    /// Is an execution pending or running?
    pub fn busy(&self) -> bool {
        !matches!(self.job, Job::Idle)
    }

    pub fn in_command_mode(&self) -> bool {
        self.in_cmd
    }

    /// The answer to datagram `bytes` from `from`; `None` when it is not answered: from
    /// another sender than the session's controller, not a measurement, a counter off the
    /// stream, or anything not used before this session has a command of its own.
    pub fn on_datagram(&mut self, from: SocketAddr, bytes: &[u8]) -> Option<&Command> {
        if !self.session.screen(from) {
            return None;
        }
        match Measurement::decode(bytes) {
            Ok(m) => self.on_measurement(from, &m),
            Err(e) => {
                self.rejected.record(&e);
                self.session.rejected();
                None
            }
        }
    }

    /// The answer to measurement `m` from `from` (see [`on_datagram`](Self::on_datagram)).
    pub fn on_measurement(&mut self, from: SocketAddr, m: &Measurement) -> Option<&Command> {
        let admission = self.session.admit(from, m);
        let ended = self.session.take_end();
        if let Some(end @ End::Restarted { .. }) = ended {
            self.end_session(end);
        }
        match admission {
            Admission::Foreign => return None,
            Admission::Hold(hold) => {
                self.missing = 0;
                if let Hold::Implausible(e) = hold {
                    if matches!(self.job, Job::Running(_)) {
                        let detail = format!("measurement {}: {e}", m.seq.send);
                        self.abort(AbortReason::ImplausibleMeasurement, Some(detail));
                    }
                }
                // An off-stream counter is not believed, so neither is an answer reflecting
                // it: the KRC would not take it as the answer to its newest measurement.
                if !self.answerable || hold == Hold::OffStream {
                    return None;
                }
            }
            Admission::Fresh { missed, .. } => {
                self.missing = 0;
                if let Job::Running(r) = &mut self.job {
                    r.progress.missed_cycles += u64::from(missed);
                }
                self.newest = Newest {
                    power: m.power,
                    msr_jnt_pos: m.msr_jnt_pos,
                    cmd_sample_time_s: m.desired_cmd_sample_time,
                    msr_sample_time_s: m.desired_msr_sample_time,
                };
                self.use_measurement(m);
                self.answerable = true;
                if let Some(end @ End::Closed) = ended {
                    self.end_session(end);
                }
            }
        }
        Some(self.answer(m.seq.send))
    }

    /// A fresh, plausible measurement of the session: the state machine and the command.
    fn use_measurement(&mut self, m: &Measurement) {
        let mirrored = m.mirrored_joints();
        if m.state == FriState::Cmd && m.power != 0 {
            // A recording needs monitor mode: one that began ends there, and one requested
            // while the KRC is already in command mode (a second session of a robot left in
            // CMD) fails at once instead of waiting for a MON that may never come.
            if let Some(r) = &self.recording {
                self.fail_recording(if r.started {
                    "left monitor mode"
                } else {
                    "the KRC is in command mode; a recording needs monitor mode (friStop)"
                });
            }
            if !self.in_cmd && !self.may_enter(m, &mirrored) {
                // Not yet: mirror, as outside command mode, until two measurements in a row
                // agree on the position the KRC holds.
                self.mirror(m);
            } else {
                if !self.in_cmd {
                    self.enter_command_mode(m);
                }
                self.command(m);
            }
        } else {
            self.leave_command_mode(m);
            self.mirror(m);
            self.record(m);
        }
        self.previous_mirror = Some(mirrored);
    }

    /// May command mode begin from `m`? Only when the previous measurement of the session
    /// mirrored the same position, up to one cycle's step of the guard: the KRC holds still
    /// at `friStart`, and the guard begins from this mirror, so a mirror that a flipped bit
    /// moved (yet plausibly) by more than the KRC tolerates in one cycle never becomes the
    /// first command. A session's first measurement therefore never begins command mode.
    fn may_enter(&self, m: &Measurement, mirrored: &[f32; 7]) -> bool {
        let Some(previous) = self.previous_mirror else {
            return false;
        };
        let max = self
            .cfg
            .safety
            .max_step(f64::from(m.desired_cmd_sample_time));
        (0..7).all(|j| (f64::from(mirrored[j]) - f64::from(previous[j])).abs() <= max[j])
    }

    /// The receive watchdog fired: `cycles` cycles passed with no measurement. Past the
    /// configured number the session is over.
    pub fn on_timeout(&mut self, cycles: u32) {
        self.session.timed_out();
        self.missing = self.missing.saturating_add(cycles);
        if self.missing > self.cfg.stream.missing_cycles_abort {
            self.session.end_silent();
            if let Some(end) = self.session.take_end() {
                self.end_session(end);
            }
        }
    }

    /// The session ended: whatever ran in it stops, and its command answers nothing more.
    fn end_session(&mut self, end: End) {
        let (reason, detail) = match end {
            End::Silent => (
                AbortReason::MeasurementsMissing,
                format!("no measurement for {} cycles", self.missing),
            ),
            End::Closed => (
                AbortReason::CommandModeLost,
                "the KRC closed FRI (friClose)".to_string(),
            ),
            End::Restarted { from } => (
                AbortReason::ControllerRestarted,
                format!("the KRC's counter restarted after {from}: a new session"),
            ),
        };
        if matches!(self.job, Job::Running(_)) {
            self.abort(reason, Some(detail));
        }
        self.drop_command_mode();
        self.fail_recording("the session with the KRC ended");
        self.answerable = false;
        self.previous_mirror = None;
    }

    /// A message from the HTTP side.
    pub fn apply(&mut self, msg: ToLoop) {
        match msg {
            ToLoop::Execute { id, plan } => match &mut self.job {
                Job::Running(r) if r.id != id => {
                    let running = r.id;
                    self.refuse_while_running(id, running);
                }
                Job::Running(_) => {}
                Job::Pending(p) if p.id == id => {
                    p.source = Source::plan(plan);
                    p.replan_asked = false;
                }
                _ => self.queue(id, Source::plan(plan)),
            },
            ToLoop::ExecuteLive { id, live } => match &self.job {
                Job::Running(r) if r.id != id => {
                    let running = r.id;
                    self.refuse_while_running(id, running);
                }
                Job::Running(_) => {}
                _ => self.queue(id, Source::Live(live)),
            },
            ToLoop::ObjectUpdate { datagram } => self.on_update_datagram(&datagram),
            ToLoop::Cancel { id } => {
                let matches = match &self.job {
                    Job::Pending(p) => p.id == id,
                    Job::Running(r) => r.id == id,
                    Job::Idle => false,
                };
                if matches {
                    self.abort(AbortReason::Cancelled, None);
                }
            }
            ToLoop::StartRecording { id, buffer } => {
                if self.recording.is_some() {
                    self.events.push(Event::RecordingFailed {
                        id,
                        reason: "another recording is running",
                    });
                } else {
                    self.recording = Some(Recording {
                        id,
                        buf: buffer,
                        started: false,
                        last_seq: 0,
                        counted: 0,
                        cycle_s: 0.0,
                    });
                }
            }
            ToLoop::StopRecording { id } => {
                if self.recording.as_ref().is_some_and(|r| r.id == id) {
                    let r = self.recording.take().expect("checked");
                    self.events.push(Event::Recorded { id, samples: r.buf });
                }
            }
        }
    }

    /// Execution `id` arrived while `running` runs: it is reported superseded, untouched.
    fn refuse_while_running(&mut self, id: Uuid, running: Uuid) {
        self.events.push(Event::Aborted {
            id,
            reason: AbortReason::Superseded,
            detail: Some(format!("execution {running} is running")),
            progress: Progress::default(),
            trace: Trace::default(),
        });
    }

    /// `id` waits for command mode with `source`; a pending execution it replaces is
    /// reported superseded.
    fn queue(&mut self, id: Uuid, source: Source) {
        let pending = Job::Pending(Pending {
            id,
            source,
            replan_asked: false,
        });
        if let Job::Pending(old) = std::mem::replace(&mut self.job, pending) {
            if old.id != id {
                self.events.push(Event::Aborted {
                    id: old.id,
                    reason: AbortReason::Superseded,
                    detail: Some(format!("replaced by execution {id}")),
                    progress: Progress::default(),
                    trace: Trace::default(),
                });
            }
        }
    }

    /// An object-update datagram for the live execution, pending or running (see
    /// [`dmp_wire::object_update`]): refused ones are counted and change nothing; one whose
    /// target the arm cannot take stops the execution with the executor's reason. Ignored
    /// when no live execution is there.
    pub fn on_update_datagram(&mut self, datagram: &[u8]) {
        let live = match &mut self.job {
            Job::Pending(p) => p.source.live_mut(),
            Job::Running(r) => r.source.live_mut(),
            Job::Idle => None,
        };
        let Some(live) = live else {
            self.updates_without_execution += 1;
            return;
        };
        if let Err((code, detail)) = live.on_update(datagram) {
            self.abort(AbortReason::Live(code), Some(detail));
        }
    }

    /// The object updates of the live execution there is, if any.
    pub fn update_counts(&self) -> Option<UpdateCounts> {
        let source = match &self.job {
            Job::Pending(p) => &p.source,
            Job::Running(r) => &r.source,
            Job::Idle => return None,
        };
        match source {
            Source::Live(l) => Some(l.counts),
            Source::Plan { .. } => None,
        }
    }

    fn answer(&mut self, refl: u16) -> &Command {
        self.cmd.seq.send = self.seq;
        self.cmd.seq.refl = refl;
        self.seq = self.seq.wrapping_add(1);
        &self.cmd
    }

    fn mirror(&mut self, m: &Measurement) {
        self.cmd.flags = self.flags;
        self.cmd.jnt_pos = m.mirrored_joints();
        self.cmd.cart_pos = m.mirrored_frame();
    }

    fn enter_command_mode(&mut self, m: &Measurement) {
        self.in_cmd = true;
        self.mirror(m);
        let cycle = f64::from(m.desired_cmd_sample_time);
        self.guard = match SafetyGuard::new(self.cfg.safety, cycle) {
            Ok(mut g) => g.begin(self.cmd.jnt_pos).ok().map(|_| g),
            Err(_) => None,
        };
    }

    fn drop_command_mode(&mut self) {
        self.in_cmd = false;
        if let Some(g) = &mut self.guard {
            g.end();
        }
    }

    fn leave_command_mode(&mut self, m: &Measurement) {
        if !self.in_cmd {
            return;
        }
        self.drop_command_mode();
        if matches!(self.job, Job::Running(_)) {
            let reason = if m.state != FriState::Cmd {
                AbortReason::CommandModeLost
            } else {
                AbortReason::PowerOff
            };
            let detail = format!("KRC state {} power {:#x}", m.state.as_str(), m.power);
            self.abort(reason, Some(detail));
        }
    }

    fn abort(&mut self, reason: AbortReason, detail: Option<String>) {
        let (id, progress, trace) = match std::mem::replace(&mut self.job, Job::Idle) {
            Job::Idle => return,
            Job::Pending(p) => (p.id, Progress::default(), Trace::default()),
            Job::Running(mut r) => (r.id, r.progress, r.end_trace()),
        };
        self.events.push(Event::Aborted {
            id,
            reason,
            detail,
            progress,
            trace,
        });
    }

    fn command(&mut self, m: &Measurement) {
        let quality_ok = m.quality >= self.cfg.stream.min_quality;
        let measured = widen(&m.msr_jnt_pos);
        let cmd_cycle = f64::from(m.desired_cmd_sample_time);
        let Some(guard) = &mut self.guard else {
            if self.busy() {
                let detail = format!("no safety guard for cycle {cmd_cycle} s");
                self.abort(AbortReason::SafetyLimit, Some(detail));
            }
            return;
        };
        let hold = guard.last().map(|q| widen(&q)).unwrap_or(measured);
        match &mut self.job {
            Job::Idle => {}
            Job::Pending(p) => {
                if !quality_ok {
                    return;
                }
                let cycle_matches = (p.source.cycle_s() - cmd_cycle).abs() < 1e-6;
                let start = p.source.start();
                let dist = max_abs_diff(&start, &hold);
                if cycle_matches && dist <= self.cfg.stream.start_tolerance_rad {
                    let Job::Pending(p) = std::mem::replace(&mut self.job, Job::Idle) else {
                        unreachable!("matched as pending");
                    };
                    let id = p.id;
                    let source = p.source;
                    let offset = std::array::from_fn(|j| hold[j] - start[j]);
                    let blend = ((self.cfg.stream.blend_s / cmd_cycle).round() as usize).max(1);
                    let trace_every = ((1.0 / (TRACE_RATE_HZ * cmd_cycle)).round() as u64).max(1);
                    let settle = (self.cfg.stream.settle_timeout_s / cmd_cycle).ceil() as usize;
                    let samples = (source.expected_len() + settle) / trace_every as usize + 2;
                    let trace = Box::new(Trace::with_capacity(samples));
                    self.job = Job::Running(Running {
                        id,
                        source,
                        k: 0,
                        offset,
                        blend,
                        progress: Progress::default(),
                        krc_miss0: m.miss_counter,
                        settle_cycles: 0,
                        settling: false,
                        cycles: 0,
                        trace_every,
                        trace,
                    });
                    self.events.push(Event::Started { id });
                    self.step_running(m);
                } else if p.source.replannable() && (self.cfg.stream.replan || !cycle_matches) {
                    if !p.replan_asked {
                        p.replan_asked = true;
                        let id = p.id;
                        self.events.push(Event::NeedsReplan { id, measured: hold });
                    }
                } else {
                    let detail = if cycle_matches {
                        format!("plan starts {dist:.4} rad from the measured pose")
                    } else {
                        format!(
                            "the movement was made for a cycle of {} s, the KRC's is {cmd_cycle} s",
                            p.source.cycle_s()
                        )
                    };
                    self.abort(AbortReason::StartMismatch, Some(detail));
                }
            }
            Job::Running(_) => {
                if !quality_ok {
                    let detail = format!(
                        "quality {} below {}",
                        m.quality.as_str(),
                        self.cfg.stream.min_quality.as_str()
                    );
                    self.abort(AbortReason::QualityBelowThreshold, Some(detail));
                } else {
                    self.step_running(m);
                }
            }
        }
    }

    /// One cycle of a running execution: the next setpoint through the guard, or the
    /// settling hold after the last one.
    fn step_running(&mut self, m: &Measurement) {
        let Job::Running(r) = &mut self.job else {
            return;
        };
        let Some(guard) = &mut self.guard else {
            return;
        };
        let last_sent = widen(&self.cmd.jnt_pos);
        let (err, tolerance) = match self.cfg.strategy {
            ControlStrategy::JointPosition => (
                max_abs_diff(&last_sent, &widen(&m.msr_jnt_pos)),
                self.cfg.stream.settle_tolerance_rad,
            ),
            ControlStrategy::CartesianImpedance => {
                let p = forward(&last_sent).translation.vector;
                let [x, y, z] = position(&m.msr_cart_pos);
                (
                    (p - nalgebra::Vector3::new(x, y, z)).norm(),
                    self.cfg.stream.settle_tolerance_m,
                )
            }
        };
        r.progress.tracking_error = err;
        r.progress.tracking_error_max = r.progress.tracking_error_max.max(err);
        if r.cycles % r.trace_every == 0 {
            let t = r.cycles as f64 * r.source.cycle_s();
            r.trace.push(t, last_sent, widen(&m.msr_jnt_pos));
        }
        r.cycles += 1;
        r.progress.krc_missed_answers = u64::from(m.miss_counter.wrapping_sub(r.krc_miss0));
        let w = 1.0 - (r.k as f64 / r.blend as f64).min(1.0);
        if !r.settling {
            // The source sees the measurement as it would without the start offset still
            // being blended out.
            let measured = widen(&m.msr_jnt_pos);
            let measured = std::array::from_fn(|j| measured[j] - w * r.offset[j]);
            let timed = matches!(r.source, Source::Live(_)).then(std::time::Instant::now);
            let next = r.source.next(measured, base_force(m));
            if let Some(began) = timed {
                self.live_step.record(began.elapsed());
            }
            match next {
                Next::Setpoint(p) => {
                    let target: [f64; 7] = std::array::from_fn(|j| p[j] + w * r.offset[j]);
                    let q = narrow(&target);
                    match guard.check(&q) {
                        Ok(()) => {
                            self.cmd.jnt_pos = q;
                            if self.cfg.strategy == ControlStrategy::CartesianImpedance {
                                self.cmd.cart_pos = to_frame(&forward(&widen(&q)));
                            }
                            r.k = r.source.accepted();
                            let expected = r.source.expected_len();
                            r.progress.fraction = (r.k as f64 / expected as f64).min(1.0);
                            if r.k % PROGRESS_EVERY == 0 {
                                let (id, progress) = (r.id, r.progress);
                                self.events.push(Event::Progress { id, progress });
                            }
                        }
                        Err(v) => {
                            let detail =
                                format!("setpoint {} of {}: {v}", r.k, r.source.expected_len());
                            self.abort(AbortReason::SafetyLimit, Some(detail));
                        }
                    }
                    return;
                }
                Next::Finished => {
                    r.settling = true;
                    r.progress.fraction = 1.0;
                }
                Next::Stopped { code, detail } => {
                    self.abort(AbortReason::Live(code), Some(detail));
                    return;
                }
            }
        }
        if r.settling {
            r.settle_cycles += 1;
            let settled = err <= tolerance;
            let waited = r.settle_cycles as f64 * r.source.cycle_s();
            if settled || waited >= self.cfg.stream.settle_timeout_s {
                let (id, progress) = (r.id, r.progress);
                let trace = r.end_trace();
                self.job = Job::Idle;
                self.events.push(if settled {
                    Event::Succeeded {
                        id,
                        progress,
                        trace,
                    }
                } else {
                    Event::Aborted {
                        id,
                        reason: AbortReason::NotSettled,
                        detail: Some(format!("did not settle: {err:.4} from the end")),
                        progress,
                        trace,
                    }
                });
            }
        }
    }

    fn record(&mut self, m: &Measurement) {
        let Some(rec) = &mut self.recording else {
            return;
        };
        if m.state != FriState::Mon {
            if rec.started {
                self.fail_recording("left monitor mode");
            }
            return;
        }
        if !rec.started {
            rec.started = true;
            rec.last_seq = m.seq.send;
            rec.cycle_s = f64::from(m.desired_msr_sample_time);
            let id = rec.id;
            self.events.push(Event::RecordingStarted { id });
        }
        // Time by counter: the f32 time stamp loses resolution after hours of uptime.
        rec.counted += u64::from(m.seq.send.wrapping_sub(rec.last_seq));
        rec.last_seq = m.seq.send;
        if rec.buf.len() < rec.buf.capacity() {
            rec.buf.push(Sample {
                t: rec.counted as f64 * rec.cycle_s,
                joints: m.msr_jnt_pos,
                frame: m.msr_cart_pos,
            });
        } else {
            let r = self.recording.take().expect("checked");
            self.events.push(Event::Recorded {
                id: r.id,
                samples: r.buf,
            });
        }
    }

    fn fail_recording(&mut self, reason: &'static str) {
        if let Some(r) = self.recording.take() {
            self.events
                .push(Event::RecordingFailed { id: r.id, reason });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::JointPlan;
    use dmp_fri::Quality;
    use std::sync::Arc;

    const KRC: SocketAddr =
        SocketAddr::new(std::net::IpAddr::V4(std::net::Ipv4Addr::LOCALHOST), 4000);

    fn msr(seq: u16, state: FriState, q: [f32; 7]) -> Measurement {
        Measurement::holding(seq, state, &widen(&q), 0.002)
    }

    fn remote() -> Remote {
        Remote::new(RemoteConfig {
            initial_seq: 65535,
            ..RemoteConfig::default()
        })
    }

    /// The answer to `m` from the KRC (every test measurement is answered).
    fn feed(r: &mut Remote, m: &Measurement) -> Command {
        *r.on_measurement(KRC, m).expect("answered")
    }

    const HOME: [f64; 7] = [0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0];

    /// A remote streaming a slow reach from HOME, its KRC in CMD at HOME with counters
    /// `1..=n`, the Started event drained.
    fn running(n: u16) -> Remote {
        let mut r = remote();
        let plan = JointPlan {
            cycle_s: 0.002,
            setpoints: (0..100)
                .map(|k| {
                    let mut p = HOME;
                    p[0] += 0.001 * k as f64;
                    p
                })
                .collect(),
        };
        r.apply(ToLoop::Execute {
            id: Uuid::new_v4(),
            plan: Arc::new(plan),
        });
        for s in 1..=n {
            feed(&mut r, &msr(s, FriState::Cmd, narrow(&HOME)));
        }
        assert!(r.drain_events().any(|e| matches!(e, Event::Started { .. })));
        r
    }

    #[test]
    fn counters_mirror_offset_and_krl_convention() {
        let mut r = remote();
        let mut m = msr(10, FriState::Mon, [0.1; 7]);
        m.cmd_jnt_pos_fri_offset = [0.01; 7];
        let c = feed(&mut r, &m);
        assert_eq!((c.seq.send, c.seq.refl), (65535, 10));
        assert_eq!(c.jnt_pos, [0.1f32 + 0.01; 7]);
        assert_eq!(c.flags, CmdFlags::JOINT_POSITION);
        assert_eq!(c.krl.int[15], 10);
        let c = feed(&mut r, &msr(11, FriState::Mon, [0.1005; 7]));
        assert_eq!((c.seq.send, c.seq.refl), (0, 11), "own counter wraps");
    }

    #[test]
    fn a_recording_asked_for_in_command_mode_fails_at_once() {
        let mut r = remote();
        let id = Uuid::new_v4();
        r.apply(ToLoop::StartRecording {
            id,
            buffer: Vec::with_capacity(10),
        });
        r.on_measurement(KRC, &msr(1, FriState::Cmd, [0.1; 7]));
        let events: Vec<_> = r.drain_events().collect();
        assert!(
            matches!(
                events.as_slice(),
                [Event::RecordingFailed { id: failed, reason }] if *failed == id && reason.contains("command mode")
            ),
            "{events:?}"
        );
    }

    #[test]
    fn stale_measurements_are_answered_unchanged_and_gaps_counted() {
        let mut r = remote();
        feed(&mut r, &msr(5, FriState::Mon, [0.1; 7]));
        let c = feed(&mut r, &msr(7, FriState::Mon, [0.101; 7]));
        assert_eq!(r.stats().missed, 1);
        let stale = feed(&mut r, &msr(6, FriState::Mon, [0.9; 7]));
        assert_eq!(r.stats().stale, 1);
        assert_eq!(
            stale.jnt_pos, c.jnt_pos,
            "an overtaken measurement changes nothing"
        );
        assert_eq!(stale.seq.refl, 6);
        assert_eq!(stale.seq.send, c.seq.send.wrapping_add(1));
        // Three lost in a row: the first after them is not answered (its counter is not
        // believed yet), the second confirms the gap.
        assert!(r
            .on_measurement(KRC, &msr(11, FriState::Mon, [0.102; 7]))
            .is_none());
        let c = feed(&mut r, &msr(12, FriState::Mon, [0.102; 7]));
        assert_eq!(c.jnt_pos, [0.102; 7]);
        assert_eq!(r.stats().missed, 1 + 3);
    }

    #[test]
    fn other_senders_are_not_answered_and_change_nothing() {
        let mut r = remote();
        let q = [0.0f32, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0];
        let c = feed(&mut r, &msr(1, FriState::Mon, q));
        let spoofer: SocketAddr = "127.0.0.1:5000".parse().unwrap();
        let mut far = q;
        far[0] += 0.3;
        let mut bytes = [0u8; dmp_fri::MSR_SIZE];
        msr(30001, FriState::Mon, far).encode(&mut bytes);
        for _ in 0..10 {
            assert!(r.on_datagram(spoofer, &bytes).is_none());
        }
        // Garbage from it is not even read.
        assert!(r.on_datagram(spoofer, b"junk").is_none());
        assert_eq!(r.rejected.total(), 0);
        let next = feed(&mut r, &msr(2, FriState::Mon, q));
        assert_eq!(next.jnt_pos, c.jnt_pos);
        assert_eq!(
            next.seq.send,
            c.seq.send.wrapping_add(1),
            "no answer went out"
        );
        let mut snap = Snapshot::default();
        r.snapshot(&mut snap);
        assert_eq!(
            (snap.counters.foreign, snap.last_foreign),
            (11, Some(spoofer))
        );
        assert_eq!((snap.peer, snap.msr_jnt_pos), (Some(KRC), q));
    }

    #[test]
    fn an_implausible_measurement_stops_a_running_execution_and_is_never_mirrored() {
        let mut r = running(9);
        let qf = narrow(&HOME);
        let held = r.cmd.jnt_pos;
        let mut jump = qf;
        jump[1] += 0.3;
        let mut bad = msr(10, FriState::Cmd, jump);
        bad.cmd_jnt_pos = jump;
        let c = feed(&mut r, &bad);
        assert_eq!(
            c.jnt_pos, held,
            "the command is held, not the pose followed"
        );
        let events: Vec<_> = r.drain_events().collect();
        assert!(
            matches!(
                events.as_slice(),
                [Event::Aborted {
                    reason: AbortReason::ImplausibleMeasurement,
                    detail: Some(d),
                    ..
                }] if d.contains("joint 2")
            ),
            "{events:?}"
        );
        // In MON an implausible measurement is not mirrored either.
        let mut r = remote();
        let c = feed(&mut r, &msr(1, FriState::Mon, qf));
        let mut out = qf;
        out[0] = 3.1;
        assert_eq!(feed(&mut r, &msr(2, FriState::Mon, out)).jnt_pos, c.jnt_pos);
        assert_eq!(r.stats().implausible, 1);
        // And a session whose first measurement is a fault is not answered at all.
        let mut r = remote();
        assert!(r.on_measurement(KRC, &msr(1, FriState::Cmd, out)).is_none());
    }

    #[test]
    fn the_end_of_a_session_stops_what_ran_in_it() {
        let qf = narrow(&HOME);
        // Silence, friClose and a restarted counter, each mid-motion.
        for (end, reason) in [
            (0, AbortReason::MeasurementsMissing),
            (1, AbortReason::CommandModeLost),
            (2, AbortReason::ControllerRestarted),
        ] {
            let mut r = running(109);
            match end {
                0 => {
                    r.on_timeout(10);
                    r.on_timeout(10);
                }
                1 => {
                    // friStop, then friClose: three measurements in OFF.
                    feed(&mut r, &msr(110, FriState::Mon, qf));
                    for s in 111..114 {
                        feed(&mut r, &msr(s, FriState::Off, qf));
                    }
                }
                _ => {
                    // The first two of the new counter are not answered; the third is.
                    for s in 0..3 {
                        let answered = r.on_measurement(KRC, &msr(s, FriState::Mon, qf));
                        assert_eq!(answered.is_some(), s == 2);
                    }
                }
            }
            let events: Vec<_> = r.drain_events().collect();
            assert!(
                events
                    .iter()
                    .any(|e| matches!(e, Event::Aborted { reason: x, .. } if *x == reason)),
                "{reason:?}: {events:?}"
            );
            assert!(!r.in_command_mode());
            let mut snap = Snapshot::default();
            r.snapshot(&mut snap);
            if end < 2 {
                assert_eq!(snap.link, crate::LinkState::NoMeasurements);
                assert_eq!((snap.quality, snap.msr_sample_time_s), (None, 0.0));
            } else {
                assert_eq!(snap.link, crate::LinkState::Monitor);
                assert_eq!(snap.counters.resyncs, 1);
            }
        }
    }

    #[test]
    fn power_off_in_cmd_only_mirrors_and_aborts_a_running_execution() {
        let mut r = running(2);
        let qf = narrow(&HOME);
        let mut off = msr(3, FriState::Cmd, qf);
        off.power = 0;
        let c = feed(&mut r, &off);
        assert_eq!(c.jnt_pos, qf, "mirrors with power off");
        let events: Vec<_> = r.drain_events().collect();
        assert!(
            matches!(
                events.as_slice(),
                [Event::Aborted {
                    reason: AbortReason::PowerOff,
                    ..
                }]
            ),
            "{events:?}"
        );
    }

    #[test]
    fn quality_below_threshold_holds_the_last_setpoint() {
        let mut r = remote();
        let q = [0.0f64; 7];
        let plan = JointPlan {
            cycle_s: 0.002,
            setpoints: (0..100).map(|k| [0.001 * k as f64; 7]).collect(),
        };
        r.apply(ToLoop::Execute {
            id: Uuid::new_v4(),
            plan: Arc::new(plan),
        });
        let qf = q.map(|v| v as f32);
        for s in 1..20 {
            feed(&mut r, &msr(s, FriState::Cmd, qf));
        }
        let held = r.cmd.jnt_pos;
        // PERFECT -> OK (still streamed) -> BAD: one level a cycle, as the KRC's average moves.
        let mut ok = msr(20, FriState::Cmd, qf);
        ok.quality = Quality::Ok;
        feed(&mut r, &ok);
        let held = {
            assert_ne!(r.cmd.jnt_pos, held, "streamed at OK");
            r.cmd.jnt_pos
        };
        let mut bad = msr(21, FriState::Cmd, qf);
        bad.quality = Quality::Bad;
        let c = feed(&mut r, &bad);
        assert_eq!(c.jnt_pos, held);
        assert!(r.drain_events().any(|e| matches!(
            e,
            Event::Aborted {
                reason: AbortReason::QualityBelowThreshold,
                ..
            }
        )));
        // And nothing moves afterwards.
        let c = feed(&mut r, &msr(22, FriState::Cmd, qf));
        assert_eq!(c.jnt_pos, held);
    }
}
