//! How well a primitive reproduces its demonstration and what it costs to store (paper eq. 13-16).
//!
//! **One definition of NDE everywhere** (command line, service, README tables): the displacement
//! error between demonstration and reconstruction at the demonstration's sample times, divided by
//! the dimension's goal offset `|g - y0|` (eq. 13), except where that offset is below
//! [`NEAR_GOAL_FRACTION`] of the range of motion (max - min): there the goal offset would make
//! the figure meaningless and the range of motion divides instead. The report says which.

use serde::{Deserialize, Serialize};

pub use super::amplitude::NEAR_GOAL_FRACTION;

/// Bytes per stored parameter: the paper stores 4-byte floats (eq. 14).
pub const BYTES_PER_PARAMETER: usize = 4;

/// What an NDE was divided by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Normaliser {
    GoalOffset,
    RangeOfMotion,
}

impl std::fmt::Display for Normaliser {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Normaliser::GoalOffset => "|g-y0|",
            Normaliser::RangeOfMotion => "range",
        })
    }
}

/// Which NDE figure to use where one is asked for (the kernel-count search's criterion).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NdeKind {
    /// The strict form: the largest displacement error.
    #[default]
    Max,
    /// The root mean square of the displacement error.
    Rms,
}

/// Normalised displacement error of one dimension, as fractions (0.05 = 5 %).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Nde {
    pub max: f64,
    pub rms: f64,
    pub normaliser: Normaliser,
    /// The value divided by, in the data's units.
    pub scale: f64,
}

impl Nde {
    /// The figure of `kind`.
    pub fn get(&self, kind: NdeKind) -> f64 {
        match kind {
            NdeKind::Max => self.max,
            NdeKind::Rms => self.rms,
        }
    }
}

/// The divisor of eq. 13 for a demonstration `demo` (see the module documentation).
pub fn normaliser(demo: &[f64]) -> (Normaliser, f64) {
    let offset = (demo[demo.len() - 1] - demo[0]).abs();
    let range = range_of_motion(demo);
    if offset >= NEAR_GOAL_FRACTION * range && offset > 0.0 {
        (Normaliser::GoalOffset, offset)
    } else {
        (Normaliser::RangeOfMotion, range)
    }
}

/// `max - min` of a sampled dimension.
pub fn range_of_motion(y: &[f64]) -> f64 {
    let (lo, hi) = y
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    hi - lo
}

/// Eq. 13 in both forms. A constant demonstration (zero range) divides by one.
pub fn nde(demo: &[f64], reproduced: &[f64]) -> Nde {
    let (normaliser, scale) = normaliser(demo);
    let scale_used = if scale > 0.0 { scale } else { 1.0 };
    let mut max: f64 = 0.0;
    let mut sum_sq = 0.0;
    for (a, b) in demo.iter().zip(reproduced) {
        let e = (a - b).abs();
        max = max.max(e);
        sum_sq += e * e;
    }
    let rms = (sum_sq / demo.len() as f64).sqrt();
    Nde {
        max: max / scale_used,
        rms: rms / scale_used,
        normaliser,
        scale: scale_used,
    }
}

/// Motion style index, eq. 16: root mean square difference between the demonstrated and the
/// reproduced accelerations, in the data's units per second squared.
pub fn msi(demo_acceleration: &[f64], reproduced_acceleration: &[f64]) -> f64 {
    let n = demo_acceleration.len().min(reproduced_acceleration.len());
    if n == 0 {
        return 0.0;
    }
    let sum: f64 = demo_acceleration
        .iter()
        .zip(reproduced_acceleration)
        .map(|(a, b)| (a - b) * (a - b))
        .sum();
    (sum / n as f64).sqrt()
}

/// Eq. 14: bytes to store `kernel_counts` parameters at 4 bytes each.
pub fn memory_size(kernel_counts: impl IntoIterator<Item = usize>) -> usize {
    kernel_counts.into_iter().sum::<usize>() * BYTES_PER_PARAMETER
}

/// Eq. 15: the time to scan database `a` relative to database `b`. A linear search is `O(N)`,
/// so the index is the ratio of the parameter counts.
pub fn time_index(parameters_a: usize, parameters_b: usize) -> f64 {
    parameters_a as f64 / parameters_b as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nde_divides_by_goal_offset_or_range() {
        let demo = [0.0, 1.0, 2.0];
        let rep = [0.0, 1.1, 2.0];
        let e = nde(&demo, &rep);
        assert_eq!(e.normaliser, Normaliser::GoalOffset);
        assert!((e.max - 0.05).abs() < 1e-12);
        assert!((e.rms - (0.01f64 / 3.0).sqrt() / 2.0).abs() < 1e-12);
        // Out and back: |g - y0| = 0, the range of motion (2) divides.
        let demo = [0.0, 2.0, 0.0];
        let e = nde(&demo, &[0.0, 1.9, 0.0]);
        assert_eq!(e.normaliser, Normaliser::RangeOfMotion);
        assert!((e.max - 0.05).abs() < 1e-12);
    }

    #[test]
    fn memory_and_time_index() {
        assert_eq!(memory_size([30, 30, 40]), 400);
        assert!((time_index(61, 100) - 0.61).abs() < 1e-12);
        assert!((msi(&[1.0, 1.0], &[0.0, 2.0]) - 1.0).abs() < 1e-12);
    }
}
