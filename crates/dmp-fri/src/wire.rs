//! Sizes, ids and the little-endian reader and writer the datagrams are built with.
//!
//! Both datagrams are packed C structs with natural alignment and no implicit padding, so
//! every field follows the previous one: the reader and writer walk the buffer in field
//! order, and each datagram's codec asserts it ended exactly at the datagram's size. The
//! absolute offsets are tested field by field in `tests/fri_codec.rs` from the fact sheet.
//!
//! Each datagram lists its fields once, as a [`Walk`] over them: decoding walks the list with
//! the [`Reader`], encoding with the [`Writer`], so the two directions cannot disagree on the
//! order.

use super::reject::DecodeError;
use std::convert::Infallible;

/// Joints of the LWR 4+ (`LBR_MNJ`).
pub const JOINTS: usize = 7;
/// Values of each kind exchanged with the KRL program (`FRI_USER_SIZE`).
pub const USER_SIZE: usize = 16;
/// Elements of a Cartesian frame: a row-major 3x4 matrix (`FRI_CART_FRM_DIM`).
pub const FRAME_DIM: usize = 12;
/// Elements of a Cartesian vector (force/torque, stiffness): x y z and three rotations.
pub const CART_VEC: usize = 6;

/// Size of a measurement datagram (KRC -> remote), bytes.
pub const MSR_SIZE: usize = 916;
/// Datagram id of a measurement; also the protocol version.
pub const MSR_ID: u16 = 0x2006;
/// Size of a command datagram (remote -> KRC), bytes.
pub const CMD_SIZE: usize = 376;
/// Datagram id of a command.
pub const CMD_ID: u16 = 0x1005;
/// Size of the header, bytes.
pub const HEADER_SIZE: usize = 8;
/// Size of the KRL data block, bytes.
pub const KRL_SIZE: usize = 132;

/// Reads consecutive little-endian fields from a datagram.
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    /// A reader at offset 0. Callers check the length first: reading past the end panics,
    /// which the datagram codecs rule out by checking the exact size before reading.
    pub fn new(buf: &'a [u8]) -> Self {
        Reader { buf, pos: 0 }
    }

    /// The offset of the next field.
    pub fn position(&self) -> usize {
        self.pos
    }

    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        out.copy_from_slice(&self.buf[self.pos..self.pos + N]);
        self.pos += N;
        out
    }

    pub fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }

    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }

    pub fn i32(&mut self) -> i32 {
        i32::from_le_bytes(self.take())
    }

    /// An f32 read bit for bit (NaN payloads included), so decode-encode is byte-exact.
    pub fn f32(&mut self) -> f32 {
        f32::from_bits(self.u32())
    }
}

/// Writes consecutive little-endian fields into a datagram buffer.
pub struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
}

impl<'a> Writer<'a> {
    pub fn new(buf: &'a mut [u8]) -> Self {
        Writer { buf, pos: 0 }
    }

    /// The offset of the next field.
    pub fn position(&self) -> usize {
        self.pos
    }

    fn put(&mut self, bytes: &[u8]) {
        self.buf[self.pos..self.pos + bytes.len()].copy_from_slice(bytes);
        self.pos += bytes.len();
    }

    pub fn u16(&mut self, v: u16) {
        self.put(&v.to_le_bytes());
    }

    pub fn u32(&mut self, v: u32) {
        self.put(&v.to_le_bytes());
    }

    pub fn i32(&mut self, v: i32) {
        self.put(&v.to_le_bytes());
    }

    pub fn f32(&mut self, v: f32) {
        self.u32(v.to_bits());
    }
}

/// A value with a fixed little-endian layout on the wire. Reading refuses what the protocol
/// does not define (an unknown state, unsupported command flags).
pub trait Field: Sized {
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError>;
    fn write(&self, w: &mut Writer<'_>);
}

/// Numbers, read and written as they are.
macro_rules! number_fields {
    ($($t:ident),*) => {$(
        impl Field for $t {
            fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
                Ok(r.$t())
            }
            fn write(&self, w: &mut Writer<'_>) {
                w.$t(*self);
            }
        }
    )*};
}

number_fields!(u16, u32, i32, f32);

impl<T: Field + Copy + Default, const N: usize> Field for [T; N] {
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let mut out = [T::default(); N];
        for v in &mut out {
            *v = T::read(r)?;
        }
        Ok(out)
    }

    fn write(&self, w: &mut Writer<'_>) {
        for v in self {
            v.write(w);
        }
    }
}

/// One direction of a datagram's codec, field by field in wire order: the [`Reader`] sets
/// each field from the buffer, the [`Writer`] writes it and leaves it as it was.
pub trait Walk {
    /// Why a walk stops: the reader's decode error; the writer never stops.
    type Error;
    fn field<T: Field>(&mut self, v: &mut T) -> Result<(), Self::Error>;
}

impl Walk for Reader<'_> {
    type Error = DecodeError;
    fn field<T: Field>(&mut self, v: &mut T) -> Result<(), DecodeError> {
        *v = T::read(self)?;
        Ok(())
    }
}

impl Walk for Writer<'_> {
    type Error = Infallible;
    fn field<T: Field>(&mut self, v: &mut T) -> Result<(), Infallible> {
        v.write(self);
        Ok(())
    }
}

/// Converts a wire array to f64 (the planner's precision).
pub fn widen<const N: usize>(v: &[f32; N]) -> [f64; N] {
    v.map(f64::from)
}

/// Converts to the wire's f32. Values beyond f32's range become infinite, which every
/// consumer of a command (the safety guard first) refuses as not finite.
pub fn narrow<const N: usize>(v: &[f64; N]) -> [f32; N] {
    v.map(|x| x as f32)
}
