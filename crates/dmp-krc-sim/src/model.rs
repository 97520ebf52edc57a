//! The simulated KRC itself, without sockets: the FRI state machine, the arm and the
//! measurement it reports. The runtime ([`super::KrcSim`]) calls [`KrcModel::tick`] once per
//! cycle and [`KrcModel::on_command`] for every command datagram that arrives.

use super::config::SimConfig;
use super::playback::Playback;
use dmp_core::kinematics::{forward, jacobian};
use dmp_fri::frame::{from_frame, to_frame};
use dmp_fri::header::seq_newer;
use dmp_fri::{CmdFlags, Command, ControlMode, FriState, Measurement, Quality, SeqCounters};
use nalgebra::{SMatrix, Vector6};

/// Answers remembered for the answer rate, like the KRC's statistics window.
const WINDOW: usize = 100;

/// Something the simulated KRC did, by cycle.
#[derive(Debug, Clone, PartialEq)]
pub enum SimEvent {
    State {
        from: FriState,
        to: FriState,
    },
    /// A jump in the commanded motion: brakes closed, back to MON.
    InterpolationError {
        joint: usize,
        implied_rad_s: f64,
        limit_rad_s: f64,
    },
    /// Command flags changed while in CMD.
    FlagsChanged {
        from: u32,
        to: u32,
    },
    /// Quality fell below BAD in CMD: the KRC left command mode itself.
    QualityDrop(Quality),
    /// The configured drop to MON mid-motion.
    InjectedDropToMon,
    PlaybackStarted,
    PlaybackFinished,
}

/// A command datagram as the simulator received it, before any injected loss.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeenCommand {
    pub cycle: u64,
    pub seq: SeqCounters,
    /// The newest measurement counter sent when this command arrived.
    pub latest_sent: u16,
    pub state: FriState,
    pub flags: CmdFlags,
    pub jnt_pos: [f32; 7],
    pub cart_pos: [f32; 12],
    /// The joint position the KRC was holding when the command arrived (what a mirror of its
    /// real measurement says), rad.
    pub krc_cmd: [f32; 7],
    /// Discarded by the injected inbound loss.
    pub lost: bool,
    /// Executed as the KRC's new command (in CMD and answering the newest measurement).
    pub executed: bool,
}

/// The simulated controller and arm.
pub struct KrcModel {
    cfg: SimConfig,
    cycle: u64,
    state: FriState,
    seq: u16,
    /// Counter of the last measurement sent, once one was.
    last_sent: Option<u16>,
    /// The newest command counter received, reflected back.
    last_cmd_seq: u16,
    answered: bool,
    answers: [bool; WINDOW],
    answer_pos: usize,
    answers_filled: usize,
    miss_counter: u32,
    /// Measured joints.
    q: [f64; 7],
    /// The joint command being executed (the KRL's own in MON).
    q_cmd: [f64; 7],
    /// Cartesian mode: the commanded flange frame.
    cart_cmd: Option<nalgebra::Isometry3<f64>>,
    /// Cycle of the last command executed in CMD.
    last_cmd_cycle: u64,
    flags: CmdFlags,
    start_requested: bool,
    stop_requested: bool,
    cmd_cycles: u64,
    playback: Option<(Playback, u64)>,
    error: u16,
    last: Option<Measurement>,
    pub events: Vec<(u64, SimEvent)>,
    pub seen: Vec<SeenCommand>,
}

impl KrcModel {
    pub fn new(cfg: SimConfig) -> KrcModel {
        KrcModel {
            state: FriState::Off,
            seq: cfg.initial_seq,
            last_sent: None,
            last_cmd_seq: 0,
            answered: false,
            answers: [false; WINDOW],
            answer_pos: 0,
            answers_filled: 0,
            miss_counter: 0,
            q: cfg.initial_joints,
            q_cmd: cfg.initial_joints,
            cart_cmd: None,
            last_cmd_cycle: 0,
            flags: CmdFlags::default(),
            start_requested: false,
            stop_requested: false,
            cmd_cycles: 0,
            playback: None,
            error: 0,
            last: None,
            events: Vec::with_capacity(64),
            seen: Vec::with_capacity(1 << 16),
            cycle: 0,
            cfg,
        }
    }

    pub fn state(&self) -> FriState {
        self.state
    }

    pub fn cycle(&self) -> u64 {
        self.cycle
    }

    /// Measured joints, rad.
    pub fn joints(&self) -> [f64; 7] {
        self.q
    }

    /// Cycles of command mode so far, while in it.
    pub fn cmd_cycle(&self) -> Option<u64> {
        (self.state == FriState::Cmd).then_some(self.cmd_cycles)
    }

    pub fn miss_counter(&self) -> u32 {
        self.miss_counter
    }

    /// The newest measurement made.
    pub fn last_measurement(&self) -> Option<Measurement> {
        self.last
    }

    /// KRL `friStart`: enter CMD as soon as quality is at least OK.
    pub fn request_start(&mut self) {
        self.start_requested = true;
    }

    /// KRL `friStop`: back to MON.
    pub fn request_stop(&mut self) {
        self.stop_requested = true;
    }

    /// Starts playing `p` back from the current cycle (monitor mode only).
    pub fn start_playback(&mut self, p: Playback) {
        self.playback = Some((p, self.cycle));
        self.events.push((self.cycle, SimEvent::PlaybackStarted));
    }

    pub fn playing(&self) -> bool {
        self.playback.is_some()
    }

    /// Share of the last measurements answered in time.
    pub fn answer_rate(&self) -> f64 {
        if self.answers_filled == 0 {
            return 0.0;
        }
        self.answers[..self.answers_filled]
            .iter()
            .filter(|&&a| a)
            .count() as f64
            / self.answers_filled as f64
    }

    pub fn quality(&self) -> Quality {
        let r = self.answer_rate();
        let m = &self.cfg.quality;
        if self.answers_filled < 10 {
            // Too few packets to judge: the KRC starts pessimistic.
            return Quality::Bad;
        }
        if r >= m.perfect_from {
            Quality::Perfect
        } else if r >= m.ok_from {
            Quality::Ok
        } else if r >= m.bad_from {
            Quality::Bad
        } else {
            Quality::Unacceptable
        }
    }

    fn set_state(&mut self, to: FriState) {
        if to != self.state {
            self.events.push((
                self.cycle,
                SimEvent::State {
                    from: self.state,
                    to,
                },
            ));
            if to == FriState::Cmd {
                self.cmd_cycles = 0;
                self.last_cmd_cycle = self.cycle;
                self.cart_cmd = Some(forward(&self.q_cmd));
                self.error = 0;
            }
            self.state = to;
        }
    }

    /// Brakes: the arm stops where it is and the KRC leaves command mode.
    fn brake(&mut self, why: SimEvent) {
        self.events.push((self.cycle, why));
        self.q_cmd = self.q;
        self.error = 1;
        self.set_state(FriState::Mon);
    }

    /// One cycle: book the previous measurement's answer, move the state machine and the
    /// arm, and return the next measurement to send.
    pub fn tick(&mut self) -> Measurement {
        let dt = self.cfg.cycle_s;
        if self.last_sent.is_some() {
            self.answers[self.answer_pos] = self.answered;
            self.answer_pos = (self.answer_pos + 1) % WINDOW;
            self.answers_filled = (self.answers_filled + 1).min(WINDOW);
            if !self.answered {
                self.miss_counter += 1;
            }
        }
        self.answered = false;
        self.cycle += 1;

        match self.state {
            FriState::Off if self.cycle > self.cfg.open_after_cycles => {
                self.set_state(FriState::Mon)
            }
            FriState::Mon => {
                // The automatic friStart happens once, like one KRL `friStart()` call:
                // after an interpolation error or a drop the KRC stays in MON.
                if let Some(n) = self.cfg.start_after_cycles {
                    if self.cycle > self.cfg.open_after_cycles + n {
                        self.cfg.start_after_cycles = None;
                        self.start_requested = true;
                    }
                }
                if self.start_requested && self.quality() >= Quality::Ok && !self.playing() {
                    self.start_requested = false;
                    self.set_state(FriState::Cmd);
                }
            }
            FriState::Cmd => {
                self.cmd_cycles += 1;
                if self.stop_requested {
                    self.stop_requested = false;
                    self.set_state(FriState::Mon);
                } else if self
                    .cfg
                    .faults
                    .drop_to_mon_after_cmd_cycles
                    .is_some_and(|n| self.cmd_cycles > n)
                {
                    self.cfg.faults.drop_to_mon_after_cmd_cycles = None;
                    self.events.push((self.cycle, SimEvent::InjectedDropToMon));
                    self.set_state(FriState::Mon);
                } else if self.quality() < Quality::Bad {
                    let q = self.quality();
                    self.events.push((self.cycle, SimEvent::QualityDrop(q)));
                    self.set_state(FriState::Mon);
                }
            }
            FriState::Off => {}
        }

        // The arm.
        if let Some((p, started)) = &self.playback {
            let t = (self.cycle - started) as f64 * dt;
            let q = p.at(t);
            let done = t >= p.duration();
            self.q = q;
            self.q_cmd = q;
            if done {
                self.playback = None;
                self.events.push((self.cycle, SimEvent::PlaybackFinished));
            }
        } else {
            let alpha = 1.0 - (-dt / self.cfg.lag_s.max(1e-6)).exp();
            let cart = self.state == FriState::Cmd
                && self.cfg.control == ControlMode::CartesianImpedance
                && self.flags.contains(CmdFlags::CART_POS);
            match (cart, self.cart_cmd) {
                (true, Some(target)) => self.track_frame(&target, alpha),
                _ => {
                    for j in 0..7 {
                        self.q[j] += alpha * (self.q_cmd[j] - self.q[j]);
                    }
                }
            }
        }
        self.measurement()
    }

    /// Cartesian impedance, first order: move the flange a share `alpha` of the way to the
    /// commanded frame each cycle, through the damped pseudo-inverse of the Jacobian.
    fn track_frame(&mut self, target: &nalgebra::Isometry3<f64>, alpha: f64) {
        let current = forward(&self.q);
        let dp = target.translation.vector - current.translation.vector;
        let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
        let twist = Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z) * alpha;
        let j = jacobian(&self.q);
        let jjt = j * j.transpose() + SMatrix::<f64, 6, 6>::identity() * 1e-6;
        if let Some(inv) = jjt.try_inverse() {
            let dq = j.transpose() * (inv * twist);
            for k in 0..7 {
                self.q[k] += dq[k];
            }
        }
        self.q_cmd = self.q;
    }

    fn measurement(&mut self) -> Measurement {
        let mut m = Measurement::default();
        self.seq = if self.last_sent.is_some() {
            self.seq.wrapping_add(1)
        } else {
            self.seq
        };
        self.last_sent = Some(self.seq);
        m.seq = SeqCounters {
            send: self.seq,
            refl: self.last_cmd_seq,
        };
        let dt = self.cfg.cycle_s;
        m.timestamp = (self.cycle as f64 * dt) as f32;
        m.state = self.state;
        m.quality = self.quality();
        m.desired_msr_sample_time = dt as f32;
        m.desired_cmd_sample_time = dt as f32;
        m.answer_rate = self.answer_rate() as f32;
        m.miss_rate = 1.0 - m.answer_rate;
        m.miss_counter = self.miss_counter;
        m.power = if self.cfg.power_off { 0 } else { 0x7F };
        m.control = self.cfg.control;
        m.error = self.error;
        m.temperature = [35.0; 7];
        m.msr_jnt_pos = self.q.map(|v| v as f32);
        let off = self.cfg.fri_offset;
        m.cmd_jnt_pos = std::array::from_fn(|i| (self.q_cmd[i] as f32) - off[i]);
        m.cmd_jnt_pos_fri_offset = off;
        m.msr_cart_pos = to_frame(&forward(&self.q));
        let t = self.cmd_cycle().map(|k| k as f64 * dt);
        let force = self.cfg.push.force(t, &self.q);
        m.est_ext_tcp_ft = crate::push::PushConfig::tcp_ft(&force, &self.q);
        m.cmd_cart_pos = match (self.state, self.cart_cmd) {
            (FriState::Cmd, Some(f)) if self.cfg.control == ControlMode::CartesianImpedance => {
                to_frame(&f)
            }
            _ => to_frame(&forward(&self.q_cmd)),
        };
        let j = jacobian(&self.q);
        // Rows X Y Z RZ RY RX on the wire; the kinematics' rows are vx vy vz wx wy wz.
        for (row, src) in [0usize, 1, 2, 5, 4, 3].into_iter().enumerate() {
            for col in 0..7 {
                m.jacobian[row * 7 + col] = j[(src, col)] as f32;
            }
        }
        self.last = Some(m);
        m
    }

    /// A command arrived (already decoded). `lost`: the injected inbound loss drops it after
    /// it has been recorded.
    pub fn on_command(&mut self, c: &Command, lost: bool) {
        let latest = self.last_sent.unwrap_or(self.seq);
        let mut seen = SeenCommand {
            cycle: self.cycle,
            seq: c.seq,
            latest_sent: latest,
            state: self.state,
            flags: c.flags,
            jnt_pos: c.jnt_pos,
            cart_pos: c.cart_pos,
            krc_cmd: self.q_cmd.map(|v| v as f32),
            lost,
            executed: false,
        };
        if lost {
            self.seen.push(seen);
            return;
        }
        if seq_newer(c.seq.send, self.last_cmd_seq) || self.seen.is_empty() {
            self.last_cmd_seq = c.seq.send;
        }
        let answers_newest = c.seq.refl == latest;
        if answers_newest {
            self.answered = true;
        }
        match self.state {
            FriState::Cmd if answers_newest => {
                seen.executed = true;
                if c.flags != self.flags {
                    let (from, to) = (self.flags.0, c.flags.0);
                    self.brake(SimEvent::FlagsChanged { from, to });
                } else if self.cfg.control == ControlMode::CartesianImpedance
                    && self.flags.contains(CmdFlags::CART_POS)
                {
                    self.execute_frame(c);
                } else {
                    self.execute_joints(c);
                }
            }
            FriState::Cmd => {}
            _ => self.flags = c.flags,
        }
        self.seen.push(seen);
    }

    fn execute_joints(&mut self, c: &Command) {
        let elapsed = (self.cycle - self.last_cmd_cycle).max(1) as f64 * self.cfg.cycle_s;
        let sup = self.cfg.supervision;
        for j in 0..7 {
            let target = f64::from(c.jnt_pos[j]);
            let implied = (target - self.q_cmd[j]).abs() / elapsed;
            let limit = sup.limits.velocity_rad_s[j] * sup.jump_factor;
            if !target.is_finite() || implied > limit {
                self.brake(SimEvent::InterpolationError {
                    joint: j + 1,
                    implied_rad_s: implied,
                    limit_rad_s: limit,
                });
                return;
            }
        }
        self.q_cmd = c.jnt_pos.map(f64::from);
        self.last_cmd_cycle = self.cycle;
    }

    fn execute_frame(&mut self, c: &Command) {
        let elapsed = (self.cycle - self.last_cmd_cycle).max(1) as f64 * self.cfg.cycle_s;
        let target = from_frame(&c.cart_pos);
        let previous = self.cart_cmd.unwrap_or_else(|| forward(&self.q));
        let lin = (target.translation.vector - previous.translation.vector).norm() / elapsed;
        let ang = target.rotation.angle_to(&previous.rotation) / elapsed;
        let sup = self.cfg.supervision;
        if !lin.is_finite() || lin > sup.max_linear_m_s || ang > sup.max_angular_rad_s {
            self.brake(SimEvent::InterpolationError {
                joint: 0,
                implied_rad_s: lin.max(ang),
                limit_rad_s: sup.max_linear_m_s,
            });
            return;
        }
        self.cart_cmd = Some(target);
        self.last_cmd_cycle = self.cycle;
    }
}
