//! The 132-byte block both datagrams carry for the KRL program: `$FRI_TO_REA`/`$FRI_FRM_REA`
//! (16 f32), the `..._INT` variables (16 i32) and the `..._BOOL` flags (one u16, bit `i` is
//! KRL index `i + 1`), then a u16 of fill.

use super::wire::{Walk, USER_SIZE};

/// Values exchanged with the KRL program.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct KrlData {
    pub real: [f32; USER_SIZE],
    pub int: [i32; USER_SIZE],
    /// Bit `i` is the KRL flag with index `i + 1`.
    pub bools: u16,
    /// The padding u16, kept so that decode-encode is byte-exact.
    pub fill: u16,
}

impl KrlData {
    /// The block's fields in wire order, for either direction of the codec.
    pub(crate) fn walk<W: Walk>(&mut self, w: &mut W) -> Result<(), W::Error> {
        w.field(&mut self.real)?;
        w.field(&mut self.int)?;
        w.field(&mut self.bools)?;
        w.field(&mut self.fill)
    }

    /// The KRL flag with 1-based index `krl_index` (1..=16).
    pub fn flag(&self, krl_index: usize) -> bool {
        (1..=16).contains(&krl_index) && self.bools & (1 << (krl_index - 1)) != 0
    }

    /// Sets the KRL flag with 1-based index `krl_index` (1..=16); other indices are ignored.
    pub fn set_flag(&mut self, krl_index: usize, on: bool) {
        if (1..=16).contains(&krl_index) {
            let bit = 1u16 << (krl_index - 1);
            if on {
                self.bools |= bit;
            } else {
                self.bools &= !bit;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_are_one_based() {
        let mut k = KrlData::default();
        k.set_flag(1, true);
        k.set_flag(16, true);
        k.set_flag(17, true);
        assert_eq!(k.bools, 0x8001);
        assert!(k.flag(1) && k.flag(16) && !k.flag(2) && !k.flag(0));
        k.set_flag(1, false);
        assert_eq!(k.bools, 0x8000);
    }
}
