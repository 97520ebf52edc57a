//! Injected faults on the simulated link: what happens to each measurement on its way out
//! (lost, delayed, overtaken, duplicated, bits flipped), extra garbage datagrams, and commands
//! lost on their way in. Seeded, so a failing run can be replayed.

use super::config::FaultConfig;
use dmp_fri::{MSR_ID, MSR_SIZE};
use rand::rngs::StdRng;
use rand::{Rng, RngCore, SeedableRng};
use std::time::Duration;

/// What to do with one outgoing measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fate {
    Lost,
    /// Send after this delay (zero: at once); `twice`: a duplicate follows it.
    Send {
        after: Duration,
        twice: bool,
    },
}

/// Counts of what was injected, for the report.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Injected {
    pub lost_out: u64,
    pub lost_in: u64,
    pub delayed: u64,
    pub reordered: u64,
    pub duplicated: u64,
    pub garbage: u64,
    /// Measurements sent with bits flipped.
    pub bit_flipped: u64,
}

pub struct Faults {
    cfg: FaultConfig,
    rng: StdRng,
    pub injected: Injected,
}

impl Faults {
    pub fn new(cfg: FaultConfig) -> Faults {
        Faults {
            rng: StdRng::seed_from_u64(cfg.seed),
            cfg,
            injected: Injected::default(),
        }
    }

    fn chance(&mut self, p: f64) -> bool {
        p > 0.0 && self.rng.gen_bool(p.min(1.0))
    }

    /// The fate of the next measurement, for a link with cycle `cycle`.
    pub fn outgoing(&mut self, cycle: Duration) -> Fate {
        if self.chance(self.cfg.loss_out) {
            self.injected.lost_out += 1;
            return Fate::Lost;
        }
        let twice = self.chance(self.cfg.duplicate);
        if twice {
            self.injected.duplicated += 1;
        }
        let after = if self.chance(self.cfg.reorder) {
            self.injected.reordered += 1;
            // Overtaken by the next measurement, sent one cycle later.
            cycle + cycle / 2
        } else if self.chance(self.cfg.delay) {
            self.injected.delayed += 1;
            Duration::from_secs_f64(self.cfg.delay_s.max(0.0))
        } else {
            Duration::ZERO
        };
        Fate::Send { after, twice }
    }

    /// Flips bits of the measurement about to be sent, if this one is due: each of
    /// `bits_per_flip` bits at a random position within `bit_flip_bytes`.
    pub fn flip(&mut self, bytes: &mut [u8]) -> bool {
        if !self.chance(self.cfg.bit_flip) {
            return false;
        }
        let [from, to] = self.cfg.bit_flip_bytes;
        let (from, to) = (from.min(bytes.len()), to.min(bytes.len()));
        if from >= to {
            return false;
        }
        self.injected.bit_flipped += 1;
        for _ in 0..self.cfg.bits_per_flip.max(1) {
            let bit = self.rng.gen_range(from * 8..to * 8);
            bytes[bit / 8] ^= 1 << (bit % 8);
        }
        true
    }

    /// Is the command just received lost on its way in?
    pub fn incoming_lost(&mut self) -> bool {
        let lost = self.chance(self.cfg.loss_in);
        if lost {
            self.injected.lost_in += 1;
        }
        lost
    }

    /// An extra garbage datagram this cycle, if one is due: random bytes of a random
    /// length, or a measurement-sized datagram with a wrong id, a wrong size field or an
    /// undefined state.
    pub fn garbage(&mut self) -> Option<Vec<u8>> {
        if !self.chance(self.cfg.garbage) {
            return None;
        }
        self.injected.garbage += 1;
        let kind = self.rng.gen_range(0..4);
        let len = if kind == 0 {
            self.rng.gen_range(0..1400)
        } else {
            MSR_SIZE
        };
        let mut bytes = vec![0u8; len];
        self.rng.fill_bytes(&mut bytes);
        if kind > 0 {
            bytes[4..6].copy_from_slice(&(MSR_SIZE as u16).to_le_bytes());
            bytes[6..8].copy_from_slice(&MSR_ID.to_le_bytes());
            match kind {
                1 => bytes[6..8].copy_from_slice(&0x1005u16.to_le_bytes()),
                2 => bytes[4..6].copy_from_slice(&(MSR_SIZE as u16 - 4).to_le_bytes()),
                _ => bytes[144..146].copy_from_slice(&7u16.to_le_bytes()),
            }
        }
        Some(bytes)
    }
}
