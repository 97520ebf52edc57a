//! The forcing term of eq. 2: a normalised mixture of Gaussian kernels (the function
//! approximator), multiplied by the phase and an amplitude.

use serde::{Deserialize, Serialize};

use super::basis::{dot, BasisRows, Kernels};
use super::phase::PhaseSystem;

/// `Sum psi_i w_i / Sum psi_i` over the kernels: the part of eq. 2 that regression learns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ForcingTerm {
    pub kernels: Kernels,
    pub weights: Vec<f64>,
}

impl ForcingTerm {
    /// Number of learned parameters (eq. 14 counts these).
    pub fn parameter_count(&self) -> usize {
        self.weights.len()
    }

    /// `amplitude * x_k * mixture(s_k)` for every normalised time `s_k` of the grid, where `x_k`
    /// is the phase at `s_k` (computed once by the caller and shared by every dimension).
    pub fn values(&self, s: &[f64], x: &[f64], amplitude: f64) -> Vec<f64> {
        self.values_on(&self.kernels.rows(s), x, amplitude)
    }

    /// As [`ForcingTerm::values`], on activations computed beforehand for this term's kernels.
    pub fn values_on(&self, rows: &BasisRows, x: &[f64], amplitude: f64) -> Vec<f64> {
        (0..rows.samples())
            .map(|k| {
                let (lo, phi) = rows.row(k);
                amplitude * x[k] * dot(phi, &self.weights[lo..lo + phi.len()])
            })
            .collect()
    }
}

/// The phase at every normalised time of `s`. On a uniform grid the phase is a geometric
/// sequence, `x_{k+1} = x_k exp(-alpha_x ds)`: one multiplication per sample instead of an `exp`,
/// re-anchored exactly every [`PHASE_ANCHOR`] samples so that rounding cannot accumulate.
pub fn phases(s: &[f64], phase: &PhaseSystem) -> Vec<f64> {
    let n = s.len();
    if n < 3 || !super::trajectory::is_uniform(s) {
        return s.iter().map(|s| phase.phase(*s)).collect();
    }
    let ds = (s[n - 1] - s[0]) / (n - 1) as f64;
    let ratio = (-phase.alpha_x * ds).exp();
    let mut out = Vec::with_capacity(n);
    let mut x = 0.0;
    for (k, sk) in s.iter().enumerate() {
        x = if k % PHASE_ANCHOR == 0 {
            phase.phase(*sk)
        } else {
            x * ratio
        };
        out.push(x);
    }
    out
}

/// Samples between exact evaluations of the phase in [`phases`].
pub const PHASE_ANCHOR: usize = 64;

/// Normalised times of a uniform grid of `n` samples over `[0, 1]`.
pub fn unit_grid(n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![0.0];
    }
    (0..n).map(|k| k as f64 / (n - 1) as f64).collect()
}
