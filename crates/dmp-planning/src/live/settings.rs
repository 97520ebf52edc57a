//! The constants of a live movement: the coupling law's (set per patient and task by the
//! clinic) and the executor's own.
//!
//! **Where the defaults come from.** They are starting values chosen from the arm and the
//! activities' scale, not fitted to any patient's data: a dead band of 1 cm of tracking error
//! and 5 N of force, which a guided arm's noise and the patient's resting hand stay under; a
//! hold at 3 cm or 15 N, a clear push against the movement; at most 5 s held. A clinic sets
//! them per patient and task.

use dmp_core::dmp::live::GoalFilter;
use serde::{Deserialize, Serialize};

use super::reason::LiveError;

/// The coupling law of [`super::coupling`]: how the tracking error `e` and the force `F`
/// resisting the movement slow it, and when they hold it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CouplingSettings {
    /// Tracking error below which the movement is not slowed, m. Default 0.01.
    pub error_threshold_m: f64,
    /// `alpha_e` of `r = 1 / (1 + alpha_e (e - e0)^2 + alpha_f (F - F0)^2)`, 1/m^2. Default
    /// 1e4: 1 cm beyond the threshold halves the rate.
    pub alpha_error: f64,
    /// Force below which the movement is not slowed, N. Default 5.
    pub force_threshold_n: f64,
    /// `alpha_f`, 1/N^2. Default 0.04: 5 N beyond the threshold halves the rate.
    pub alpha_force: f64,
    /// Tracking error at or above which the movement holds, m. Default 0.03.
    pub hold_error_m: f64,
    /// Resisting force at or above which the movement holds, N. Default 15.
    pub hold_force_n: f64,
    /// A hold longer than this ends the movement, s. Default 5.
    pub max_hold_s: f64,
    /// How long error and force must stay below their thresholds before a hold is released, s.
    /// Default 0.1.
    pub resume_after_s: f64,
    /// Time in which the rate may fall from 1 to 0, s. Default 0.015 (a hold stands still
    /// within 20 ms of being asked for).
    pub slow_down_s: f64,
    /// Time in which the rate may rise from 0 to 1, s. Default 0.2: the movement starts again
    /// gently.
    pub speed_up_s: f64,
}

impl Default for CouplingSettings {
    fn default() -> Self {
        Self {
            error_threshold_m: 0.01,
            alpha_error: 1e4,
            force_threshold_n: 5.0,
            alpha_force: 0.04,
            hold_error_m: 0.03,
            hold_force_n: 15.0,
            max_hold_s: 5.0,
            resume_after_s: 0.1,
            slow_down_s: 0.015,
            speed_up_s: 0.2,
        }
    }
}

/// Everything a live movement is run with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LiveSettings {
    /// The robot's cycle, s. Default 0.001 (FRI at 1 kHz).
    pub dt: f64,
    pub coupling: CouplingSettings,
    /// The goal filter's gain (see [`GoalFilter`]).
    pub goal_filter: GoalFilter,
    /// Damped-least-squares iterations per cycle, from the previous cycle's joints. Default 4
    /// (one or two are used when the hand moves less than a millimetre a cycle).
    pub ik_iterations: usize,
    /// Iterations a cycle spent solving a moved object's target (see the executor's choices).
    /// Default 3: a glass moved by a few centimetres is solved in a few cycles, a full solve
    /// of 300 iterations in 100 cycles, and a cycle's share stays under the tracking solve's.
    pub target_iterations: usize,
    /// A subtask has arrived when the hand is this close to its target, m. Default 0.001.
    pub arrive_m: f64,
    /// ... and its orientation this close, rad. Default 0.01.
    pub arrive_rad: f64,
    /// ... and its speed below this, m/s. Default 0.005.
    pub arrive_speed_m_s: f64,
    /// Time past its duration within which a subtask must arrive, in units of its duration.
    /// Default 1.
    pub max_overtime: f64,
}

impl Default for LiveSettings {
    fn default() -> Self {
        Self {
            dt: 0.001,
            coupling: CouplingSettings::default(),
            goal_filter: GoalFilter::default(),
            ik_iterations: 4,
            target_iterations: 3,
            arrive_m: 0.001,
            arrive_rad: 0.01,
            arrive_speed_m_s: 0.005,
            max_overtime: 1.0,
        }
    }
}

impl LiveSettings {
    /// Every constant positive and finite (the thresholds non-negative), holds above the dead
    /// bands.
    pub fn validate(&self) -> Result<(), LiveError> {
        let c = &self.coupling;
        let positive = [
            ("dt", self.dt),
            ("goal_filter.alpha_g", self.goal_filter.alpha_g),
            ("arrive_m", self.arrive_m),
            ("arrive_rad", self.arrive_rad),
            ("arrive_speed_m_s", self.arrive_speed_m_s),
            ("max_overtime", self.max_overtime),
            ("coupling.hold_error_m", c.hold_error_m),
            ("coupling.hold_force_n", c.hold_force_n),
            ("coupling.max_hold_s", c.max_hold_s),
            ("coupling.slow_down_s", c.slow_down_s),
            ("coupling.speed_up_s", c.speed_up_s),
        ];
        let non_negative = [
            ("coupling.error_threshold_m", c.error_threshold_m),
            ("coupling.alpha_error", c.alpha_error),
            ("coupling.force_threshold_n", c.force_threshold_n),
            ("coupling.alpha_force", c.alpha_force),
            ("coupling.resume_after_s", c.resume_after_s),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(LiveError::InvalidSettings(format!(
                    "{name} must be a positive number, not {v}"
                )));
            }
        }
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(LiveError::InvalidSettings(format!(
                    "{name} must be a number of at least 0, not {v}"
                )));
            }
        }
        if c.hold_error_m <= c.error_threshold_m || c.hold_force_n <= c.force_threshold_n {
            return Err(LiveError::InvalidSettings(
                "the hold thresholds must be above the dead bands they release at".into(),
            ));
        }
        if self.ik_iterations == 0 || self.target_iterations == 0 {
            return Err(LiveError::InvalidSettings(
                "ik_iterations and target_iterations must be at least 1".into(),
            ));
        }
        Ok(())
    }
}
