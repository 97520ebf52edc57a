//! How the forcing term scales when the start or the goal moves (the `x (g - y0)` factor of
//! eq. 2), and what to do when the goal is close to the start.
//!
//! **Choice.** A dimension whose goal offset `|g - y0|` is at least [`NEAR_GOAL_FRACTION`] of
//! its range of motion scales its forcing term with the goal offset, as eq. 2 does: moving the
//! goal stretches the shape. A dimension that ends near where it started (a joint that goes out
//! and comes back) would have its forcing term wiped out by `g - y0 ~ 0` and blown up by any new
//! goal; it scales by its demonstrated range of motion instead, a constant: the shape keeps its
//! demonstrated amplitude and the spring carries it to the new start and goal.

use serde::{Deserialize, Serialize};

/// Below this fraction of the range of motion, a goal offset counts as "near the start": used
/// by the amplitude choice here and by the NDE normaliser in [`super::metrics`], so that one
/// definition holds everywhere.
pub const NEAR_GOAL_FRACTION: f64 = 0.1;

/// The scaling of a dimension's forcing term.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "kebab-case")]
pub enum Amplitude {
    /// `f` scales with `g - y0` (eq. 2); `demo_offset` is the demonstration's `g - y0`.
    GoalOffset { demo_offset: f64 },
    /// `f` keeps the demonstrated amplitude whatever the start and goal.
    RangeOfMotion { range: f64 },
}

impl Amplitude {
    /// The rule above for a demonstration with start `y0`, goal `g` and range of motion `range`.
    pub fn choose(y0: f64, goal: f64, range: f64) -> Self {
        let offset = goal - y0;
        if range <= 0.0 {
            // A constant dimension: nothing to scale; any positive constant will do.
            Amplitude::RangeOfMotion { range: 1.0 }
        } else if offset.abs() >= NEAR_GOAL_FRACTION * range {
            Amplitude::GoalOffset {
                demo_offset: offset,
            }
        } else {
            Amplitude::RangeOfMotion { range }
        }
    }

    /// The amplitude multiplying the forcing term for start `y0` and goal `g`; learning uses the
    /// demonstration's own, so the learned weights are in units of this amplitude.
    pub fn value(&self, y0: f64, goal: f64) -> f64 {
        match self {
            Amplitude::GoalOffset { .. } => goal - y0,
            Amplitude::RangeOfMotion { range } => *range,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn near_goal_falls_back_to_range_of_motion() {
        assert!(matches!(
            Amplitude::choose(0.0, 1.0, 1.0),
            Amplitude::GoalOffset { .. }
        ));
        let a = Amplitude::choose(0.0, 0.01, 1.0);
        assert_eq!(a, Amplitude::RangeOfMotion { range: 1.0 });
        // Moving the goal of such a dimension does not change its amplitude.
        assert_eq!(a.value(0.0, 0.5), a.value(0.0, 0.0));
    }
}
