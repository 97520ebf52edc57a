//! Why a datagram was refused, and how many were.
//!
//! Both reference implementations drop any datagram whose length is wrong; this codec also
//! checks the id and the packet-size field, then every enumerated field. A refused
//! datagram is counted by reason so that a loaded network or a misconfigured KRC shows up
//! in the bridge's report instead of disappearing.

use thiserror::Error;

/// The reason a datagram was not decoded. Nothing of it was used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum DecodeError {
    #[error("datagram is {got} bytes, expected {expected}")]
    WrongLength { expected: usize, got: usize },
    #[error("datagram id is {got:#06x}, expected {expected:#06x}")]
    WrongId { expected: u16, got: u16 },
    #[error("packetSize field says {got} bytes, expected {expected}")]
    WrongPacketSize { expected: u16, got: u16 },
    #[error("state {0} is not OFF (0), MON (1) or CMD (2)")]
    UnknownState(u16),
    #[error("quality {0} is not UNACCEPTABLE (0), BAD (1), OK (2) or PERFECT (3)")]
    UnknownQuality(u16),
    #[error("control strategy {0} is not OTHER (0), POSITION (1), CART_IMP (2) or JNT_IMP (3)")]
    UnknownControl(u16),
    #[error("command flags {0:#06x} contain unknown or unsupported bits")]
    UnsupportedFlags(u32),
}

/// Refused datagrams by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RejectCounts {
    pub wrong_length: u64,
    pub wrong_id: u64,
    pub wrong_packet_size: u64,
    /// Right size and id, but an enumerated field (state, quality, control, flags) with a
    /// value the protocol does not define.
    pub invalid_field: u64,
}

impl RejectCounts {
    /// Counts one refusal.
    pub fn record(&mut self, e: &DecodeError) {
        match e {
            DecodeError::WrongLength { .. } => self.wrong_length += 1,
            DecodeError::WrongId { .. } => self.wrong_id += 1,
            DecodeError::WrongPacketSize { .. } => self.wrong_packet_size += 1,
            DecodeError::UnknownState(_)
            | DecodeError::UnknownQuality(_)
            | DecodeError::UnknownControl(_)
            | DecodeError::UnsupportedFlags(_) => self.invalid_field += 1,
        }
    }

    /// Every refusal.
    pub fn total(&self) -> u64 {
        self.wrong_length + self.wrong_id + self.wrong_packet_size + self.invalid_field
    }
}

/// The checks both datagram types start with: exact length, then id, then the size field.
pub(crate) fn check_frame(bytes: &[u8], size: usize, id: u16) -> Result<(), DecodeError> {
    if bytes.len() != size {
        return Err(DecodeError::WrongLength {
            expected: size,
            got: bytes.len(),
        });
    }
    let got_id = u16::from_le_bytes([bytes[6], bytes[7]]);
    if got_id != id {
        return Err(DecodeError::WrongId {
            expected: id,
            got: got_id,
        });
    }
    let got_size = u16::from_le_bytes([bytes[4], bytes[5]]);
    if got_size as usize != size {
        return Err(DecodeError::WrongPacketSize {
            expected: size as u16,
            got: got_size,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_by_reason() {
        let mut c = RejectCounts::default();
        c.record(&DecodeError::WrongLength {
            expected: 916,
            got: 3,
        });
        c.record(&DecodeError::WrongId {
            expected: 1,
            got: 2,
        });
        c.record(&DecodeError::UnknownState(9));
        c.record(&DecodeError::UnsupportedFlags(2));
        assert_eq!(
            (
                c.wrong_length,
                c.wrong_id,
                c.wrong_packet_size,
                c.invalid_field
            ),
            (1, 1, 0, 2)
        );
        assert_eq!(c.total(), 4);
    }
}
