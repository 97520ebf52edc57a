//! The 8-byte header at the start of both datagrams: `sendSeqCount`, `reflSeqCount`,
//! `packetSize`, `datagramId`, four little-endian u16.
//!
//! Only the two counters are free: size and id follow from the datagram's type, so the
//! codecs write them and check them rather than carrying them in a struct that could
//! disagree with its own type.

use super::wire::{Reader, Writer};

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
