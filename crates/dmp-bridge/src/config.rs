//! Configuration of the bridge, in small structs; every default is the documented one.

use dmp_fri::{Quality, SafetyConfig};
use serde::{Deserialize, Serialize};
use std::net::SocketAddr;

/// How the bridge commands the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlStrategy {
    /// `JNTPOS`: joint positions.
    JointPosition,
    /// `CARTPOS|TCPFT|CARTSTIFF|CARTDAMP`: the flange frame of the joint plan (forward
    /// kinematics) with the configured stiffness and damping.
    CartesianImpedance,
}

/// Stiffness and damping of Cartesian impedance mode. The defaults are the paper's values:
/// 2000 N/m and 0.7 Ns/m translational, 2000 Nm/rad and 0.7 Nms/rad rotational. (The KRC
/// reads damping as a normalised damping ratio, for which 0.7 is the usual value.)
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImpedanceConfig {
    pub translational_stiffness: f32,
    pub translational_damping: f32,
    pub rotational_stiffness: f32,
    pub rotational_damping: f32,
}

impl Default for ImpedanceConfig {
    fn default() -> Self {
        ImpedanceConfig {
            translational_stiffness: 2000.0,
            translational_damping: 0.7,
            rotational_stiffness: 2000.0,
            rotational_damping: 0.7,
        }
    }
}

impl ImpedanceConfig {
    /// `cartStiffness` (x y z, then the three rotations).
    pub fn stiffness(&self) -> [f32; 6] {
        let (t, r) = (self.translational_stiffness, self.rotational_stiffness);
        [t, t, t, r, r, r]
    }
    pub fn damping(&self) -> [f32; 6] {
        let (t, r) = (self.translational_damping, self.rotational_damping);
        [t, t, t, r, r, r]
    }
}

/// How the bridge tells the KRL program which strategy it uses: a common convention is
/// `intData[15]` = 10 joint position, 20 Cartesian impedance, 30 joint impedance. Kept as
/// configuration because every cell's KRL program has its own.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KrlConvention {
    /// The `intData` index written (0-based; `None` writes nothing).
    pub strategy_int_index: Option<usize>,
    pub joint_position_value: i32,
    pub cartesian_impedance_value: i32,
}

impl Default for KrlConvention {
    fn default() -> Self {
        KrlConvention {
            strategy_int_index: Some(15),
            joint_position_value: 10,
            cartesian_impedance_value: 20,
        }
    }
}

/// When to stop streaming, and how a plan must meet the arm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StreamConfig {
    /// Stream only while the KRC's quality is at least this (default OK); falling below
    /// aborts the execution.
    pub min_quality: Quality,
    /// Abort when no measurement arrived for this many cycles.
    pub missing_cycles_abort: u32,
    /// A plan may start at most this far (rad, any joint) from the mirrored position; the
    /// rest is blended out over `blend_s`. Farther: re-planned from the measured pose or
    /// refused (`replan`).
    pub start_tolerance_rad: f64,
    /// Time over which the small start offset is blended out, s.
    pub blend_s: f64,
    /// After the last setpoint, hold until every joint is this close to it (rad)...
    pub settle_tolerance_rad: f64,
    /// The same in Cartesian mode for the flange position, m.
    pub settle_tolerance_m: f64,
    /// ...or this long has passed, s.
    pub settle_timeout_s: f64,
    /// Re-plan from the measured pose when a plan does not start there (otherwise refuse).
    pub replan: bool,
}

impl Default for StreamConfig {
    fn default() -> Self {
        StreamConfig {
            min_quality: Quality::Ok,
            missing_cycles_abort: 10,
            start_tolerance_rad: 0.005,
            blend_s: 0.2,
            settle_tolerance_rad: 0.002,
            settle_tolerance_m: 0.002,
            settle_timeout_s: 2.0,
            replan: true,
        }
    }
}

/// The real-time side of the bridge: the UDP port and what it streams.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RemoteConfig {
    /// The port the KRC sends to (`FRISOCK`); 49938 by default.
    pub bind: SocketAddr,
    pub strategy: ControlStrategy,
    pub impedance: ImpedanceConfig,
    pub krl: KrlConvention,
    pub stream: StreamConfig,
    pub safety: SafetyConfig,
    /// Which controller is answered, and how counters and plausibility are judged.
    pub session: super::session::SessionConfig,
    /// First own `sendSeqCount` (tests set it near 65535 to exercise the wrap).
    pub initial_seq: u16,
    /// Longest recording, s (its buffer is reserved when the recording starts).
    pub max_recording_s: f64,
    /// SCHED_FIFO priority and CPU of the loop thread (none by default).
    pub realtime: super::realtime::RealtimeConfig,
    /// The UDP port a tracker sends a live execution's object updates to
    /// ([`dmp_wire::object_update`]); none by default (no updates taken).
    pub updates_bind: Option<SocketAddr>,
}

impl Default for RemoteConfig {
    fn default() -> Self {
        RemoteConfig {
            bind: "0.0.0.0:49938".parse().expect("literal address"),
            strategy: ControlStrategy::JointPosition,
            impedance: ImpedanceConfig::default(),
            krl: KrlConvention::default(),
            stream: StreamConfig::default(),
            safety: SafetyConfig::default(),
            session: super::session::SessionConfig::default(),
            initial_seq: 0,
            max_recording_s: 120.0,
            realtime: super::realtime::RealtimeConfig::default(),
            updates_bind: None,
        }
    }
}
