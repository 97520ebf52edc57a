//! The command datagram, remote -> KRC: 376 bytes, id 0x1005.

use super::header::{self, Datagram, SeqCounters};
use super::krl::KrlData;
use super::reject::DecodeError;
use super::wire::{Field, Reader, Walk, Writer, CART_VEC, CMD_ID, CMD_SIZE, FRAME_DIM, JOINTS};

/// Which parts of a command the KRC should use. Flags may only change in monitor mode.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct CmdFlags(pub u32);

impl CmdFlags {
    pub const JNT_POS: CmdFlags = CmdFlags(0x0001);
    pub const JNT_TRQ: CmdFlags = CmdFlags(0x0004);
    pub const JNT_STIFF: CmdFlags = CmdFlags(0x0010);
    pub const JNT_DAMP: CmdFlags = CmdFlags(0x0020);
    pub const CART_POS: CmdFlags = CmdFlags(0x0100);
    pub const TCP_FT: CmdFlags = CmdFlags(0x0400);
    pub const CART_STIFF: CmdFlags = CmdFlags(0x1000);
    pub const CART_DAMP: CmdFlags = CmdFlags(0x2000);
    /// Every bit the protocol supports (the velocity bits 0x0002 and 0x0200 are not).
    pub const SUPPORTED: CmdFlags =
        CmdFlags(0x0001 | 0x0004 | 0x0010 | 0x0020 | 0x0100 | 0x0400 | 0x1000 | 0x2000);

    /// Joint position control.
    pub const JOINT_POSITION: CmdFlags = Self::JNT_POS;
    /// Joint impedance control.
    pub const JOINT_IMPEDANCE: CmdFlags = CmdFlags(0x0001 | 0x0004 | 0x0010 | 0x0020);
    /// Cartesian impedance control.
    pub const CARTESIAN_IMPEDANCE: CmdFlags = CmdFlags(0x0100 | 0x0400 | 0x1000 | 0x2000);

    pub fn contains(self, other: CmdFlags) -> bool {
        self.0 & other.0 == other.0
    }

    pub fn union(self, other: CmdFlags) -> CmdFlags {
        CmdFlags(self.0 | other.0)
    }
}

/// Unknown or unsupported flag bits are refused rather than ignored: a KRC that silently
/// ignored a velocity flag would execute something other than what the remote meant.
impl Field for CmdFlags {
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let flags = r.u32();
        if flags & !CmdFlags::SUPPORTED.0 != 0 {
            return Err(DecodeError::UnsupportedFlags(flags));
        }
        Ok(CmdFlags(flags))
    }

    fn write(&self, w: &mut Writer<'_>) {
        w.u32(self.0);
    }
}

/// One command datagram in wire order and precision.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Command {
    pub seq: SeqCounters,
    pub krl: KrlData,
    pub flags: CmdFlags,
    /// Commanded joint positions, rad.
    pub jnt_pos: [f32; JOINTS],
    /// Commanded flange frame, row-major 3x4, metres.
    pub cart_pos: [f32; FRAME_DIM],
    pub add_jnt_trq: [f32; JOINTS],
    pub add_tcp_ft: [f32; CART_VEC],
    pub jnt_stiffness: [f32; JOINTS],
    pub jnt_damping: [f32; JOINTS],
    /// x y z (N/m), then three rotations (Nm/rad).
    pub cart_stiffness: [f32; CART_VEC],
    pub cart_damping: [f32; CART_VEC],
}

impl Datagram for Command {
    const SIZE: usize = CMD_SIZE;
    const ID: u16 = CMD_ID;

    fn seq_mut(&mut self) -> &mut SeqCounters {
        &mut self.seq
    }

    fn walk<W: Walk>(&mut self, w: &mut W) -> Result<(), W::Error> {
        self.krl.walk(w)?;
        w.field(&mut self.flags)?;
        w.field(&mut self.jnt_pos)?;
        w.field(&mut self.cart_pos)?;
        w.field(&mut self.add_jnt_trq)?;
        w.field(&mut self.add_tcp_ft)?;
        w.field(&mut self.jnt_stiffness)?;
        w.field(&mut self.jnt_damping)?;
        w.field(&mut self.cart_stiffness)?;
        w.field(&mut self.cart_damping)
    }
}

impl Command {
    /// Decodes a datagram (the simulator's side), or says why it is refused (unsupported
    /// flags among them: see [`CmdFlags`]).
    pub fn decode(bytes: &[u8]) -> Result<Command, DecodeError> {
        header::decode(bytes)
    }

    /// Encodes into a datagram buffer, writing the size and id fields itself.
    pub fn encode(&self, out: &mut [u8; CMD_SIZE]) {
        header::encode(self, out)
    }
}
