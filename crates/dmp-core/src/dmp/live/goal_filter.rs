//! The first-order goal filter of Ijspeert et al. 2013 (goal changes): `tau g' = alpha_g (g* -
//! g)`. A target `g*` that jumps moves the goal `g` of the transformation system exponentially,
//! so the spring's pull `alpha_y beta_y (g - y)`, and so the acceleration, stays continuous.
//!
//! **Choice: the exact solution over a step, not an Euler step.** Over a normalised step `c =
//! r h / tau` the filter is solved exactly, `g <- g* + (g - g*) exp(-alpha_g c)`: stable and
//! without overshoot for any step, and a goal equal to its target is left bit for bit as it is
//! (which keeps a live movement whose goal never moves identical to the offline rollout).
//! The orientation goal follows its target the same way on the unit sphere, along the shortest
//! rotation between them.

use nalgebra::UnitQuaternion;
use serde::{Deserialize, Serialize};

use crate::dmp::quaternion::rotation_between;

/// The goal filter's gain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GoalFilter {
    /// `alpha_g`, per unit of normalised time.
    pub alpha_g: f64,
}

impl Default for GoalFilter {
    /// `alpha_g = alpha_y / 2 = 12.5` (with the default gains): the goal covers 99 % of a jump
    /// in `ln(100) / 12.5 = 0.37 tau`, at the rate of the critically damped spring's own
    /// response (`sqrt(alpha_y beta_y) = 12.5`), so the spring is never asked to follow a goal
    /// faster than it can itself move.
    fn default() -> Self {
        GoalFilter { alpha_g: 12.5 }
    }
}

impl GoalFilter {
    /// What is left of the goal's distance to its target after a normalised step `c`.
    #[inline]
    pub fn decay(&self, c: f64) -> f64 {
        (-self.alpha_g * c).exp()
    }

    /// Moves `goal` towards `target` over a step whose [`GoalFilter::decay`] is `decay`.
    #[inline]
    pub fn follow(goal: &mut f64, target: f64, decay: f64) {
        if *goal != target {
            *goal = target + (*goal - target) * decay;
        }
    }

    /// Moves the orientation `goal` towards `target` over a step of decay `decay`.
    #[inline]
    pub fn follow_orientation(
        goal: &mut UnitQuaternion<f64>,
        target: &UnitQuaternion<f64>,
        decay: f64,
    ) {
        if goal.coords != target.coords {
            let left = rotation_between(goal, target);
            *goal = UnitQuaternion::from_scaled_axis(left * (1.0 - decay)) * *goal;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn the_goal_follows_a_jump_continuously_and_arrives() {
        let filter = GoalFilter::default();
        let (mut g, target): (f64, f64) = (0.0, 1.0);
        let c = 0.001;
        let mut previous = g;
        let mut steps: usize = 0;
        while (target - g).abs() > 1e-3 {
            GoalFilter::follow(&mut g, target, filter.decay(c));
            // No step moves more than alpha_g c of the way: continuous, no overshoot.
            assert!(g - previous <= filter.alpha_g * c + 1e-15 && g <= target);
            previous = g;
            steps += 1;
        }
        // 99.9 % in ln(1000) / alpha_g of normalised time.
        let expected = (1000.0f64.ln() / filter.alpha_g / c).ceil() as usize;
        assert!(
            steps.abs_diff(expected) <= 1,
            "{steps} steps, {expected} expected"
        );

        let mut q = UnitQuaternion::identity();
        let to = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, 1.0));
        for _ in 0..(expected + 1) {
            GoalFilter::follow_orientation(&mut q, &to, filter.decay(c));
        }
        assert!(q.angle_to(&to) < 1.1e-3, "{}", q.angle_to(&to));
    }
}
