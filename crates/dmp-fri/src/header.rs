//! The 8-byte header at the start of both datagrams: `sendSeqCount`, `reflSeqCount`,
//! `packetSize`, `datagramId`, four little-endian u16.
//!
//! Only the two counters are free: size and id follow from the datagram's type, so the
//! codecs write them and check them rather than carrying them in a struct that could
//! disagree with its own type.

use super::reject::{check_frame, DecodeError};
use super::wire::{Reader, Walk, Writer};

/// The sequence counters of a datagram. Both are u16 and wrap from 65535 to 0.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct SeqCounters {
    /// The sender's own counter, +1 per datagram it sends.
    pub send: u16,
    /// In a command: the `send` counter of the measurement it answers. The KRC fills it
    /// with the last command's counter it received (or leaves it 0).
    pub refl: u16,
}

impl SeqCounters {
    pub(crate) fn read(r: &mut Reader<'_>) -> (SeqCounters, u16, u16) {
        let send = r.u16();
        let refl = r.u16();
        let size = r.u16();
        let id = r.u16();
        (SeqCounters { send, refl }, size, id)
    }

    pub(crate) fn write(&self, w: &mut Writer<'_>, size: usize, id: u16) {
        w.u16(self.send);
        w.u16(self.refl);
        w.u16(size as u16);
        w.u16(id);
    }
}

/// A datagram of a fixed size and id: the header, then its fields listed once as a [`Walk`].
/// Both datagrams are decoded and encoded the same way around their own field lists.
pub(crate) trait Datagram: Copy + Default {
    const SIZE: usize;
    const ID: u16;
    fn seq_mut(&mut self) -> &mut SeqCounters;
    /// The fields after the header in wire order, for either direction of the codec.
    fn walk<W: Walk>(&mut self, w: &mut W) -> Result<(), W::Error>;
}

/// Decodes a datagram of type `D`, or says why it is refused: length, id and packet size are
/// checked before any field is read.
pub(crate) fn decode<D: Datagram>(bytes: &[u8]) -> Result<D, DecodeError> {
    check_frame(bytes, D::SIZE, D::ID)?;
    let mut r = Reader::new(bytes);
    let (seq, _, _) = SeqCounters::read(&mut r);
    let mut d = D::default();
    *d.seq_mut() = seq;
    d.walk(&mut r)?;
    debug_assert_eq!(r.position(), D::SIZE);
    Ok(d)
}

/// Encodes `d` into a buffer of `D::SIZE` bytes, writing the size and id fields itself.
pub(crate) fn encode<D: Datagram>(d: &D, out: &mut [u8]) {
    let mut w = Writer::new(out);
    let mut copy = *d;
    copy.seq_mut().write(&mut w, D::SIZE, D::ID);
    // The walk takes the fields by `&mut` for the reader; the writer only reads them.
    let Ok(()) = copy.walk(&mut w);
    debug_assert_eq!(w.position(), D::SIZE);
}

/// Is counter `a` later than `b`, allowing for wrap-around? Differences up to half the
/// range count as "later"; anything else as "earlier or equal" (a duplicate or a datagram
/// overtaken on the way).
pub fn seq_newer(a: u16, b: u16) -> bool {
    (a.wrapping_sub(b) as i16) > 0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn newer_wraps() {
        assert!(seq_newer(1, 0));
        assert!(seq_newer(0, 65535));
        assert!(seq_newer(5, 65530));
        assert!(!seq_newer(65535, 0));
        assert!(!seq_newer(7, 7));
        assert!(!seq_newer(3, 4));
    }
}
