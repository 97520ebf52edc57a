//! The command datagram, remote -> KRC: 376 bytes, id 0x1005.

use super::header::SeqCounters;
use super::krl::KrlData;
use super::reject::{check_frame, DecodeError};
use super::wire::{Reader, Writer, CART_VEC, CMD_ID, CMD_SIZE, FRAME_DIM, JOINTS};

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

impl Command {
    /// Decodes a datagram (the simulator's side), or says why it is refused. Unknown or
    /// unsupported flag bits are refused rather than ignored: a KRC that silently ignored
    /// a velocity flag would execute something other than what the remote meant.
    pub fn decode(bytes: &[u8]) -> Result<Command, DecodeError> {
        check_frame(bytes, CMD_SIZE, CMD_ID)?;
        let mut r = Reader::new(bytes);
        let (seq, _, _) = SeqCounters::read(&mut r);
        let krl = KrlData::read(&mut r);
        let flags = r.u32();
        if flags & !CmdFlags::SUPPORTED.0 != 0 {
            return Err(DecodeError::UnsupportedFlags(flags));
        }
        let c = Command {
            seq,
            krl,
            flags: CmdFlags(flags),
            jnt_pos: r.f32s(),
            cart_pos: r.f32s(),
            add_jnt_trq: r.f32s(),
            add_tcp_ft: r.f32s(),
            jnt_stiffness: r.f32s(),
            jnt_damping: r.f32s(),
            cart_stiffness: r.f32s(),
            cart_damping: r.f32s(),
        };
        debug_assert_eq!(r.position(), CMD_SIZE);
        Ok(c)
    }

    /// Encodes into a datagram buffer, writing the size and id fields itself.
    pub fn encode(&self, out: &mut [u8; CMD_SIZE]) {
        let mut w = Writer::new(out);
        self.seq.write(&mut w, CMD_SIZE, CMD_ID);
        self.krl.write(&mut w);
        w.u32(self.flags.0);
        w.f32s(&self.jnt_pos);
        w.f32s(&self.cart_pos);
        w.f32s(&self.add_jnt_trq);
        w.f32s(&self.add_tcp_ft);
        w.f32s(&self.jnt_stiffness);
        w.f32s(&self.jnt_damping);
        w.f32s(&self.cart_stiffness);
        w.f32s(&self.cart_damping);
        debug_assert_eq!(w.position(), CMD_SIZE);
    }
}
