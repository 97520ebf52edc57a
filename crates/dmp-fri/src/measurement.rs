//! The measurement datagram, KRC -> remote: 916 bytes, id 0x2006.

use super::header::{self, Datagram, SeqCounters};
use super::krl::KrlData;
use super::reject::DecodeError;
use super::wire::{Field, Reader, Walk, Writer, CART_VEC, FRAME_DIM, JOINTS, MSR_ID, MSR_SIZE};
use serde::{Deserialize, Serialize};

/// The FRI state machine of the KRC: `friOpen` goes OFF -> MON, `friStart` MON -> CMD,
/// `friStop` back to MON, `friClose` to OFF.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FriState {
    Off = 0,
    /// Monitor mode: the KRC reports, the remote's commands are not executed.
    Mon = 1,
    /// Command mode: the KRC executes the remote's commands every cycle.
    Cmd = 2,
}

impl FriState {
    pub fn from_wire(v: u16) -> Result<FriState, DecodeError> {
        Ok(match v {
            0 => FriState::Off,
            1 => FriState::Mon,
            2 => FriState::Cmd,
            other => return Err(DecodeError::UnknownState(other)),
        })
    }

    pub fn as_str(self) -> &'static str {
        match self {
            FriState::Off => "off",
            FriState::Mon => "monitor",
            FriState::Cmd => "command",
        }
    }
}

/// Communication quality as the KRC judges it from answer rate, latency and jitter over
/// the last 100 packets. Ordered, so `q >= Quality::Ok` reads as it should.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Quality {
    Unacceptable = 0,
    /// Commanding is still allowed from here up; the bridge's default threshold is `Ok`.
    Bad = 1,
    Ok = 2,
    Perfect = 3,
}

impl Quality {
    pub fn from_wire(v: u16) -> Result<Quality, DecodeError> {
        Ok(match v {
            0 => Quality::Unacceptable,
            1 => Quality::Bad,
            2 => Quality::Ok,
            3 => Quality::Perfect,
            other => return Err(DecodeError::UnknownQuality(other)),
        })
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Quality::Unacceptable => "unacceptable",
            Quality::Bad => "bad",
            Quality::Ok => "ok",
            Quality::Perfect => "perfect",
        }
    }

    /// Parses `unacceptable`, `bad`, `ok` or `perfect` (configuration files and flags).
    pub fn parse(s: &str) -> Option<Quality> {
        Some(match s.to_ascii_lowercase().as_str() {
            "unacceptable" => Quality::Unacceptable,
            "bad" => Quality::Bad,
            "ok" => Quality::Ok,
            "perfect" => Quality::Perfect,
            _ => return None,
        })
    }
}

/// The controller the KRC runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlMode {
    Other = 0,
    Position = 1,
    CartesianImpedance = 2,
    JointImpedance = 3,
}

impl ControlMode {
    pub fn from_wire(v: u16) -> Result<ControlMode, DecodeError> {
        Ok(match v {
            0 => ControlMode::Other,
            1 => ControlMode::Position,
            2 => ControlMode::CartesianImpedance,
            3 => ControlMode::JointImpedance,
            other => return Err(DecodeError::UnknownControl(other)),
        })
    }
}

/// The enumerations of a measurement: a u16 code on the wire, refused when unknown.
macro_rules! coded_fields {
    ($($t:ident),*) => {$(
        impl Field for $t {
            fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
                $t::from_wire(r.u16())
            }
            fn write(&self, w: &mut Writer<'_>) {
                w.u16(*self as u16);
            }
        }
    )*};
}

coded_fields!(FriState, Quality, ControlMode);

/// One measurement datagram, field by field in wire order and wire precision (f32), so
/// that decoding and encoding again gives the same bytes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    pub seq: SeqCounters,
    pub krl: KrlData,
    /// KRC time stamp, seconds. f32 loses millisecond resolution after about 4.6 hours of
    /// uptime, so the bridge times recordings by sequence counter instead.
    pub timestamp: f32,
    pub state: FriState,
    pub quality: Quality,
    /// Cycle of the measurements, seconds.
    pub desired_msr_sample_time: f32,
    /// Cycle the KRC expects commands at, seconds: the plan is resampled to it.
    pub desired_cmd_sample_time: f32,
    pub safety_limits: f32,
    /// Answers received per packet sent, averaged over the last 100 packets.
    pub answer_rate: f32,
    /// Seconds, averaged over the last 100 packets.
    pub latency: f32,
    pub jitter: f32,
    pub miss_rate: f32,
    /// Answers the KRC did not get in time, since `friOpen`.
    pub miss_counter: u32,
    /// Drive power: 0 means off (the remote then only mirrors).
    pub power: u16,
    pub control: ControlMode,
    pub error: u16,
    pub warning: u16,
    pub temperature: [f32; JOINTS],
    pub msr_jnt_pos: [f32; JOINTS],
    /// Measured flange frame: row-major 3x4, metres.
    pub msr_cart_pos: [f32; FRAME_DIM],
    pub cmd_jnt_pos: [f32; JOINTS],
    pub cmd_jnt_pos_fri_offset: [f32; JOINTS],
    pub cmd_cart_pos: [f32; FRAME_DIM],
    pub cmd_cart_pos_fri_offset: [f32; FRAME_DIM],
    pub msr_jnt_trq: [f32; JOINTS],
    pub est_ext_jnt_trq: [f32; JOINTS],
    /// Fx Fy Fz Tz Ty Tx.
    pub est_ext_tcp_ft: [f32; CART_VEC],
    /// 6x7, row-major, rows X Y Z RZ RY RX.
    pub jacobian: [f32; CART_VEC * JOINTS],
    pub mass_matrix: [f32; JOINTS * JOINTS],
    pub gravity: [f32; JOINTS],
}

impl Default for Measurement {
    fn default() -> Self {
        Measurement {
            seq: SeqCounters::default(),
            krl: KrlData::default(),
            timestamp: 0.0,
            state: FriState::Off,
            quality: Quality::Unacceptable,
            desired_msr_sample_time: 0.0,
            desired_cmd_sample_time: 0.0,
            safety_limits: 0.0,
            answer_rate: 0.0,
            latency: 0.0,
            jitter: 0.0,
            miss_rate: 0.0,
            miss_counter: 0,
            power: 0,
            control: ControlMode::Other,
            error: 0,
            warning: 0,
            temperature: [0.0; JOINTS],
            msr_jnt_pos: [0.0; JOINTS],
            msr_cart_pos: [0.0; FRAME_DIM],
            cmd_jnt_pos: [0.0; JOINTS],
            cmd_jnt_pos_fri_offset: [0.0; JOINTS],
            cmd_cart_pos: [0.0; FRAME_DIM],
            cmd_cart_pos_fri_offset: [0.0; FRAME_DIM],
            msr_jnt_trq: [0.0; JOINTS],
            est_ext_jnt_trq: [0.0; JOINTS],
            est_ext_tcp_ft: [0.0; CART_VEC],
            jacobian: [0.0; CART_VEC * JOINTS],
            mass_matrix: [0.0; JOINTS * JOINTS],
            gravity: [0.0; JOINTS],
        }
    }
}

impl Datagram for Measurement {
    const SIZE: usize = MSR_SIZE;
    const ID: u16 = MSR_ID;

    fn seq_mut(&mut self) -> &mut SeqCounters {
        &mut self.seq
    }

    fn walk<W: Walk>(&mut self, w: &mut W) -> Result<(), W::Error> {
        self.krl.walk(w)?;
        w.field(&mut self.timestamp)?;
        w.field(&mut self.state)?;
        w.field(&mut self.quality)?;
        w.field(&mut self.desired_msr_sample_time)?;
        w.field(&mut self.desired_cmd_sample_time)?;
        w.field(&mut self.safety_limits)?;
        w.field(&mut self.answer_rate)?;
        w.field(&mut self.latency)?;
        w.field(&mut self.jitter)?;
        w.field(&mut self.miss_rate)?;
        w.field(&mut self.miss_counter)?;
        w.field(&mut self.power)?;
        w.field(&mut self.control)?;
        w.field(&mut self.error)?;
        w.field(&mut self.warning)?;
        w.field(&mut self.temperature)?;
        w.field(&mut self.msr_jnt_pos)?;
        w.field(&mut self.msr_cart_pos)?;
        w.field(&mut self.cmd_jnt_pos)?;
        w.field(&mut self.cmd_jnt_pos_fri_offset)?;
        w.field(&mut self.cmd_cart_pos)?;
        w.field(&mut self.cmd_cart_pos_fri_offset)?;
        w.field(&mut self.msr_jnt_trq)?;
        w.field(&mut self.est_ext_jnt_trq)?;
        w.field(&mut self.est_ext_tcp_ft)?;
        w.field(&mut self.jacobian)?;
        w.field(&mut self.mass_matrix)?;
        w.field(&mut self.gravity)
    }
}

impl Measurement {
    /// Decodes a datagram, or says why it is refused. Length, id and packet size are
    /// checked before any field is read; state, quality and control before anything is
    /// returned.
    pub fn decode(bytes: &[u8]) -> Result<Measurement, DecodeError> {
        header::decode(bytes)
    }

    /// Encodes into a datagram buffer, writing the size and id fields itself.
    pub fn encode(&self, out: &mut [u8; MSR_SIZE]) {
        header::encode(self, out)
    }

    /// A measurement of a KRC holding the arm still at `q` (rad): measured and commanded
    /// joints `q`, both flange frames by forward kinematics, quality PERFECT, drives on, both
    /// cycle times `cycle_s`. What the remote side's tests feed it.
    pub fn holding(seq: u16, state: FriState, q: &[f64; JOINTS], cycle_s: f32) -> Measurement {
        let qf = q.map(|v| v as f32);
        let frame = super::frame::to_frame(&dmp_core::kinematics::forward(q));
        Measurement {
            seq: SeqCounters { send: seq, refl: 0 },
            state,
            quality: Quality::Perfect,
            power: 0x7F,
            desired_msr_sample_time: cycle_s,
            desired_cmd_sample_time: cycle_s,
            msr_jnt_pos: qf,
            cmd_jnt_pos: qf,
            msr_cart_pos: frame,
            cmd_cart_pos: frame,
            ..Measurement::default()
        }
    }

    /// The joint position the remote must send to keep the robot where it is commanded:
    /// `cmdJntPos + cmdJntPosFriOffset`, in f32 like the wire.
    pub fn mirrored_joints(&self) -> [f32; JOINTS] {
        std::array::from_fn(|i| self.cmd_jnt_pos[i] + self.cmd_jnt_pos_fri_offset[i])
    }

    /// The Cartesian frame to mirror: `cmdCartPos + cmdCartPosFriOffset`, element-wise.
    pub fn mirrored_frame(&self) -> [f32; FRAME_DIM] {
        std::array::from_fn(|i| self.cmd_cart_pos[i] + self.cmd_cart_pos_fri_offset[i])
    }
}
