//! Learning options as requests state them, and their mapping to the core's options.

use crate::error::{code, PlanError};
use crate::live::{CouplingSettings, LiveSettings};
use crate::model::Space;
use dmp_core::dmp::{KernelCount, LayoutKind, LearnOptions, RegressionKind};
use serde::{Deserialize, Serialize};
use serde_json::json;

/// Learning options as a request states them (JSON `options`, or CSV query parameters).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct LearnSettings {
    /// Kernel layout: `equal` (equal in normalised time, the measured best and the default),
    /// `optimized` (the paper's, eq. 5-9) or `equal-phase` (the paper's baseline).
    pub layout: String,
    /// Regression: `ls` (global least squares, the core's measured best) or `lwr` (the paper's).
    pub regression: String,
    /// A fixed kernel count; when absent the count is searched for each dimension.
    pub kernels: Option<usize>,
    /// Search target: largest normalised displacement error (fraction, 0.05 = 5 %).
    pub max_nde: f64,
    /// Search bound.
    pub max_kernels: usize,
    /// First-order low-pass cut-off (Hz) applied before segmentation; `null` disables it.
    pub cutoff_hz: Option<f64>,
    /// Spaces to learn in.
    pub spaces: Vec<Space>,
    /// Samples per subtask when averaging trials (default: the shortest trial's).
    pub samples: Option<usize>,
    /// Store the learned primitive even where a dimension misses `max_nde` (otherwise such a
    /// learn is refused with its figures, `fit_above_threshold`).
    pub keep_poor_fit: bool,
    /// How a live execution of what is learned slows and holds for this patient
    /// ([`CouplingSettings`]; defaults there). Kept with the learned model, so a clinic sets
    /// them per patient and task when it uploads or relearns.
    pub coupling: CouplingSettings,
}

impl Default for LearnSettings {
    fn default() -> Self {
        LearnSettings {
            // The measured best (README, "Measured on the LASA shapes" and "The default
            // layout"): as accurate as the optimized layout on both data sources, never
            // more kernels, and two to four times cheaper to learn.
            layout: "equal".into(),
            regression: "ls".into(),
            kernels: None,
            max_nde: 0.05,
            max_kernels: 100,
            cutoff_hz: Some(20.0),
            spaces: vec![Space::Joint, Space::Cartesian],
            samples: None,
            keep_poor_fit: false,
            coupling: CouplingSettings::default(),
        }
    }
}

pub const MAX_KERNELS: usize = 500;
/// Samples per averaged subtask at most (10 s at 1 kHz): bounds the work one request asks for.
pub const MAX_SAMPLES: usize = 10_000;

impl LearnSettings {
    pub fn validate(&self) -> Result<(), PlanError> {
        let bad = |m: String| Err(PlanError::invalid(code::INVALID_OPTIONS, m));
        if !["optimized", "equal", "equal-phase"].contains(&self.layout.as_str()) {
            return bad(format!(
                "layout {:?} is unknown; use optimized, equal or equal-phase.",
                self.layout
            ));
        }
        if !["lwr", "ls"].contains(&self.regression.as_str()) {
            return bad(format!(
                "regression {:?} is unknown; use lwr or ls.",
                self.regression
            ));
        }
        if let Some(k) = self.kernels {
            if !(2..=MAX_KERNELS).contains(&k) {
                return bad(format!(
                    "kernels must be between 2 and {MAX_KERNELS}, not {k}."
                ));
            }
        }
        if !(self.max_nde > 0.0 && self.max_nde <= 1.0) {
            return bad(format!(
                "max_nde is a fraction between 0 and 1 (0.05 = 5 %), not {}.",
                self.max_nde
            ));
        }
        if !(2..=MAX_KERNELS).contains(&self.max_kernels) {
            return bad(format!(
                "max_kernels must be between 2 and {MAX_KERNELS}, not {}.",
                self.max_kernels
            ));
        }
        if let Some(c) = self.cutoff_hz {
            if !(c.is_finite() && c > 0.0) {
                return bad(format!("cutoff_hz must be a positive frequency, not {c}."));
            }
        }
        if self.spaces.is_empty() {
            return bad("spaces must name at least one of joint, cartesian.".into());
        }
        if let Some(s) = self.samples {
            if !(10..=MAX_SAMPLES).contains(&s) {
                return bad(format!(
                    "samples must be between 10 and {MAX_SAMPLES}, not {s}."
                ));
            }
        }
        LiveSettings {
            coupling: self.coupling,
            ..LiveSettings::default()
        }
        .validate()
        .map_err(|e| PlanError::invalid(code::INVALID_OPTIONS, e.to_string()))?;
        Ok(())
    }

    /// The settings a stored model was learned with: the `settings` of its
    /// [`crate::model::LearnedModel::options`] (a field added since is its default there).
    pub fn stored_in(options: &serde_json::Value) -> Result<Self, serde_json::Error> {
        serde_json::from_value(options["settings"].clone())
    }

    /// The coupling constants a stored model was learned with; the defaults for a model whose
    /// options hold no settings.
    pub fn coupling_of(options: &serde_json::Value) -> CouplingSettings {
        Self::stored_in(options)
            .map(|s| s.coupling)
            .unwrap_or_default()
    }
}

impl LearnSettings {
    /// The core's options for these settings.
    pub fn core_options(&self) -> Result<LearnOptions, PlanError> {
        let bad = |m: String| PlanError::invalid(code::INVALID_OPTIONS, m);
        let layout: LayoutKind = serde_json::from_value(json!(self.layout))
            .map_err(|_| bad(format!("layout {:?} is unknown", self.layout)))?;
        let regression: RegressionKind = serde_json::from_value(json!(self.regression))
            .map_err(|_| bad(format!("regression {:?} is unknown", self.regression)))?;
        Ok(LearnOptions {
            layout,
            regression,
            kernels: match self.kernels {
                Some(n) => KernelCount::Fixed(n),
                None => KernelCount::Search {
                    max_nde: self.max_nde,
                    max_kernels: self.max_kernels,
                },
            },
            ..LearnOptions::default()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coupling_constants_are_validated_and_read_back_from_stored_options() {
        let mut s = LearnSettings::default();
        s.coupling.hold_force_n = 25.0;
        assert!(s.validate().is_ok());
        let stored = json!({ "settings": s });
        assert_eq!(LearnSettings::coupling_of(&stored).hold_force_n, 25.0);
        // A model stored before the constants existed runs with the defaults.
        let old = json!({ "settings": { "layout": "equal" } });
        assert_eq!(
            LearnSettings::coupling_of(&old),
            CouplingSettings::default()
        );
        s.coupling.hold_force_n = 1.0; // under the dead band it releases at
        let err = s.validate().unwrap_err();
        assert_eq!(err.code(), code::INVALID_OPTIONS);
    }
}
