//! The canonical system (paper eq. 4): the phase `x` that replaces time in the forcing term.
//!
//! `tau * dx/dt = -alpha_x * x` has the closed-form solution `x(t) = exp(-alpha_x * t / tau)`.
//! The core never integrates the phase numerically: every integration stage reads the phase at
//! its own time from the closed form, which removes the error a stepped phase adds (an RK4 step
//! that reads the phase one step ahead loses a large factor of accuracy).

use serde::{Deserialize, Serialize};

/// Phase reached at the end of the movement (`t = tau`) with the default decay: 1 %.
pub const DEFAULT_FINAL_PHASE: f64 = 0.01;

/// The canonical system `tau * x' = -alpha_x * x`, with `x(0) = 1`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhaseSystem {
    pub alpha_x: f64,
}

impl Default for PhaseSystem {
    /// `alpha_x = ln(100)`: the phase has decayed to 1 % when `t = tau`.
    fn default() -> Self {
        Self::with_final_phase(DEFAULT_FINAL_PHASE)
    }
}

impl PhaseSystem {
    /// The canonical system whose phase equals `final_phase` at the end of the movement.
    pub fn with_final_phase(final_phase: f64) -> Self {
        Self {
            alpha_x: -final_phase.ln(),
        }
    }

    /// Phase at normalised time `s = t / tau`.
    pub fn phase(&self, s: f64) -> f64 {
        (-self.alpha_x * s).exp()
    }

    /// Normalised time at which the phase equals `x` (the inverse of [`PhaseSystem::phase`]).
    pub fn normalised_time(&self, x: f64) -> f64 {
        -x.ln() / self.alpha_x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_phase_decays_to_one_percent() {
        let p = PhaseSystem::default();
        assert!((p.phase(0.0) - 1.0).abs() < 1e-15);
        assert!((p.phase(1.0) - 0.01).abs() < 1e-12);
        assert!((p.normalised_time(p.phase(0.37)) - 0.37).abs() < 1e-12);
    }
}
