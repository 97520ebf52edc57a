//! Configuration of the simulated KRC, in small structs with the defaults a test wants.

use dmp_core::kinematics::JointLimits;
use dmp_fri::ControlMode;
use serde::{Deserialize, Serialize};
use std::net::SocketAddr;

/// Everything the simulator does, set before it starts.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Address to send from (the KRC's side). `127.0.0.1:0` picks a free port.
    pub bind: SocketAddr,
    /// Where the remote side listens (the bridge; `FRIHOST`/`FRISOCK` on a real KRC).
    pub remote: SocketAddr,
    /// Cycle of measurements and commands, seconds (KRL `friOpen(ms)`; 1-100 ms).
    pub cycle_s: f64,
    /// Stop by itself after this many cycles (`None`: until stopped).
    pub max_cycles: Option<u64>,
    /// Cycles spent in OFF before `friOpen` takes the KRC to MON.
    pub open_after_cycles: u64,
    /// Request `friStart` automatically after this many cycles in MON (`None`: only
    /// through [`super::KrcSimHandle::request_start`]).
    pub start_after_cycles: Option<u64>,
    /// The arm's initial joint angles, rad.
    pub initial_joints: [f64; 7],
    /// Time constant of the first-order lag with which the arm follows its command, s.
    pub lag_s: f64,
    /// The controller the KRC reports and runs in command mode.
    pub control: ControlMode,
    /// `cmdJntPosFriOffset`: the KRC reports `cmdJntPos` less this, so a remote that
    /// mirrors without adding the offset commands a jump.
    pub fri_offset: [f32; 7],
    /// First `sendSeqCount` (set near 65535 to exercise the wrap).
    pub initial_seq: u16,
    /// Report power off (0) instead of all drives on.
    pub power_off: bool,
    pub supervision: Supervision,
    pub quality: QualityModel,
    pub faults: FaultConfig,
    /// The patient's force on the flange (none by default).
    pub push: super::push::PushConfig,
    /// A moving object sent to the bridge as update datagrams (none by default).
    pub objects: Option<super::objects::ObjectScript>,
    /// Scheduling of the simulator's thread: a real KRC is a real-time controller, so the
    /// benchmark gives the simulator SCHED_FIFO too, lest its own lateness count as the
    /// bridge's.
    pub realtime: dmp_rt::realtime::RealtimeConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            bind: "127.0.0.1:0".parse().expect("literal address"),
            remote: "127.0.0.1:49938".parse().expect("literal address"),
            cycle_s: 0.002,
            max_cycles: None,
            open_after_cycles: 5,
            start_after_cycles: None,
            initial_joints: [0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0],
            lag_s: 0.01,
            control: ControlMode::Position,
            fri_offset: [0.0; 7],
            initial_seq: 0,
            power_off: false,
            supervision: Supervision::default(),
            quality: QualityModel::default(),
            faults: FaultConfig::default(),
            push: super::push::PushConfig::default(),
            objects: None,
            realtime: dmp_rt::realtime::RealtimeConfig::default(),
        }
    }
}

/// What makes the simulated KRC raise an "FRI interpolation error": close the brakes, hold
/// the arm and fall back to MON.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Supervision {
    /// Joint velocity limits the commanded motion is held to (data-sheet values).
    pub limits: JointLimits,
    /// A joint command implying more than `jump_factor` times its velocity limit, over the
    /// time since the previous command received, is a jump. Measured over the time since
    /// the previous *received* command, a command lost on the way does not look like a
    /// jump; the remote's own next step does.
    pub jump_factor: f64,
    /// Cartesian mode: largest translation speed, m/s, and rotation speed, rad/s.
    pub max_linear_m_s: f64,
    pub max_angular_rad_s: f64,
}

impl Default for Supervision {
    fn default() -> Self {
        Supervision {
            limits: JointLimits::default(),
            jump_factor: 1.0,
            max_linear_m_s: 1.0,
            max_angular_rad_s: 2.0,
        }
    }
}

/// How the simulated KRC grades the link from the share of measurements answered in time
/// over the last 100. A model, not KUKA's formula: it makes loss degrade quality the way
/// users of real robots report.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QualityModel {
    pub perfect_from: f64,
    pub ok_from: f64,
    pub bad_from: f64,
}

impl Default for QualityModel {
    fn default() -> Self {
        QualityModel {
            perfect_from: 0.98,
            ok_from: 0.6,
            bad_from: 0.3,
        }
    }
}

/// Faults injected on the loopback link, drawn from a seeded generator so a failing test
/// can be replayed.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FaultConfig {
    pub seed: u64,
    /// Probability that a measurement is not sent (lost on the way to the remote).
    pub loss_out: f64,
    /// Probability that a received command is discarded (lost on the way to the KRC);
    /// it is still recorded as seen, marked lost.
    pub loss_in: f64,
    /// Probability that a measurement is delayed by `delay_s`.
    pub delay: f64,
    pub delay_s: f64,
    /// Probability that a measurement is held back and sent after the next one.
    pub reorder: f64,
    /// Probability that a measurement is sent twice.
    pub duplicate: f64,
    /// Probability per cycle of an extra garbage datagram (random bytes, wrong id, wrong
    /// size field, undefined state).
    pub garbage: f64,
    /// Probability that a measurement goes out with bits flipped, in place of the real one
    /// (FRI 1.x has no checksum: the remote can catch it only by plausibility).
    pub bit_flip: f64,
    /// Bits flipped in such a measurement (default 1).
    pub bits_per_flip: u32,
    /// The bytes `[from, to)` of the measurement the flipped bits lie in (default the whole
    /// datagram; `[0, 444]` is every field the remote side uses).
    pub bit_flip_bytes: [usize; 2],
    /// Fall from CMD to MON after this many cycles in command mode (a fault mid-motion).
    pub drop_to_mon_after_cmd_cycles: Option<u64>,
}

impl Default for FaultConfig {
    fn default() -> Self {
        FaultConfig {
            seed: 1,
            loss_out: 0.0,
            loss_in: 0.0,
            delay: 0.0,
            delay_s: 0.0,
            reorder: 0.0,
            duplicate: 0.0,
            garbage: 0.0,
            bit_flip: 0.0,
            bits_per_flip: 1,
            bit_flip_bytes: [0, dmp_fri::MSR_SIZE],
            drop_to_mon_after_cmd_cycles: None,
        }
    }
}
